"""``quadload-drake identify``: answers, and every bad input is one line on stderr, exit 2, no
JSON."""

import json

import numpy as np
import pytest

from quadload_drake import cli
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.identification.logs import FlightLog, write_log
from quadload_drake.identification.synthetic import synthetic_log

HEADER = "t,y_Q,z_Q,y_P,z_P"


@pytest.fixture(scope="module")
def flight_csv(tmp_path_factory):
    log = synthetic_log(PAPER_LOES, noise=0.001, seed=5, f_max=0.7, chirp=20.0, settle=2.0)
    return write_log(tmp_path_factory.mktemp("logs") / "flight.csv", log)


def identify(*argv):
    return cli.main(["identify", *map(str, argv)])


def test_identify_writes_the_json_keys_and_the_figure(flight_csv, tmp_path, capsys):
    out, fig = tmp_path / "id.json", tmp_path / "fig3.png"
    assert identify(flight_csv, "--f-max", 1.5, "--json", out, "--plot", fig) == 0
    result = json.loads(out.read_text())
    assert {
        "K",
        "wn",
        "zeta",
        "fit_percent",
        "band_hz",
        "n_samples",
        "warnings",
        "method",
    } <= result.keys()
    assert result["K"] == pytest.approx(PAPER_LOES.K, rel=0.01) and result["warnings"] == []
    assert fig.read_bytes().startswith(b"\x89PNG")
    assert "ζ" in capsys.readouterr().out


def test_identify_uses_the_worlds_chirp_band_by_default(flight_csv, tmp_path):
    """No --f-max: the band ends at the world's chirp.f_max (hummingbird 0.7 Hz, or --world's)."""
    out = tmp_path / "id.json"
    assert identify(flight_csv, "--json", out) == 0
    assert json.loads(out.read_text())["band_hz"][1] <= 0.7
    world = tmp_path / "w.yaml"
    world.write_text("chirp: {f_max: 1.5}\n")
    assert identify(flight_csv, "--world", world, "--json", tmp_path / "wide.json") == 0
    assert json.loads((tmp_path / "wide.json").read_text())["band_hz"][1] > 1.4


def write_rows(path, rows, header=HEADER):
    path.write_text("\n".join([header] + rows) + "\n")
    return path


def rows_of(n=300, rate=100.0, t=None):
    t = np.arange(n) / rate if t is None else t
    y_Q = 0.05 * np.sin(2 * np.pi * 0.5 * t)
    return [f"{a},{b},1.0,{b + 0.1 * np.sin(4.1 * a)},0.4" for a, b in zip(t, y_Q)]


def nan_rows(tmp):
    """An occlusion (NaN) longer than the 0.35 s that is bridged."""
    rows = rows_of()
    rows[50:90] = [r.replace(",1.0,", ",nan,") for r in rows[50:90]]
    return write_rows(tmp / "log.csv", rows)


def inf_rows(tmp):
    rows = rows_of()
    rows[50] = rows[50].replace(",1.0,", ",inf,")
    return write_rows(tmp / "log.csv", rows)


def empty_rows(tmp):
    """An empty time cell (an empty position cell is an occlusion)."""
    rows = rows_of()
    rows[60] = "," + rows[60].split(",", 1)[1]
    return write_rows(tmp / "log.csv", rows)


def backwards_rows(tmp):
    t = np.arange(300) / 100.0
    t[120] = t[119]
    return write_rows(tmp / "log.csv", rows_of(t=t))


def gap_rows(tmp, lost=40):
    rows = rows_of()
    return write_rows(tmp / "log.csv", rows[:100] + rows[100 + lost :])


