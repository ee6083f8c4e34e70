"""An imperfect mocap log (occlusions, dropped frames, other units, a marker swap) identifies to
the clean log's LOES, K and ω_n within 1 %, ζ within 10 %, saying what it repaired; beyond the
limits it is refused, naming the gap or the outliers."""

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.identification import identify
from quadload_drake.identification.logs import FlightLog, read_log

F_MAX = 0.7


@pytest.fixture(scope="module")
def clean(hummingbird_flight):
    """The simulated identification flight's 100 Hz mocap log (1 mm of noise), and its estimate."""
    log = hummingbird_flight.flight_log()
    return log, identify(log, f_max=F_MAX)


def columns(log):
    return [log.t.copy(), log.y_Q.copy(), log.z_Q.copy(), log.y_P.copy(), log.z_P.copy()]


def peak(log):
    """The sample of the largest swing: where a repair matters most."""
    return int(np.argmax(np.abs(log.y_e)))


def assert_close_to(estimate, reference):
    assert estimate.K == pytest.approx(reference.K, rel=0.01)
    assert estimate.wn == pytest.approx(reference.wn, rel=0.01)
    assert estimate.zeta == pytest.approx(reference.zeta, rel=0.10)


def test_a_clean_log_is_used_untouched(clean):
    log, _ = clean
    again = FlightLog.from_arrays(*columns(log))
    assert again.repairs == () and not again.resampled
    np.testing.assert_array_equal(again.y_P, log.y_P)


def test_ten_occluded_load_frames_are_bridged_and_said(clean):
    log, reference = clean
    t, y_Q, z_Q, y_P, z_P = columns(log)
    i = peak(log)
    y_P[i - 5 : i + 5] = z_P[i - 5 : i + 5] = np.nan
    estimate = identify(FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P), f_max=F_MAX)
    assert_close_to(estimate, reference)
    assert "bridged 10 missing frames" in estimate.warnings[0]


def test_empty_csv_cells_are_an_occlusion(clean, tmp_path):
    log, _ = clean
    lines = ["t,y_Q,z_Q,y_P,z_P"] + [
        ",".join(f"{v:.17g}" for v in row) for row in zip(*columns(log))
    ]
    i = peak(log)
    for k in range(i - 5, i + 5):
        a, b, c, _, _ = lines[k + 1].split(",")
        lines[k + 1] = f"{a},{b},{c},,"
    (tmp_path / "vicon.csv").write_text("\n".join(lines) + "\n")
    t, y_Q, z_Q, y_P, z_P = columns(log)
    y_P[i - 5 : i + 5] = z_P[i - 5 : i + 5] = np.nan
    np.testing.assert_array_equal(
        read_log(tmp_path / "vicon.csv").y_P, FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P).y_P
    )


def test_a_third_of_a_second_of_dropped_frames_is_bridged_and_said(clean):
    log, reference = clean
    keep = np.ones(log.n, bool)
    keep[peak(log) - 15 : peak(log) + 15] = False
    estimate = identify(FlightLog.from_arrays(*(c[keep] for c in columns(log))), f_max=F_MAX)
    assert_close_to(estimate, reference)
    assert "bridged 30 missing frames" in estimate.warnings[0] and "310 ms" in estimate.warnings[0]


def test_a_gap_over_the_limit_is_refused_by_name(clean):
    log, _ = clean
    t, y_Q, z_Q, y_P, z_P = columns(log)
    y_P[1000:1050] = np.nan
    with pytest.raises(
        InputError, match=r"a 510 ms gap in y_P from t = 9.99 s .* longer than the 0.35 s"
    ):
        FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P)


def test_the_gap_limit_is_an_option(clean):
    log, _ = clean
    t, y_Q, z_Q, y_P, z_P = columns(log)
    y_P[1000:1050] = np.nan
    assert "510 ms" in FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P, max_gap_s=0.6).repairs[0]
    keep = np.ones(log.n, bool)
    keep[500:505] = False
    with pytest.raises(InputError, match="longer than the 0.05 s"):
        FlightLog.from_arrays(*(c[keep] for c in columns(log)), max_gap_s=0.05)


def test_milliseconds_with_the_option_give_the_same_estimate(clean):
    log, reference = clean
    t, *positions = columns(log)
    estimate = identify(FlightLog.from_arrays(t * 1e3, *positions, time_unit="ms"), f_max=F_MAX)
    assert estimate.K == pytest.approx(reference.K, rel=1e-9)


def test_milliseconds_without_the_option_name_the_unit_and_the_option(clean):
    log, _ = clean
    t, *positions = columns(log)
    with pytest.raises(
        InputError,
        match=r"median time step is 10 s .* likely in ms \(100 Hz\), "
        r"pass --time-unit ms",
    ):
        FlightLog.from_arrays(t * 1e3, *positions)


def test_millimetres_with_the_option_give_the_same_estimate(clean):
    log, reference = clean
    t, *positions = columns(log)
    mm = FlightLog.from_arrays(t, *(p * 1e3 for p in positions), length_unit="mm")
    assert identify(mm, f_max=F_MAX).K == pytest.approx(reference.K, rel=1e-9)


def test_a_hover_height_in_millimetres_names_the_unit_and_the_option(clean):
    log, _ = clean
    t, *positions = columns(log)
    with pytest.raises(InputError, match=r"z_Q is \d{4} m .* likely in mm: pass --length-unit mm"):
        FlightLog.from_arrays(t, *(p * 1e3 for p in positions))


def test_a_marker_swap_spike_is_rejected_and_no_longer_moves_the_estimate(clean):
    """A 5 cm single-frame jump of the quad's marker: ÿ_Q, differentiated twice, feels it most."""
    log, reference = clean
    t, y_Q, z_Q, y_P, z_P = columns(log)
    y_Q[peak(log)] += 0.05
    repaired = FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P)
    as_is = FlightLog(t, y_Q, z_Q, y_P, z_P)  # the spike kept, bypassing the pipeline
    moved = abs(identify(as_is, f_max=F_MAX).K - reference.K)
    assert abs(identify(repaired, f_max=F_MAX).K - reference.K) < moved / 10
    assert "rejected 1 outlier frame " in repaired.repairs[0] and "y_Q" in repaired.repairs[0]


def test_more_outliers_than_the_stated_share_are_refused(clean):
    log, _ = clean
    t, y_Q, z_Q, y_P, z_P = columns(log)
    y_P[100:2400:80] += 0.05  # 29 of 2501 frames: 1.2 %
    with pytest.raises(
        InputError, match=r"29 of 2501 frames \(1.2%\) jump farther than a pendulum"
    ):
        FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P)
