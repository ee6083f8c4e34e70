"""The mission's report: report.json, report.md, the output folder and the Meshcat replay
(paper Fig 9). One mission (tvlqr only, ~10 s) and one output folder are shared by the module."""

import base64
import dataclasses
import json
import math
import re

import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.mission import run_mission
from quadload_drake.report.mission_report import (
    FIGURE_CAPTIONS,
    report_json,
    report_markdown,
    reported_tracker,
    write_mission_outputs,
)
from quadload_drake.world import World

pytestmark = pytest.mark.slow  # a sweep or a whole mission

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
OUTPUTS = (
    "report.json",
    "report.md",
    "fig3.png",
    "fig7.png",
    "fig8.png",
    "pass.png",
    "idflight.csv",
    "window_flight.csv",
    "plan.csv",
    "replay.html",
    "diagrams/identification_flight.dot",
)


@pytest.fixture(scope="module")
def result():
    return run_mission(World(), trackers=("tvlqr",))


@pytest.fixture(scope="module")
def out(result, tmp_path_factory):
    folder = tmp_path_factory.mktemp("mission") / "out"
    return folder, write_mission_outputs(result, folder)


def _with_outcome(result, **changes):
    """``result`` with the reported tracker's outcome changed."""
    tracker = reported_tracker(result)
    outcomes = dict(
        result.outcomes, **{tracker: dataclasses.replace(result.outcomes[tracker], **changes)}
    )
    return dataclasses.replace(result, outcomes=outcomes)


def test_the_report_shows_the_tracker_that_flew_when_the_default_did_not(result):
    assert report_json(result)["tracker"] == "tvlqr"


def test_report_json_is_strict_json(result):
    report = report_json(result)
    assert json.loads(json.dumps(report, allow_nan=False)) == report


def test_report_json_has_the_keys_a_reader_looks_up(result):
    report = report_json(result)
    assert {
        "tracker",
        "passed",
        "refused",
        "cause",
        "min_clearance_m",
        "contacts",
        "identified",
        "plan",
        "solve_times_s",
        "trackers",
        "timings",
        "world",
    } <= set(report)
    assert set(report["min_clearance_m"]) == {"quad", "cable", "load"}
    assert {"K", "wn", "zeta", "fit_percent", "warnings"} <= set(report["identified"])


def test_report_json_reports_the_flights_own_verdict_and_clearances(result):
    report, outcome = report_json(result), result.outcomes["tvlqr"]
    assert report["passed"] is outcome.passed
    assert report["min_clearance_m"] == outcome.min_clearance_m
    assert report["contacts"] == outcome.contacts
    assert report["trackers"]["tvlqr"] == json.loads(json.dumps(outcome.to_json()))


def test_report_json_reports_the_identified_loes_and_the_plan(result):
    report, plan = report_json(result), result.mission_plan.plan
    assert (report["identified"]["K"], report["identified"]["wn"]) == (
        result.estimate.K,
        result.estimate.wn,
    )
    assert (report["plan"]["cost"], report["plan"]["tf"]) == (plan.cost, plan.tf)
    assert report["solve_times_s"]["plan_solve"] == plan.solve_time_s > 0


def test_the_default_mission_plans_without_snopt_or_ipopt_and_says_so(result):
    plan = report_json(result)["plan"]
    assert plan["model"] == "pendulum"
    assert (plan["solver"], plan["method"]) == ("closed form", "SCP")


def test_nan_and_inf_become_null(result):
    mission_plan = dataclasses.replace(result.mission_plan, predicted_clearance_m=math.nan)
    report = report_json(
        dataclasses.replace(_with_outcome(result, y_e_at_tf=math.inf), mission_plan=mission_plan)
    )
    assert report["plan"]["predicted_clearance_m"] is None
    assert report["trackers"]["tvlqr"]["y_e_at_tf"] is None


def test_markdown_says_which_flight_failed_and_why(result):
    failed = _with_outcome(result, passed=False, cause="load hit the lower edge at t = 7.90 s")
    text = report_markdown(failed, {})
    headline = text.splitlines()[2]
    assert "FAILED" in headline and "(load hit the lower edge at t = 7.90 s)" in headline
    assert "Failed: `tvlqr` — load hit the lower edge" in text


def test_write_mission_outputs_writes_every_listed_file(out):
    folder, written = out
    for name in OUTPUTS:
        assert (folder / name).is_file() and (folder / name).stat().st_size > 0, name
    assert set(written) == {p for p in folder.rglob("*") if p.is_file()}
    for name in FIGURE_CAPTIONS:
        assert (folder / name).read_bytes().startswith(PNG_SIGNATURE)
    assert not list(folder.rglob(".*.tmp"))  # atomic writes leave no temporaries
    assert json.loads((folder / "report.json").read_text())["tracker"] == "tvlqr"
    header = (folder / "window_flight.csv").read_text().splitlines()[0]
    assert header == "t,y_Q,z_Q,y_P,z_P,stage,y_r,yd_r,ydd_r,z_r"


def test_markdown_names_every_figure_file(out):
    folder, _ = out
    text = (folder / "report.md").read_text()
    figures = sorted(p.name for p in folder.glob("*.png"))
    assert figures and all(f"]({name})" in text for name in figures)


def test_refuses_a_non_empty_folder_and_leaves_it_alone(result, tmp_path):
    (tmp_path / "earlier.txt").write_text("an earlier run")
    with pytest.raises(InputError, match="not empty"):
        write_mission_outputs(result, tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["earlier.txt"]
    assert (tmp_path / "earlier.txt").read_text() == "an earlier run"


def test_replay_is_one_self_contained_page_with_the_recording(out):
    folder, _ = out
    html = (folder / "replay.html").read_text()
    assert 2.0e6 < len(html) < 3.5e6
    assert not re.search(r'<script[^>]+src="http', html)  # nothing fetched from the network
    commands = b"".join(base64.b64decode(b) for b in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html))
    assert b"set_animation" in commands
    for path in ("quad", "cable", "load", "wall/lower", "wall/upper", "paths/quad", "paths/load"):
        assert f"/quadload/{path}".encode() in commands, path
