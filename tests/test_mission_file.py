"""The mission file: what plan --mission writes is what fly --mission flies, bit for bit."""

import dataclasses
import json

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.identification.loes import Loes
from quadload_drake.mission import fly_pass, plan_mission
from quadload_drake.mission.mission_file import digest, read_mission
from quadload_drake.report.mission_folder import write_mission
from quadload_drake.world import TRACKERS, World, as_scenario

LOES = Loes(-0.976, 3.11, 0.0056)  # the default world's identification (README)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The default world's mission planned on its identified LOES, written and read back."""
    lab = World()
    mission_plan = plan_mission(lab, LOES)
    folder = tmp_path_factory.mktemp("mission")
    write_mission(folder, lab, LOES, mission_plan)
    return lab, mission_plan, folder


def test_a_mission_read_back_is_the_mission_planned(planned):
    lab, mission_plan, folder = planned
    assert sorted(p.name for p in folder.iterdir()) == ["mission.json", "plan.png", "setpoints.csv"]
    mission = read_mission(folder / "mission.json")
    assert mission.lab == lab and mission.loes == LOES and not mission.refused
    assert mission.tracker == lab.mission.tracker
    read, made = mission.mission_plan, mission_plan
    assert (read.spec, read.z_cruise, read.dive_m, read.slack, read.terminal) == (
        made.spec,
        made.z_cruise,
        made.dive_m,
        made.slack,
        made.terminal,
    )
    assert read.verdict.go and read.verdict.checks.keys() == made.verdict.checks.keys()
    t = np.linspace(-0.5, made.plan.tf + 0.5, 2001)  # (clamped outside [0, t_F])
    for name in ("reference", "loes_state", "y_e_pred"):
        assert np.array_equal(
            np.asarray(getattr(read.plan, name)(t)), np.asarray(getattr(made.plan, name)(t))
        ), name
    assert (
        read.plan.input_trajectory.get_segment_times()
        == made.plan.input_trajectory.get_segment_times()
    )
    assert mission.data["stop"]["target_y"] == lab.window.wall_y + lab.mission.hover_beyond_m


def test_the_setpoint_file_holds_the_cruise_altitude(planned):
    _, mission_plan, folder = planned
    lines = (folder / "setpoints.csv").read_text().splitlines()
    assert lines[0] == "t,y_r,yd_r,ydd_r,z_r,y_e_pred"
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(mission_plan.plan.tf)
    assert np.allclose(np.diff(rows[:, 0]), 0.02)
    assert np.all(rows[:, 4] == float(f"{mission_plan.z_cruise:.9g}"))  # (the file's 9 digits)


def test_the_digest_covers_every_field(planned, tmp_path):
    _, _, folder = planned
    data = json.loads((folder / "mission.json").read_text())
    assert data["schema"] == 1 and data["digest"] == digest(data)
    edited = dict(data, z_cruise=data["z_cruise"] + 0.01)
    (tmp_path / "edited.json").write_text(json.dumps(edited))
    with pytest.raises(InputError, match="digest"):
        read_mission(tmp_path / "edited.json")
    other = dict(data, schema=2)
    other["digest"] = digest(other)
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(InputError, match="schema 2"):
        read_mission(tmp_path / "other.json")


@pytest.mark.parametrize("schema", [1.0, True, "1"])
def test_the_schema_is_the_integer_one(schema, planned, tmp_path):
    _, _, folder = planned
    data = json.loads((folder / "mission.json").read_text())
    other = dict(data, schema=schema)
    other["digest"] = digest(other)
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(InputError, match="schema"):
        read_mission(tmp_path / "other.json")


def test_the_same_mission_has_the_same_digest_whatever_its_solve_time(planned):
    """The plan's wall times are kept apart (``timing``, not digested): the same inputs give the
    same digest; the two predicted clearances are named for what each is."""
    import dataclasses

    from quadload_drake.mission.mission_file import MissionFile, mission_data

    lab, mission_plan, folder = planned
    slower = dataclasses.replace(
        mission_plan,
        plan=dataclasses.replace(
            mission_plan.plan, solve_time_s=mission_plan.plan.solve_time_s + 1.0, build_time_s=9.0
        ),
    )
    one, other = mission_data(lab, LOES, mission_plan), mission_data(lab, LOES, slower)
    assert one["digest"] == other["digest"] and one["timing"] != other["timing"]
    assert other["timing"]["plan"] == {
        "solve_time_s": mission_plan.plan.solve_time_s + 1.0,
        "build_time_s": 9.0,
    }
    assert "solve_time_s" not in one["plan"] and "predicted_clearance_m" not in one
    assert one["search_clearance_m"] == mission_plan.predicted_clearance_m
    assert one["verdict"]["predicted_clearance_m"] == mission_plan.verdict.passage.least_clearance_m
    read = read_mission(folder / "mission.json")
    assert read.plan.solve_time_s == mission_plan.plan.solve_time_s
    assert {f.name for f in dataclasses.fields(MissionFile)} == {
        "path",
        "lab",
        "loes",
        "mission_plan",
        "tracker",
        "data",
    }
    assert (
        (read.refused, read.refusal)
        == (False, None)
        == (read.mission_plan.refused, read.mission_plan.refusal)
    )


