"""A sweep's folder: records streamed and fsynced as they land, a killed sweep resumed to the same
records as one that ran through, the report at the end, progress only for a terminal, and bad
input as one line with exit 2 and nothing written. The trials are cheap stand-ins
(tests/sweep_doubles.py); the real trials' equality across executors is in test_sweep_dask.py."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sweep_doubles
from sweep_doubles import cheap_trial

from quadload_drake import cli
from quadload_drake.common import progress
from quadload_drake.common.outputs import json_text
from quadload_drake.sweep import runner as sweep_module
from quadload_drake.sweep.folder import PARTS, RECORDS
from quadload_drake.sweep.report import FIGURES
from quadload_drake.world import World

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
# The verb in a child process with the cheap trial, on the real process pool.
# The sweep verb in a child process with the cheap trial. Ctrl-C reaches it as at a terminal: a
# test run started in the background has SIGINT ignored, and its children would inherit that.
CHILD = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.path.insert(0, sys.argv.pop(1)); import sweep_doubles, quadload_drake.sweep.runner as s; "
    "s.run_trial = sweep_doubles.cheap_trial; from quadload_drake import cli; "
    "sys.exit(cli.main(sys.argv[1:]))"
)


def records_of(folder):
    """The records of a folder's records.jsonl, in trial-seed order (completion order aside)."""
    lines = (Path(folder) / RECORDS).read_text().splitlines()
    return sorted((json.loads(line) for line in lines), key=lambda r: r["seed"])


def sweep_args(*extra, trials=6):
    return ["sweep", "--trials", str(trials), "--trackers", "paper,replan", "--seed", "4", *extra]


def child(argv, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("COLUMNS", None)
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(TESTS), *argv],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )  # (its own process group: its workers go with it)


