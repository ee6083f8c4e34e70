"""The mistakes a newcomer to the lab made on the way (issue 25): each named for what it is,
refused before any work where it is bad input, and nothing written then."""

import contextlib
import json
import os
import signal
import time
import types
from pathlib import Path

import pytest
import sweep_doubles
from test_sweep_stream import child, wait_for_lines

from quadload_drake import cli
from quadload_drake.commands import demo
from quadload_drake.commands.figures import FIGURES
from quadload_drake.common import progress
from quadload_drake.common.outputs import reserve_folder
from quadload_drake.identification import rosbag
from quadload_drake.identification.logs import write_log
from quadload_drake.mission import AfterPass, outcome_line
from quadload_drake.sweep import runner as sweep_module

SWAPPED = "y_Q=y_P,z_Q=z_P,y_P=y_Q,z_P=z_Q"  # the quad's columns read as the load's


@pytest.fixture(scope="module")
def flight_csv(tmp_path_factory, hummingbird_flight):
    return write_log(
        tmp_path_factory.mktemp("mistakes") / "flight.csv", hummingbird_flight.flight_log()
    )


def test_quad_and_load_swapped_is_refused_naming_the_swap(flight_csv, tmp_path, capsys):
    out = tmp_path / "loes.json"
    assert cli.main(["identify", str(flight_csv), "--columns", SWAPPED, "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert "swapped" in err and "K = +" in err and err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize(
    "verb", [["plan", "--csv", "{tmp}/plan.csv"], ["fly", "--json", "{tmp}/fly.json"]]
)
def test_a_positive_gain_given_to_plan_or_fly_is_refused_naming_the_swap(verb, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in verb] + ["--loes", "18.3,13.7,0.05"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "swapped" in err and err.count("\n") == 1 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, key",
    [
        (["identify", "{log}"], "K"),
        (["plan", "--loes", "-0.976,3.11,0.006", "--csv", "plan.csv"], "tf"),
        (["fly", "--loes", "-0.976,3.11,0.006"], "passed"),
        (["idflight", "--csv", "id.csv"], "flight"),
        (["sweep", "--trials", "2", "--trackers", "paper"], "trials"),
    ],
)
def test_json_dash_is_the_json_alone_on_stdout_and_the_human_lines_on_stderr(
    argv, key, flight_csv, inline_sweep, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    assert cli.main([a.format(log=flight_csv) for a in argv] + ["--json", "-"]) in (0, 1)
    out, err = capsys.readouterr()
    assert key in json.loads(out) and err.strip()  # (the verb's own lines, apart)
    assert not (tmp_path / "-").exists()
    assert "report: -" not in err and "wrote -" not in err  # (no file named -)


def test_identify_json_of_a_csv_log_has_no_empty_source(flight_csv, capsys):
    """A CSV log has no source line: its identification JSON says null, not \"\"."""
    assert cli.main(["identify", str(flight_csv), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["source"] is None


def test_two_outputs_on_one_path_are_refused_before_the_flight(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["idflight", "--csv", "same", "--bag", "same"]) == 2
    captured = capsys.readouterr()
    assert "--bag same: is also --csv" in captured.err and captured.out == ""  # (not flown)
    assert list(tmp_path.iterdir()) == []


MISSING = "{tmp}/no/such"  # a folder that does not exist


@pytest.mark.parametrize(
    "argv",
    [
        ["identify", "{log}", "--json", MISSING + "/loes.json"],
        ["identify", "{log}", "--plot", MISSING + "/fig3.png"],
        ["plan", "--csv", MISSING + "/plan.csv"],
        ["fly", "--loes", "-0.976,3.11,0.006", "--json", MISSING + "/fly.json"],
        ["idflight", "--csv", MISSING + "/id.csv"],
        ["idflight", "--csv", "{tmp}/id.csv", "--bag", MISSING + "/bag"],
        ["idflight", "--csv", "{tmp}/id.csv", "--motive", MISSING + "/take.csv"],
        ["sweep", "--trials", "1", "--json", MISSING + "/sweep.json"],
        ["sweep", "--trials", "1", "--out", MISSING + "/sweep"],
        ["demo", "--out", MISSING + "/demo"],
        ["diagrams", "--out", MISSING + "/diagrams"],
        ["figures", "--fig7", "--out", MISSING + "/figures"],
    ],
)
def test_an_output_in_a_missing_folder_is_refused_and_nothing_is_made(
    argv, flight_csv, inline_sweep, tmp_path, capsys
):
    argv = [a.format(tmp=tmp_path, log=flight_csv) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path}/no/such does not exist" in err
    assert list(tmp_path.iterdir()) == []


def test_a_folder_output_is_made_itself_and_a_default_place_with_its_parent(tmp_path):
    assert cli.main(["diagrams", "--out", str(tmp_path / "graphs")]) == 0
    assert (tmp_path / "graphs" / "window_flight.dot").is_file()
    assert reserve_folder(tmp_path / "out" / "20261220-120000", "out").is_dir()  # (demo's out/)


@pytest.mark.slow  # (Fig 8 flies the world's mission)
def test_figures_with_no_flag_draws_every_figure(tmp_path, capsys):
    assert cli.main(["figures", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{name}.png" for name in FIGURES]
    assert all((tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG" for name in FIGURES)


@pytest.mark.parametrize(
    "f_max, what",
    [
        (0.45, "ends below the pendulum resonance 0.49"),
        (0.58, "ends too close to the pendulum resonance 0.49"),
    ],
)
def test_the_band_warning_says_what_is_wrong_and_what_to_raise(f_max, what, flight_csv, capsys):
    assert cli.main(["identify", str(flight_csv), "--f-max", str(f_max)]) == 0
    warning = [
        line
        for line in capsys.readouterr().out.splitlines()
        if line.startswith("warning: the band")
    ]
    assert len(warning) == 1 and what in warning[0] and "outside" not in warning[0]
    assert "raise f_max (identify's and the chirp's) to 0.59" in warning[0]


def test_demo_off_a_terminal_prints_one_line_per_flight(tmp_path, monkeypatch, capsys):
    """The flights' outcomes, not only the default tracker's (the paper's PD touching the wall
    was visible in report.md alone)."""

    def outcome(passed, cause=None):
        never = AfterPass(t_pass=None, beyond_wall=False, at_rest=False)
        return types.SimpleNamespace(
            refused=False, passed=passed, min_clearance_m=None, cause=cause, after_pass=never
        )

    outcomes = {
        "paper": outcome(False, "quad touched the wall"),
        "replan": outcome(True),
        "feedforward": outcome(False, "aborted: swing beyond the cable's bound"),
    }
    result = types.SimpleNamespace(
        outcomes=outcomes,
        default=outcomes["replan"],
        mission_plan=types.SimpleNamespace(refused=False),
        timings={"total_s": 1.0},
    )
    monkeypatch.setattr(demo, "run_mission", lambda scenario, **_: result)
    monkeypatch.setattr(demo, "write_mission_outputs", lambda result, out: [])
    assert cli.main(["demo", "--out", str(tmp_path / "demo")]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name, o in outcomes.items():
        assert f"  {name}: {outcome_line(o)}" in lines
    assert "quad touched the wall" in lines[1]


@pytest.fixture(scope="module")
def flight_bag(tmp_path_factory, hummingbird_flight):
    """The flight as a ROS 2 bag: the swing along x, z up (``rosbag.write_bag``)."""
    pytest.importorskip("rosbags", reason="the [ros] extra is not installed")
    return rosbag.write_bag(
        tmp_path_factory.mktemp("bag") / "flight", hummingbird_flight.flight_log()
    )


@pytest.mark.parametrize("separator, named", [(";", "semicolons"), ("\t", "tabs")])
def test_a_log_not_separated_by_commas_is_named(separator, named, flight_csv, tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text(flight_csv.read_text().replace(",", separator))
    assert cli.main(["identify", str(log)]) == 2
    err = capsys.readouterr().err
    assert f"separated by {named}, not commas" in err and err.count("\n") == 1


def test_one_column_for_two_bodies_is_named(flight_csv, capsys):
    assert cli.main(["identify", str(flight_csv), "--columns", "y_P=y_Q"]) == 2
    assert "y_Q and y_P would both be read from the column 'y_Q'" in capsys.readouterr().err


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    """idflight's simulated flight as its CSV log and as a full-length Motive take."""
    folder = tmp_path_factory.mktemp("take")
    argv = ["idflight", "--csv", str(folder / "f.csv"), "--motive", str(folder / "take.csv")]
    assert cli.main(argv) == 0
    return folder / "f.csv", folder / "take.csv"


def identified(*argv):
    out = argv[0].parent / f"{argv[0].name}.json"
    assert cli.main(["identify", *map(str, argv), "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_idflight_writes_a_motive_take_that_identifies_as_its_csv(take):
    log, motive = take
    assert motive.read_text().startswith("Format Version,1.23,")
    reference, result = (
        identified(log),
        identified(motive, "--quad-body", "quad", "--load-body", "load"),
    )
    for key in ("K", "wn", "zeta"):
        assert result[key] == pytest.approx(reference[key], rel=1e-9, abs=0)
    assert "2501 frames in mm, Y up; swing plane along (+1.000, +0.000) in x/z" in result["source"]


@pytest.mark.parametrize(
    "source, options, named",
    [
        (
            "bag",
            "--quad-topic /quad/pose --load-topic /load/pose --axis y",
            "the load swings along x, not y",
        ),
        (
            "bag",
            "--quad-topic /quad/pose --load-topic /quad/pose",
            "--quad-topic and --load-topic are both '/quad/pose'",
        ),
        ("take", "--quad-body quad --load-body load --axis z", "the load swings along x, not z"),
        (
            "take",
            "--quad-body quad --load-body quad",
            "--quad-body and --load-body are both 'quad'",
        ),
    ],
    ids=["bag-axis", "bag-one-topic", "take-axis", "take-one-body"],
)
def test_a_log_read_along_the_wrong_axis_or_one_source_twice_is_named(
    source, options, named, request, capsys
):
    """A bag or a Motive take read along the wrong swing axis, or both bodies from one topic or
    rigid body: named in one line, exit 2."""
    if source == "bag":
        log = request.getfixturevalue("flight_bag")
    else:
        _, log = request.getfixturevalue("take")
    assert cli.main(["identify", str(log), *options.split()]) == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1


SWEEP = ["sweep", "--trackers", "paper,replan", "--seed", "4"]


def test_resuming_a_finished_sweep_leaves_it_alone(inline_sweep, tmp_path, capsys):
    folder = tmp_path / "sweep"
    assert cli.main([*SWEEP, "--trials", "4", "--out", str(folder)]) == 0
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    capsys.readouterr()
    assert cli.main(["sweep", "--resume", str(folder)]) == 0
    assert f"{folder} is finished (4 of 4 trials" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_resumed_sweeps_wall_time_is_the_sum_of_its_parts(inline_sweep, tmp_path, monkeypatch):
    folder = tmp_path / "sweep"
    update = progress.TrialBar.update
    written = []

    def interrupted_after_the_fourth(bar, record):  # (Ctrl-C once four records are written)
        update(bar, record)
        written.append(record)
        if len(written) == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(progress.TrialBar, "update", interrupted_after_the_fourth)
    assert cli.main([*SWEEP, "--trials", "10", "--out", str(folder)]) == 130
    monkeypatch.setattr(progress.TrialBar, "update", update)
    monkeypatch.setattr(sweep_doubles, "TRIAL_S", 0.05)  # (each part takes a measurable time)
    assert cli.main(["sweep", "--resume", str(folder), "--jobs", "2"]) == 0
    summary = json.loads((folder / "summary.json").read_text())
    parts = summary["parts"]
    assert [(p["trials_run"], p["jobs"]) for p in parts] == [(4, 1), (6, 2)]
    assert parts[1]["wall_time_s"] >= 6 * 0.05
    assert summary["wall_time_s"] == pytest.approx(sum(p["wall_time_s"] for p in parts), rel=1e-12)
    assert "2 parts (4 trials on" in (folder / "sweep.md").read_text()


def children(pid):
    """The pids of the live processes whose parent is ``pid`` (Linux /proc; a zombie is dead)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(stat.parent.name))
    return found


def alive(pid):
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    return False


@pytest.mark.slow  # (a sweep, killed)
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the processes in /proc")
def test_no_worker_outlives_a_sweep_killed_by_sigkill(tmp_path):
    """As the resume test and an OOM killer do: the driver alone is killed, not its group."""
    out = tmp_path / "sweep"
    process = child([*SWEEP, "--trials", "40", "--jobs", "2", "--out", str(out)], tmp_path)
    wait_for_lines(out / "records.jsonl", 2, process)
    workers = children(process.pid)
    assert len(workers) >= 2  # (the two workers; multiprocessing's resource tracker besides)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(map(alive, workers)):
        time.sleep(0.1)
    left = [pid for pid in workers if alive(pid)]
    for pid in left:  # (not to leave them to the next test)
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes {left} of the killed sweep still run"


def sweep_result():
    """40 stand-in trials over 5-44 ms of link delay: replan and tvlqr cross every time,
    paper twice only (it aborts otherwise), feedforward never (it always aborts)."""

    def flight(least, aborted=False):
        passed = least is not None and least >= 0.02
        return {
            "passed": passed,
            "refused": False,
            "aborted": aborted,
            "contacts": 0,
            "cause": None if passed else "aborted" if aborted else "cleared by only 1 cm",
            "least_clearance_m": least,
        }

    records = []
    for s in range(40):
        delay = 0.005 + 0.001 * s
        records.append(
            {
                "seed": s,
                "draws": {
                    "command_link.delay_s": delay,
                    "cable.length": 1.0 + 0.0005 * ((7 * s) % 11),
                },
                "trackers": {
                    "paper": flight(0.03 if s in (3, 20) else None, aborted=s not in (3, 20)),
                    "feedforward": flight(None, aborted=True),
                    "tvlqr": flight(0.09 - 2.0 * delay),
                    "replan": flight(0.08 - 0.5 * delay),
                },
            }
        )
    trackers = ("paper", "feedforward", "tvlqr", "replan")
    return {
        "trials": 40,
        "seed": 0,
        "records": records,
        "pass_clearance_m": 0.02,
        "trackers": sweep_module.summarise(records, trackers),
    }


def drawn(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    return fig.canvas.get_renderer()


def has_data(ax):
    return (
        any(len(line.get_xdata()) for line in ax.lines)
        or any(len(c.get_offsets()) for c in ax.collections)
        or bool(ax.patches)
    )


def test_the_sweep_figures_keep_the_legend_off_the_bars_count_n_and_whole_flights_no_empty_axes():
    from quadload_drake.sweep.report import (
        clearance_vs_draw_figure,
        least_clearance_histogram,
        pass_rate_by_delay_figure,
    )

    result = sweep_result()
    fig = pass_rate_by_delay_figure(result)
    renderer = drawn(fig)
    (ax,) = fig.axes
    legend = ax.get_legend().get_window_extent(renderer)
    for container in ax.containers:  # each tracker's markers, bars and caps, in pixels
        data_line, caps, bars = container.lines
        points = [ax.transData.transform(xy) for xy in data_line.get_xydata()]
        points += [p for c in caps for p in ax.transData.transform(c.get_xydata())]
        points += [p for b in bars for seg in b.get_segments() for p in ax.transData.transform(seg)]
        assert not any(legend.contains(*p) for p in points), container.get_label()
        for b in bars:
            for seg in b.get_segments():
                (x0, y0), (x1, y1) = ax.transData.transform(seg)
                assert not (
                    legend.x0 <= x0 <= legend.x1
                    and min(y0, y1) <= legend.y1
                    and max(y0, y1) >= legend.y0
                ), container.get_label()
    labels = [t.get_text() for t in ax.get_xticklabels()]
    counts = [b["trials"] for b in result["trackers"]["paper"]["by_total_delay"]]
    assert [int(label.split("\nn = ")[1]) for label in labels] == counts and sum(counts) == 40
    hist = least_clearance_histogram(result)
    drawn(hist)
    (hax,) = hist.axes
    low, high = hax.get_ylim()
    ticks = [v for v in hax.get_yticks() if low <= v <= high]
    assert len(ticks) >= 2 and all(float(v).is_integer() for v in ticks)
    scatter = clearance_vs_draw_figure(result)
    drawn(scatter)
    assert len(scatter.axes) == 2
    assert any("paper, feedforward: fewer than 3" in t.get_text() for t in scatter.texts)
    for figure in (fig, hist, scatter):
        assert figure.axes and all(has_data(a) for a in figure.axes)