def test_a_recorded_number_is_read_in_one_place():
    """beliefs and the mission file read JSON numbers alike: null is NaN, a bool is bad input."""
    import math

    from quadload_drake.common.outputs import json_number

    assert math.isnan(json_number(None, "x")) and json_number(2, "x") == 2.0
    for bad in (True, "1"):
        with pytest.raises(InputError, match="x must be a number"):
            json_number(bad, "x")


@pytest.mark.slow
@pytest.mark.parametrize("tracker", [None, *TRACKERS])
def test_the_mission_read_back_flies_as_the_mission_planned(tracker, planned):
    """The same FlightRecord, bit for bit, with the mission's tracker (None) and with each
    tracker asked for: the gains, the re-solve and the stop rebuilt from the recorded numbers."""
    lab, mission_plan, folder = planned
    mission = read_mission(folder / "mission.json")
    flown, outcome = fly_pass(as_scenario(lab), LOES, mission_plan, tracker=tracker)
    again, outcome_again = fly_pass(
        as_scenario(mission.lab), mission.loes, mission.mission_plan, tracker=tracker
    )
    assert np.array_equal(flown.t, again.t) and np.array_equal(flown.state, again.state)
    assert np.array_equal(flown.stage, again.stage)
    assert outcome == dataclasses.replace(
        outcome_again, wall_time_s=outcome.wall_time_s, real_time_factor=outcome.real_time_factor
    )
    if tracker in (None, "replan"):
        assert outcome.passed


@pytest.mark.slow
def test_fly_mission_is_judged_on_the_truth_it_is_given(planned, tmp_path):
    """The same mission on a truth whose gap is 30 cm higher than the lab measured: flown as it
    was planned (no new verdict, no new altitude), and it fails there (exit 1)."""
    from quadload_drake.cli import main

    _, mission_plan, folder = planned
    truth, out = tmp_path / "truth.yaml", tmp_path / "o.json"
    truth.write_text("window: {gap_bottom: 1.2}\nlab: {window: {gap_bottom: 0.9}}\n")
    mission = folder / "mission.json"
    assert main(["fly", "--mission", str(mission), "--world", str(truth), "--json", str(out)]) == 1
    outcome = json.loads(out.read_text())
    assert not outcome["passed"] and not outcome["refused"]
    assert outcome["z_cruise"] == mission_plan.z_cruise
    assert outcome["contacts"] or outcome["aborted"]


# --- the verbs: plan --mission DIR and fly --mission FILE ---------------------------------------


def _one_line_error(capsys):
    err = capsys.readouterr().err
    return err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "extra",
    [
        ["--csv", "p.csv"],
        ["--json", "p.json"],
        ["--tf", "4"],
        ["--model", "loes"],
        ["--solver", "osqp"],
        ["--y0", "0.5"],
    ],
)
def test_plan_mission_takes_no_problem_of_its_own(extra, tmp_path, capsys, monkeypatch):
    from quadload_drake.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["plan", "--loes", "-0.976,3.11,0.0056", "--mission", "m", *extra]) == 2
    assert _one_line_error(capsys) and list(tmp_path.iterdir()) == []


def test_plan_mission_needs_a_loes_and_a_spec_gives_only_its_loes(tmp_path, capsys):
    from quadload_drake.cli import main

    folder = tmp_path / "m"
    assert main(["plan", "--mission", str(folder)]) == 2
    assert _one_line_error(capsys)
    spec = tmp_path / "spec.yaml"
    spec.write_text("loes: {K: -0.976, wn: 3.11, zeta: 0.0056}\nswing: {tf_min: 4, tf_max: 4}\n")
    assert main(["plan", "--spec", str(spec), "--mission", str(folder)]) == 2
    assert _one_line_error(capsys) and not folder.exists()