BAD_INPUTS = {
    "missing file": (lambda tmp: tmp / "nope.csv", [], "cannot read"),
    "missing column": (
        lambda tmp: write_rows(
            tmp / "log.csv", [r.rsplit(",", 1)[0] for r in rows_of()], "t,y_Q,z_Q,y_P"
        ),
        [],
        "'z_P' is missing",
    ),
    "misnamed column": (
        lambda tmp: write_rows(tmp / "log.csv", rows_of()),
        ["--columns", "y_P=load_y"],
        "'load_y' is missing",
    ),
    "bad mapping": (
        lambda tmp: write_rows(tmp / "log.csv", rows_of()),
        ["--columns", "load=y"],
        "not one of",
    ),
    "NaN cells over the gap limit": (nan_rows, [], "a 410 ms gap in z_Q from t = 0.49 s"),
    "a column never measured": (
        lambda tmp: write_rows(tmp / "log.csv", [r.replace(",1.0,", ",,") for r in rows_of()]),
        [],
        "z_Q holds no measured value",
    ),
    "infinite cell": (inf_rows, [], "line 52, column 'z_Q': inf is not finite"),
    "empty time cell": (empty_rows, [], "line 62, column 't': an empty cell"),
    "time not increasing": (backwards_rows, [], "not strictly increasing"),
    "dropped frames over the gap limit": (gap_rows, [], "longer than the 0.35 s that is bridged"),
    "dropped frames over --max-gap": (
        lambda tmp: gap_rows(tmp, lost=10),
        ["--max-gap", "0.05"],
        "a 110 ms gap",
    ),
    "time in ms": (
        lambda tmp: write_rows(tmp / "log.csv", rows_of(t=np.arange(300) * 10.0)),
        [],
        "t is likely in ms (100 Hz), pass --time-unit ms",
    ),
    "length in mm": (
        lambda tmp: write_rows(
            tmp / "log.csv", [r.replace(",1.0,", ",1000.0,") for r in rows_of()]
        ),
        [],
        "likely in mm: pass --length-unit mm",
    ),
    "shorter than a period": (
        lambda tmp: write_rows(tmp / "log.csv", rows_of(n=50)),
        [],
        "one period",
    ),
    "f_max above Nyquist": (
        lambda tmp: write_rows(tmp / "log.csv", rows_of()),
        ["--f-max", "60"],
        "Nyquist",
    ),
}


@pytest.mark.parametrize("case", BAD_INPUTS)
def test_bad_input_is_one_line_exit_2_and_no_json(case, tmp_path, capsys):
    make, options, message = BAD_INPUTS[case]
    out = tmp_path / "id.json"
    assert identify(make(tmp_path), *options, "--json", out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def warnings_of(log, tmp_path, *options):
    out = tmp_path / "id.json"
    assert identify(write_log(tmp_path / "log.csv", log), "--json", out, *options) == 0
    return " ".join(json.loads(out.read_text())["warnings"])


def test_resonance_outside_the_band_warns(flight_csv, tmp_path):
    out = tmp_path / "id.json"
    assert identify(flight_csv, "--f-max", "0.5", "--json", out) == 0
    assert "ends below the pendulum resonance" in " ".join(json.loads(out.read_text())["warnings"])


def test_a_tiny_swing_warns(tmp_path):
    log = synthetic_log(PAPER_LOES, noise=0.001, seed=5, amplitude=-0.0003, f_max=0.7, settle=2.0)
    assert "tiny swing" in warnings_of(log, tmp_path)


@pytest.mark.parametrize("case", ["the load does not swing", "the quad does not move"])
def test_a_log_with_no_damped_pendulum_is_bad_input_and_nothing_is_written(case, tmp_path, capsys):
    """No swing (y_P = y_Q: K = 0, ω_n undefined) or no excitation (y_Q constant: a singular
    regression, K ~ 1e-14): the log does not determine a LOES, so there is nothing to plan on:
    one line, exit 2 (a doubtful but determined estimate is answered with warnings, above)."""
    t = np.arange(2000) / 100.0
    y_Q = 0.05 * np.sin(t * 100.0 / 30.0) if case == "the load does not swing" else np.zeros(2000)
    y_P = y_Q if case == "the load does not swing" else 0.02 * np.sin(t * 100.0 / 30.0)
    log = write_log(
        tmp_path / "log.csv", FlightLog.from_arrays(t, y_Q, np.ones(2000), y_P, np.zeros(2000))
    )
    out = tmp_path / "id.json"
    assert identify(log, "--json", out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no damped pendulum" in err and "Traceback" not in err
    assert not out.exists()
