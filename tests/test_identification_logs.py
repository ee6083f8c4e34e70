"""Flight logs: strict CSV, mappable columns, and the resampling policy for uneven sampling
(the repairs of imperfect logs: test_identification_repair.py)."""

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.identification.logs import FlightLog, parse_columns, read_log, write_log


def swing_log(n=501, rate=100.0):
    t = np.arange(n) / rate
    y_Q = 0.05 * np.sin(2 * np.pi * 0.3 * t)
    y_e = 0.1 * np.sin(4.1 * t)
    return t, y_Q, np.ones(n), y_Q + y_e, np.full(n, 0.4)


def test_csv_round_trip_is_lossless(tmp_path):
    log = FlightLog.from_arrays(*swing_log(), y_r=np.zeros(501))
    back = read_log(write_log(tmp_path / "log.csv", log))
    for name in ("t", "y_Q", "z_Q", "y_P", "z_P", "y_r"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))


def test_extra_columns_are_ignored_and_names_mapped(tmp_path):
    t, y_Q, z_Q, y_P, z_P = swing_log()
    rows = ["frame,time,quad_y,quad_z,load_y,load_z,battery"] + [
        f"{i},{a},{b},{c},{d},{e},ok"
        for i, (a, b, c, d, e) in enumerate(zip(t, y_Q, z_Q, y_P, z_P))
    ]
    (tmp_path / "vicon.csv").write_text("\n".join(rows) + "\n")
    log = read_log(
        tmp_path / "vicon.csv", parse_columns("t=time,y_Q=quad_y,z_Q=quad_z,y_P=load_y,z_P=load_z")
    )
    np.testing.assert_array_equal(log.y_e, y_P - y_Q)


def test_small_jitter_is_used_as_is():
    t, *signals = swing_log()
    jittered = t + 5e-5 * np.random.default_rng(1).uniform(-1, 1, t.size)  # ±0.5 % of a step
    log = FlightLog.from_arrays(jittered, *signals)
    assert not log.resampled and log.n == t.size


def test_dropped_frames_are_resampled_on_the_uniform_grid():
    t, *signals = swing_log()
    keep = np.ones(t.size, bool)
    keep[[100, 250, 251]] = False  # one and two frames lost
    log = FlightLog.from_arrays(t[keep], *(s[keep] for s in signals))
    assert log.resampled and log.n == t.size
    np.testing.assert_allclose(log.t, t, atol=1e-12)
    np.testing.assert_allclose(log.y_e, signals[2] - signals[0], atol=1e-6)


def test_a_gap_longer_than_the_limit_is_refused():
    t, *signals = swing_log()
    keep = np.ones(t.size, bool)
    keep[200:240] = False
    with pytest.raises(InputError, match="a 410 ms gap in y_Q from t = 1.99 s"):
        FlightLog.from_arrays(t[keep], *(s[keep] for s in signals))


def test_unknown_column_mapping_is_an_input_error():
    with pytest.raises(InputError, match="not one of"):
        parse_columns("yq=quad_y")