def test_plan_mission_never_writes_into_a_folder_that_holds_something(tmp_path, capsys):
    from quadload_drake.cli import main

    (tmp_path / "notes.txt").write_text("mine")
    assert main(["plan", "--loes", "-0.976,3.11,0.0056", "--mission", str(tmp_path)]) == 2
    assert _one_line_error(capsys) and [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize(
    "extra", [["--plan", "p.csv"], ["--loes", "-1,3.13,0.01"], ["--z", "1.5"], ["--dive", "0.25"]]
)
def test_fly_mission_takes_no_choice_of_its_own(extra, planned, tmp_path, capsys):
    from quadload_drake.cli import main

    _, _, folder = planned
    out = tmp_path / "o.json"
    assert main(["fly", "--mission", str(folder / "mission.json"), *extra, "--json", str(out)]) == 2
    assert _one_line_error(capsys) and not out.exists()


def test_fly_mission_refuses_an_edited_file_or_another_schema(planned, tmp_path, capsys):
    from quadload_drake.cli import main

    _, _, folder = planned
    data = json.loads((folder / "mission.json").read_text())
    for name, content in (
        ("edited", dict(data, dive_m=0.5)),
        ("other", dict(data, schema=2, digest=digest(dict(data, schema=2)))),
    ):
        path, out = tmp_path / f"{name}.json", tmp_path / f"{name}-out.json"
        path.write_text(json.dumps(content))
        assert main(["fly", "--mission", str(path), "--json", str(out)]) == 2
        assert _one_line_error(capsys) and not out.exists()


def test_a_refused_mission_is_written_alone_and_not_flown(tmp_path, capsys):
    """A 0.1 m gap: plan --mission exits 3 with the reason on stderr and writes mission.json
    alone, refused, with the binding check and its numbers; fly --mission exits 3, not flown."""
    from quadload_drake.cli import main

    world, folder = tmp_path / "w.yaml", tmp_path / "m"
    world.write_text("window: {gap_bottom: 1.4, gap_height: 0.1}\n")
    loes = "-0.976,3.11,0.0056"  # K, ω_n, ζ
    assert main(["plan", "--loes", loes, "--world", str(world), "--mission", str(folder)]) == 3
    assert "gap is 10.0 cm high" in capsys.readouterr().err
    assert [p.name for p in folder.iterdir()] == ["mission.json"]
    data = json.loads((folder / "mission.json").read_text())
    assert data["refused"] and data["plan"] is None and "gap" in data["refusal"]
    assert data["binding"] == {"check": "fit", "value": 0.1, "limit": pytest.approx(0.2)}
    out = tmp_path / "o.json"
    assert main(["fly", "--mission", str(folder / "mission.json"), "--json", str(out)]) == 3
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and outcome["contacts"] == [] and outcome["min_clearance_m"] is None


@pytest.mark.slow
@pytest.mark.parametrize("world_file", [False, True])
def test_the_lab_chain_runs_from_a_chirp_log_to_a_passing_flight(
    world_file, tmp_path, capsys, monkeypatch
):
    """The README's lab chain, four commands (and the same with --world a file of the default
    world, as `world` prints it): idflight, identify, plan --mission, fly --mission passes."""
    from quadload_drake.cli import main

    monkeypatch.chdir(tmp_path)
    world = []
    if world_file:
        assert main(["world"]) == 0
        (tmp_path / "lab.yaml").write_text(capsys.readouterr().out)
        world = ["--world", "lab.yaml"]
    assert main(["idflight", *world, "--csv", "f.csv"]) == 0
    assert main(["identify", "f.csv", *world, "--json", "loes.json"]) == 0
    assert main(["plan", "--loes", "loes.json", *world, "--mission", "m"]) == 0
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == [
        "mission.json",
        "plan.png",
        "setpoints.csv",
    ]
    data = json.loads((tmp_path / "m" / "mission.json").read_text())
    assert set(data["verdict"]["checks"]) >= {"cable", "mass", "clearance"}
    assert data["identification"]["wn_std"] > 0 and data["tracker"]["name"] == "replan"
    assert main(["fly", "--mission", "m/mission.json", "--json", "o.json"]) == 0
    outcome = json.loads((tmp_path / "o.json").read_text())
    assert outcome["passed"] and outcome["tracker"] == "replan"
    assert outcome["z_cruise"] == data["z_cruise"] and outcome["dive_m"] == data["dive_m"]
