"""The mission file: what plan --mission writes is what fly --mission flies, bit for bit."""

import json

import numpy as np
import pytest

from quadload_drake.errors import InputError
from quadload_drake.loes import Loes
from quadload_drake.mission import fly_pass, plan_mission
from quadload_drake.mission_file import digest, read_mission, write_mission
from quadload_drake.world import World, as_scenario

LOES = Loes(-0.976, 3.11, 0.0056)   # the default world's identification (README)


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
        made.spec, made.z_cruise, made.dive_m, made.slack, made.terminal)
    assert read.verdict.go and read.verdict.checks.keys() == made.verdict.checks.keys()
    t = np.linspace(-0.5, made.plan.tf + 0.5, 2001)   # (clamped outside [0, t_F])
    for name in ("reference", "loes_state", "y_e_pred"):
        assert np.array_equal(np.asarray(getattr(read.plan, name)(t)),
                              np.asarray(getattr(made.plan, name)(t))), name
    assert read.plan.input_trajectory.get_segment_times() == \
        made.plan.input_trajectory.get_segment_times()
    assert mission.stop_target_y == lab.window.wall_y + lab.mission.hover_beyond_m


def test_the_setpoint_file_holds_the_cruise_altitude(planned):
    lab, mission_plan, folder = planned
    lines = (folder / "setpoints.csv").read_text().splitlines()
    assert lines[0] == "t,y_r,yd_r,ydd_r,z_r,y_e_pred"
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(mission_plan.plan.tf)
    assert np.allclose(np.diff(rows[:, 0]), 0.02)
    assert np.all(rows[:, 4] == pytest.approx(mission_plan.z_cruise, abs=1e-9))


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


@pytest.mark.slow
def test_the_mission_read_back_flies_as_the_mission_planned(planned):
    lab, mission_plan, folder = planned
    mission = read_mission(folder / "mission.json")
    flown, outcome = fly_pass(as_scenario(lab), LOES, mission_plan)
    again, outcome_again = fly_pass(as_scenario(mission.lab), mission.loes, mission.mission_plan)
    assert np.array_equal(flown.t, again.t) and np.array_equal(flown.state, again.state)
    assert np.array_equal(flown.stage, again.stage)
    assert outcome["passed"] and outcome_again["passed"]