def wait_for_lines(path, n, process, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= n:
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{path}: fewer than {n} records after {timeout} s")


@pytest.mark.slow
def test_each_record_is_one_line_fsynced_as_it_lands(inline_sweep, tmp_path, monkeypatch):
    """At every fsync the file ends on a line boundary, one line longer than at the one before."""
    sizes, real_fsync = [], os.fsync
    monkeypatch.setattr(
        os, "fsync", lambda fd: sizes.append(os.fstat(fd).st_size) or real_fsync(fd)
    )
    out = tmp_path / "A"
    assert cli.main(sweep_args("--out", str(out))) == 0
    data = (out / RECORDS).read_bytes()
    ends = [i + 1 for i, byte in enumerate(data) if byte == ord("\n")]
    assert len(ends) == 6 and [s for s in sizes if s in ends] == ends


@pytest.mark.slow
def test_the_folder_holds_parameters_records_summary_report_and_figures(inline_sweep, tmp_path):
    out = tmp_path / "A"
    assert cli.main(sweep_args("--out", str(out), "--json", str(tmp_path / "s.json"))) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {
        "sweep.json",
        "world.yaml",
        RECORDS,
        PARTS,
        "summary.json",
        "sweep.md",
        *FIGURES,
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trackers"] == json.loads(
        json_text(sweep_module.summarise(records_of(out), ("paper", "replan")))
    )
    every = json.loads((tmp_path / "s.json").read_text())  # --json: the summary and the records
    assert every["records"] == sorted(
        every["records"], key=lambda r: sweep_module.trial_seeds(4, 6).index(r["seed"])
    )
    assert sorted(every["records"], key=lambda r: r["seed"]) == records_of(out)
    report = (out / "sweep.md").read_text()
    assert all(f"]({name})" in report for name in FIGURES)
    assert all((out / name).read_bytes().startswith(b"\x89PNG") for name in FIGURES)


def test_the_draw_figure_names_the_draw_the_clearance_follows(monkeypatch):
    """The cheap trial's clearance falls with the link delay alone: rho = -1 for 'link'."""
    from quadload_drake.sweep.report import clearance_vs_draw_figure

    monkeypatch.setattr(sweep_doubles, "TRIAL_S", 0.0)
    records = [cheap_trial(World(), s, ("paper",), None) for s in sweep_module.trial_seeds(0, 8)]
    (ax,) = clearance_vs_draw_figure(
        {"records": records, "trackers": {"paper": {}}, "pass_clearance_m": 0.02}
    ).axes
    assert "link" in ax.get_title() and "-1.00" in ax.get_title()


def test_the_delay_figure_draws_bins_that_all_passed():
    """Six of six in a bin: its point at 100 %, its interval from Wilson's n / (n + z²) for n of
    n (61.0 %) to 100 % exactly, never an error bar below zero length."""
    from scipy.stats import norm

    from quadload_drake.sweep.report import pass_rate_by_delay_figure

    records = [
        {
            "seed": s,
            "draws": {"command_link.delay_s": 0.01},
            "trackers": {
                "paper": {
                    "passed": True,
                    "refused": False,
                    "aborted": False,
                    "contacts": 0,
                    "cause": None,
                    "least_clearance_m": 0.05,
                }
            },
        }
        for s in range(6)
    ]
    summary = sweep_module.summarise(records, ("paper",))
    (ax,) = pass_rate_by_delay_figure({"trials": 6, "trackers": summary}).axes
    (bars,) = ax.containers
    point, _, (arms,) = bars.lines
    (full,) = [i for i, b in enumerate(summary["paper"]["by_total_delay"]) if b["trials"]]
    assert point.get_xydata().tolist() == [[full, 100.0]]
    ((x_low, low), (x_high, high)) = arms.get_segments()[0].tolist()
    assert x_low == x_high == full and len(arms.get_segments()) == 1
    assert high == 100.0 and low == pytest.approx(100 * 6 / (6 + norm.ppf(0.975) ** 2), rel=1e-9)


@pytest.mark.slow
def test_a_killed_sweep_resumed_has_the_records_of_one_that_ran_through(inline_sweep, tmp_path):
    """SIGKILL mid-sweep (the real pool, two workers), a record cut short as a kill mid-write
    leaves it; --resume reads the parameters back, reruns the missing and the cut trial."""
    through = tmp_path / "through"
    assert cli.main(sweep_args("--out", str(through), trials=10)) == 0
    killed = tmp_path / "killed"
    process = child(sweep_args("--jobs", "2", "--out", str(killed), trials=10), tmp_path)
    wait_for_lines(killed / RECORDS, 3, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    kept = records_of(killed)
    assert 3 <= len(kept) < 10
    with open(killed / RECORDS, "ab") as f:
        f.write(b'{"seed": 12, "dra')  # the line being written when it was killed
    assert cli.main(["sweep", "--resume", str(killed)]) == 0
    assert records_of(killed) == records_of(through)
    assert (
        json.loads((killed / "summary.json").read_text())["trackers"]
        == json.loads((through / "summary.json").read_text())["trackers"]
    )


@pytest.mark.slow
def test_sigint_exits_130_keeping_the_records_so_far(tmp_path):
    out = tmp_path / "A"
    process = child(sweep_args("--jobs", "2", "--out", str(out), trials=40), tmp_path)
    wait_for_lines(out / RECORDS, 2, process)
    process.send_signal(signal.SIGINT)  # the sweep's process alone: it stops its workers
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert f"--resume {out}" in stderr and "Traceback" not in stderr
    assert 2 <= len(records_of(out)) < 40
    assert group_ends(process.pid), "a worker of the sweep is still running"


def group_ends(group, timeout=10):
    """Whether the process group ends within ``timeout`` s (its stopped workers, reaped by init)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def one_line_error(capsys):
    err = capsys.readouterr().err
    return len(err.strip().splitlines()) == 1 and "error" in err and err


def test_resume_on_a_folder_without_a_sweep_is_bad_input(tmp_path, capsys):
    folder = tmp_path / "empty"
    folder.mkdir()
    assert cli.main(["sweep", "--resume", str(folder)]) == 2
    assert "sweep.json" in one_line_error(capsys) and not any(folder.iterdir())


def test_out_on_a_folder_with_something_in_it_is_refused_not_overwritten(tmp_path, capsys):
    folder = tmp_path / "taken"
    folder.mkdir()
    (folder / "records.jsonl").write_text("mine\n")
    assert cli.main(sweep_args("--out", str(folder))) == 2
    assert "not empty" in one_line_error(capsys)
    assert [p.name for p in folder.iterdir()] == ["records.jsonl"] and (
        folder / RECORDS
    ).read_text() == "mine\n"


@pytest.mark.slow
def test_resume_on_records_of_another_sweep_is_bad_input(inline_sweep, tmp_path, capsys):
    out = tmp_path / "A"
    assert cli.main(sweep_args("--out", str(out), trials=2)) == 0
    (out / "sweep.json").write_text(
        (out / "sweep.json").read_text().replace('"seed": 4', '"seed": 5')
    )
    capsys.readouterr()
    before = (out / RECORDS).read_bytes()
    assert cli.main(["sweep", "--resume", str(out)]) == 2
    assert (
        "not trials of this sweep" in one_line_error(capsys)
        and (out / RECORDS).read_bytes() == before
    )


@pytest.mark.parametrize(
    "argv, why",
    [
        (["--trials", "3"], "--out DIR, --json FILE"),
        (["--out", "X"], "--trials N is required"),
        (["--resume", "X", "--trials", "3"], "--trials cannot be given"),
        (["--resume", "X", "--out", "Y"], "not allowed with"),
    ],
)
def test_a_sweep_needs_its_records_place_and_its_parameters_once(tmp_path, capsys, argv, why):
    try:
        code = cli.main(["sweep", *[str(tmp_path / a) if a in ("X", "Y") else a for a in argv]])
    except SystemExit as e:  # (the parser's own errors exit at once)
        code = e.code
    assert code == 2
    assert why in one_line_error(capsys) and not any(tmp_path.iterdir())


def test_dask_without_the_extra_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # (import distributed: ImportError)
    out = tmp_path / "A"
    assert cli.main(sweep_args("--dask", "local", "--out", str(out))) == 2
    assert 'pip install ".[cluster]"' in one_line_error(capsys) and not out.exists()


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_bar_shows_count_pass_rate_and_eta_on_a_terminal_only(monkeypatch):
    record = {"trackers": {"paper": {"passed": True}, "replan": {"passed": False}}}
    for quiet, terminal, shown in ((False, True, True), (True, True, False), (False, False, False)):
        stream = Terminal() if terminal else io.StringIO()
        monkeypatch.setattr(sys, "stderr", stream)
        bar = progress.TrialBar(4, ("paper", "replan"), done=[record], quiet=quiet)
        bar.update(record)
        bar.close()
        text = stream.getvalue()
        assert (
            ("2/4" in text and "paper 100%" in text and "replan 0%" in text and "<" in text)
            if shown
            else text == ""
        ), text


def test_stage_lines_go_to_a_terminal_only(monkeypatch):
    for quiet, terminal, shown in ((False, True, True), (True, True, False), (False, False, False)):
        stream = Terminal() if terminal else io.StringIO()
        monkeypatch.setattr(sys, "stderr", stream)
        progress.stage_printer(quiet)("identification flight ...")
        assert (stream.getvalue() == "identification flight ...\n") == shown
