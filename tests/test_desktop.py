"""The desktop side as a controller: ``step()``'s contract, and the split flight (vehicle and
controller as two diagrams exchanging frames and commands) against the one-diagram flight."""

import dataclasses
import math
import types

import numpy as np
import pytest

import quadload_drake.flights.trackers as trackers
import quadload_drake.systems.mode_switcher as mode_switcher
import quadload_drake.systems.position_pd as position_pd
from quadload_drake.common.errors import Refusal
from quadload_drake.desktop import DesktopController, fly_split
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification import identify
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.mission import MissionPlan, fly_pass, plan_mission
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.systems.mode_switcher import HOVER
from quadload_drake.world import TRACKERS, Scenario, load_scenario, load_world

UNTIMED = ("wall_time_s", "real_time_factor")  # an outcome's keys that time the simulation


@pytest.fixture(scope="module")
def paper_plan():
    """The paper's swing-up on the paper's LOES, as a mission plan (not rehearsed)."""
    lab = load_world("hummingbird")
    plan = plan_swing(PAPER_LOES, SwingSpec(), verify=False)
    return lab, MissionPlan(SwingSpec(), plan, lab.hover.z, "paper", math.nan, 0.0)


def at_rest(lab, plan, z):
    """The frame (y_Q, z_Q, y_P, z_P) of the vehicle hanging still at the plan's start."""
    y0 = float(plan.loes_state(0.0)[0][0])
    return np.array([y0, z, y0, z - lab.cable.length])


def test_the_controllers_diagram_has_the_links_ports(paper_plan):
    lab, mp = paper_plan
    diagram = DesktopController(lab, PAPER_LOES, mp, "paper").diagram
    assert diagram.num_input_ports() == 1 and diagram.GetInputPort("frame").size() == 4
    assert {
        diagram.get_output_port(i).get_name(): diagram.get_output_port(i).size()
        for i in range(diagram.num_output_ports())
    } == {"command": 2, "stage": 1, "abort": 1}


def test_a_vehicle_at_rest_at_the_start_is_told_to_hover(paper_plan):
    """Eq 20 at the reference: F_des = (m_Q + m_P) g, φ_des = 0, in stage 1."""
    lab, mp = paper_plan
    controller = DesktopController(lab, PAPER_LOES, mp, "paper")
    frame = at_rest(lab, mp.plan, mp.z_cruise)
    for k in range(10):
        command = controller.step(k * 0.01, frame)
        assert command.F_des == pytest.approx(lab.total_mass * lab.gravity, rel=1e-12)
        assert command.phi_des == pytest.approx(0.0, abs=1e-12)
        assert (command.stage, command.abort) == (HOVER, 0)
    assert controller.stage_line() == "t = 0.09 s: stage 1 (hover)"
    assert controller.outcome() == {"stage": HOVER, "stage_name": "hover", "abort": None}


def test_a_frame_below_the_reference_asks_for_more_thrust(paper_plan):
    """Eq 19–20: z_Q 10 cm low → F_des = m (g + K_p,z·0.1) once the estimate has it."""
    lab, mp = paper_plan
    controller = DesktopController(lab, PAPER_LOES, mp, "paper")
    frame = at_rest(lab, mp.plan, mp.z_cruise) - [0.0, 0.1, 0.0, 0.1]
    command = controller.step(0.0, frame)
    expected = lab.total_mass * (lab.gravity + lab.gains.kp_z * 0.1)
    assert command.F_des == pytest.approx(expected, rel=1e-9)
    assert command.since == pytest.approx(position_pd.COMMAND_OFFSET_S, abs=1e-12)


def test_a_missing_frame_is_the_estimators_prediction(paper_plan):
    """A None frame updates the estimate to F x̂ (constant velocity over one period), and frames
    skipped are missing ones."""
    lab, mp = paper_plan
    frame = at_rest(lab, mp.plan, mp.z_cruise)
    moving = frame + [0.003, 0.001, 0.004, 0.0]
    a = DesktopController(lab, PAPER_LOES, mp, "paper")
    a.step(0.0, frame)
    a.step(0.01, moving)
    estimator = a.desktop.estimator.GetMyContextFromRoot(a.context)
    x = estimator.get_discrete_state_vector().CopyToVector()
    a.step(0.02, None)
    predicted = np.r_[x[:4] + 0.01 * x[4:], x[4:]]
    np.testing.assert_allclose(
        estimator.get_discrete_state_vector().CopyToVector(), predicted, rtol=0, atol=1e-12
    )  # (rounding of A x̂ + B z at 1.5 m)
    b = DesktopController(lab, PAPER_LOES, mp, "paper")
    b.step(0.0, frame)
    b.step(0.01, moving)
    skipped = [a.step(0.03, moving), b.step(0.03, moving)]  # b never saw t = 0.02
    assert skipped[0] == skipped[1]


def test_a_frame_goes_to_the_nearest_capture_tick(paper_plan):
    """Jittered stamps give the commands of the exact ones; a frame on the tick of the one
    before changes nothing; t going back or a first frame after 0 is a caller's error."""
    lab, mp = paper_plan
    frame = at_rest(lab, mp.plan, mp.z_cruise)
    frames = [frame + [0.002 * k, -0.001 * k, 0.003 * k, 0.0] for k in range(6)]
    exact = DesktopController(lab, PAPER_LOES, mp, "paper")
    jittered = DesktopController(lab, PAPER_LOES, mp, "paper")
    jitter = [0.0, 0.0004, -0.0003, 0.0049, -0.0049, 0.001]
    for k, f in enumerate(frames):
        assert exact.step(k * 0.01, f) == jittered.step(k * 0.01 + jitter[k], f)
    before = jittered.command
    assert jittered.step(0.0502, frames[0] + 1.0) == before
    with pytest.raises(ValueError):
        jittered.step(0.03, frames[0])
    with pytest.raises(ValueError):
        DesktopController(lab, PAPER_LOES, mp, "paper").step(0.02, frame)


def test_reset_starts_over(paper_plan):
    lab, mp = paper_plan
    controller = DesktopController(lab, PAPER_LOES, mp, "paper")
    frames = [at_rest(lab, mp.plan, mp.z_cruise) + [0.01 * k, 0.0, 0.02 * k, 0.0] for k in range(5)]
    first = [controller.step(k * 0.01, f) for k, f in enumerate(frames)]
    controller.reset()
    assert [controller.step(k * 0.01, f) for k, f in enumerate(frames)] == first


def test_a_refused_plan_has_no_controller(paper_plan):
    lab, mp = paper_plan
    refused = MissionPlan(None, None, math.nan, "window", math.nan, 0.0, refusal="no gap")
    with pytest.raises(Refusal, match="no gap"):
        DesktopController(lab, PAPER_LOES, refused)
    mission = types.SimpleNamespace(
        lab=lab,
        loes=PAPER_LOES,
        mission_plan=refused,
        tracker="replan",
        refused=True,
        refusal="no gap",
    )
    with pytest.raises(Refusal, match="no gap"):
        DesktopController.of_mission(mission)
    record, outcome = fly_split(lab, mission)
    assert record is None and outcome.refused and outcome.reason == "no gap"


@pytest.fixture(scope="module")
def mission():
    """The default world's mission as the lab plans it from its identification flight."""
    scenario = load_scenario("hummingbird")
    lab = scenario.lab
    estimate = identify(fly_identification(scenario).flight_log(), f_max=lab.chirp.f_max)
    mission_plan = plan_mission(lab, estimate.loes)
    assert not mission_plan.refused
    return types.SimpleNamespace(
        scenario=scenario,
        lab=lab,
        loes=estimate.loes,
        mission_plan=mission_plan,
        tracker=lab.mission.tracker,
        refused=False,
        refusal=None,
    )


def assert_same_flight(mission, tracker, scenario=None):
    """fly_split against fly_pass (on ``scenario``, default the mission's): positions within
    1e-6 m, the stages tick for tick and the outcome; and, as the exchange allows it, every
    logged array bit for bit."""
    scenario = scenario or mission.scenario
    one, one_outcome = fly_pass(scenario, mission.loes, mission.mission_plan, tracker=tracker)
    split, split_outcome = fly_split(scenario.truth, mission, tracker)
    assert one.t.size == split.t.size
    np.testing.assert_allclose(split.state[:, :4], one.state[:, :4], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(split.stage, one.stage)
    untimed = dict.fromkeys(UNTIMED, 0.0)
    assert dataclasses.replace(split_outcome, **untimed) == dataclasses.replace(
        one_outcome, **untimed
    )
    for field in ("t", "state", "markers", "tension", "taut", "reference", "stage"):
        np.testing.assert_array_equal(getattr(split, field), getattr(one, field), err_msg=field)
    assert (split.abort_reason, split.slack_window_s) == (one.abort_reason, one.slack_window_s)
    assert split.clearance == one.clearance
    return one_outcome


@pytest.mark.slow
@pytest.mark.parametrize("tracker", TRACKERS)
def test_the_split_flight_is_the_one_diagram_flight(mission, tracker):
    outcome = assert_same_flight(mission, tracker)
    if tracker == "replan":  # (the default flight passes: the comparison covers all stages)
        assert outcome.passed


@pytest.mark.slow
def test_the_split_flight_flies_the_truth_and_decides_on_the_lab(mission):
    """A truth the lab does not know (the link 10 ms slower, the cable 1 cm longer, another
    noise seed): the vehicle's diagram is the truth's and the controller the lab's, as in one
    diagram."""
    lab = mission.lab
    truth = dataclasses.replace(
        lab,
        command_link=dataclasses.replace(lab.command_link, delay_s=0.03),
        cable=dataclasses.replace(lab.cable, length=lab.cable.length + 0.01),
        motion_capture=dataclasses.replace(lab.motion_capture, seed=7),
    )
    assert_same_flight(mission, "replan", Scenario(truth, lab))


@pytest.mark.slow
@pytest.mark.parametrize("offsets", [(0.0, 0.0), (0.005, 0.005), (0.0, 0.005)])
def test_the_split_flight_follows_the_desktops_own_event_timing(mission, monkeypatch, offsets):
    """The decision and command instants moved onto the vehicle's 5 ms grid (where the link
    reads the command at the instant the PD writes it): the split still flies the one-diagram
    flight, its instants being the desktop simulator's own."""
    decision, command = offsets
    monkeypatch.setattr(mode_switcher, "COMPUTE_OFFSET_S", decision)
    monkeypatch.setattr(trackers, "COMPUTE_OFFSET_S", decision)
    monkeypatch.setattr(position_pd, "COMMAND_OFFSET_S", command)
    assert_same_flight(mission, "tvlqr")


def read_csv(path):
    """{column: values} of a CSV file with a header row."""
    header, *rows = path.read_text().splitlines()
    values = np.array([[float(v) for v in row.split(",")] for row in rows])
    return dict(zip(header.split(","), values.T))


@pytest.fixture(scope="module")
def mission_path(mission, tmp_path_factory):
    """The default mission written as a lab takes it out (``mission.json``)."""
    from quadload_drake.report.mission_folder import write_mission

    folder = tmp_path_factory.mktemp("mission")
    write_mission(folder, mission.lab, mission.loes, mission.mission_plan, tracker=mission.tracker)
    return folder / "mission.json"


@pytest.mark.slow
def test_the_mission_file_flies_split_as_the_plan_in_memory(mission, mission_path):
    """from_mission's controller (the plan rebuilt from the file's knots, the re-solve built
    again) flies the in-memory mission's flight, bit for bit."""
    controller = DesktopController.from_mission(mission_path)
    assert controller.tracker == mission.tracker == "replan"
    in_memory, outcome = fly_split(mission.scenario.truth, mission)
    from_file, file_outcome = fly_split(mission.scenario.truth, mission_path)
    np.testing.assert_array_equal(from_file.state, in_memory.state)
    np.testing.assert_array_equal(from_file.stage, in_memory.stage)
    assert file_outcome.passed and outcome.passed


@pytest.mark.slow
def test_replay_of_a_csv_log_and_of_the_same_flight_as_a_bag_write_the_same_commands(
    mission_path, tmp_path, capsys
):
    """idflight writes its flight as a CSV and as a ROS 2 bag (stamps from an epoch); replayed
    through the mission's controller, both give the same commands frame for frame."""
    pytest.importorskip("rosbags")
    from quadload_drake.cli import main

    log, bag = tmp_path / "f.csv", tmp_path / "bag"
    assert main(["idflight", "--csv", str(log), "--bag", str(bag)]) == 0
    out = {}
    for name, source, options in (
        ("csv", log, []),
        ("bag", bag, ["--quad-topic", "/quad/pose", "--load-topic", "/load/pose", "--axis", "x"]),
    ):
        out[name] = tmp_path / f"{name}.csv"
        assert (
            main(
                [
                    "replay",
                    str(source),
                    "--mission",
                    str(mission_path),
                    "--csv",
                    str(out[name]),
                    *options,
                ]
            )
            == 0
        )
    columns = ("t", "F_des", "phi_des", "stage", "abort")
    csv, bag_commands = (read_csv(out[name]) for name in ("csv", "bag"))
    assert list(csv) == list(columns)
    assert csv["t"].size == read_csv(log)["t"].size > 1000
    np.testing.assert_allclose(bag_commands["t"], csv["t"], rtol=0, atol=1e-9)
    for column in columns[1:]:
        np.testing.assert_array_equal(bag_commands[column], csv[column], err_msg=column)
    hover = csv["stage"] == HOVER  # (the chirp's log starts still at the lab's hover point)
    assert hover[0] and csv["t"][0] == 0.0
    assert set(np.unique(csv["stage"])) <= {0, 1, 2, 3, 4}
    assert "wrote" in capsys.readouterr().out


def test_replay_of_a_refused_mission_writes_nothing(tmp_path, paper_plan):
    from quadload_drake.cli import main
    from quadload_drake.report.mission_folder import write_mission

    lab, _ = paper_plan
    refused = MissionPlan(None, None, math.nan, "window", math.nan, 0.0, refusal="no gap")
    write_mission(tmp_path, lab, PAPER_LOES, refused, tracker="replan")
    log = tmp_path / "f.csv"
    log.write_text("t,y_Q,z_Q,y_P,z_P\n" + "".join(f"{k * 0.01},0,1.5,0,0.5\n" for k in range(5)))
    out = tmp_path / "out.csv"
    assert (
        main(["replay", str(log), "--mission", str(tmp_path / "mission.json"), "--csv", str(out)])
        == 3
    )
    assert not out.exists()


@pytest.mark.slow
def test_the_docs_loop_runs_and_hovers(mission, mission_path, tmp_path, monkeypatch, capsys):
    """docs/desktop.md's ```python block, run as a lab would (its mission in m/): at rest at the
    start point, every command is Eq 20's hover, F_des = (m_Q + m_P) g, φ_des = 0."""
    import re
    import shutil
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "desktop.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1
    (tmp_path / "m").mkdir()
    shutil.copy(mission_path, tmp_path / "m" / "mission.json")
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(blocks[0], "docs/desktop.md", "exec"), namespace)
    sent = np.array(namespace["sent"])
    assert sent.shape == (2 * mission.lab.motion_capture.rate_hz, 2)
    np.testing.assert_allclose(sent[:, 0], mission.lab.total_mass * mission.lab.gravity, rtol=1e-9)
    np.testing.assert_allclose(sent[:, 1], 0.0, atol=1e-9)
    assert capsys.readouterr().out.strip().endswith("t = 1.99 s: stage 1 (hover)")


def test_replay_checks_its_output_and_its_mission_before_the_work(tmp_path, capsys):
    from quadload_drake.cli import main

    log = tmp_path / "f.csv"
    log.write_text("t,y_Q,z_Q,y_P,z_P\n" + "".join(f"{k * 0.01},0,1.5,0,0.5\n" for k in range(5)))
    missing = ["replay", str(log), "--mission", str(tmp_path / "none.json"), "--csv"]
    assert main([*missing, str(tmp_path / "no" / "out.csv")]) == 2
    assert main([*missing, str(tmp_path / "out.csv")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and "none.json" in errors[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv"]


def test_the_first_frame_must_be_complete_and_at_zero(paper_plan):
    """A first frame None or not at t = 0 is refused, saying so, and the controller still
    starts at the first complete one."""
    lab, mp = paper_plan
    controller = DesktopController(lab, PAPER_LOES, mp, "paper")
    with pytest.raises(ValueError, match="first frame must be complete"):
        controller.step(0.0, None)
    with pytest.raises(ValueError, match="first frame must be at t = 0"):
        controller.step(0.5, at_rest(lab, mp.plan, mp.z_cruise))
    assert controller.step(0.0, at_rest(lab, mp.plan, mp.z_cruise)).stage == HOVER


def test_the_docs_ros2_node_starts_at_the_first_complete_frame(mission_path, tmp_path, monkeypatch):
    """docs/desktop.md's ROS 2 node, run on stand-in rclpy modules: a quad pose before any load
    pose publishes nothing; the clock starts at the first complete frame, and it hovers."""
    import shutil
    import sys
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "desktop.md").read_text()
    node = next(b.partition("\n")[2] for b in text.split("```")[1::2] if "import rclpy" in b)
    published = []

    def pose(t, y, z):
        stamp = types.SimpleNamespace(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        return types.SimpleNamespace(
            header=types.SimpleNamespace(stamp=stamp),
            pose=types.SimpleNamespace(position=types.SimpleNamespace(x=y, z=z)),
        )

    def spin(desktop):
        y0, z, lab = desktop.y0, desktop.z, desktop.controller.lab
        t0 = 1_700_000_000.0
        desktop.on_quad(pose(t0, y0, z))  # no load pose yet
        for k in range(1, 6):
            t = t0 + k / lab.motion_capture.rate_hz
            desktop.on_load(pose(t, y0, z - lab.cable.length))
            desktop.on_quad(pose(t, y0, z))

    class Node:
        def __init__(self, name):
            controller = DesktopController.from_mission("m/mission.json")
            self.y0 = float(controller.mission_plan.plan.loes_state(0.0)[0][0])
            self.z = controller.mission_plan.z_cruise

        def create_subscription(self, *args):
            pass

        def create_publisher(self, *args):
            return types.SimpleNamespace(publish=published.append)

    modules = {
        "rclpy": types.SimpleNamespace(init=lambda: None, spin=spin),
        "rclpy.node": types.SimpleNamespace(Node=Node),
        "geometry_msgs.msg": types.SimpleNamespace(PoseStamped=object),
        "std_msgs.msg": types.SimpleNamespace(
            Float64MultiArray=lambda data: types.SimpleNamespace(data=data)
        ),
    }
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    (tmp_path / "m").mkdir()
    shutil.copy(mission_path, tmp_path / "m" / "mission.json")
    monkeypatch.chdir(tmp_path)
    exec(compile(node, "docs/desktop.md", "exec"), {})
    lab = DesktopController.from_mission(mission_path).lab
    assert len(published) == 5
    np.testing.assert_allclose(
        [m.data for m in published], [[lab.total_mass * lab.gravity, 0.0]] * 5, atol=1e-9
    )


@pytest.mark.slow
def test_replay_feeds_a_lost_frame_to_the_controller_as_none(mission_path, tmp_path):
    """A log missing 60 rows (0.6 s, longer than identify's --max-gap) and one more, and the
    same log with those rows' cells empty or NaN: replay sends each lost frame to step() as None,
    as a live loop would, not a spline through the gap; --max-gap is bad input."""
    from quadload_drake.cli import main

    log = tmp_path / "f.csv"
    assert main(["idflight", "--csv", str(log)]) == 0
    header, *rows = log.read_text().splitlines()
    lost, missing = set(range(300, 360)), set(range(300, 360)) | {500}
    (tmp_path / "dropped.csv").write_text(
        "\n".join([header] + [r for k, r in enumerate(rows) if k not in missing]) + "\n"
    )
    cells = [r.split(",") for r in rows]
    for k in lost:
        cells[k][3] = ""  # the load occluded
    cells[500][2] = "nan"  # one quad cell lost
    (tmp_path / "nan.csv").write_text("\n".join([header] + [",".join(c) for c in cells]) + "\n")
    values = read_csv(log)
    controller = DesktopController.from_mission(mission_path)
    expected = []
    for k, t in enumerate(values["t"]):
        frame = [values[name][k] for name in ("y_Q", "z_Q", "y_P", "z_P")]
        command = controller.step(t, None if k in missing else frame)
        expected.append((command.F_des, command.phi_des, command.stage, command.abort))
    expected = np.array(expected)
    for name, kept in (
        ("dropped", [k for k in range(len(rows)) if k not in missing]),
        ("nan", range(len(rows))),
    ):
        out = tmp_path / f"{name}.out.csv"
        assert (
            main(
                [
                    "replay",
                    str(tmp_path / f"{name}.csv"),
                    "--mission",
                    str(mission_path),
                    "--csv",
                    str(out),
                ]
            )
            == 0
        )
        got = read_csv(out)
        np.testing.assert_allclose(got["t"], values["t"][list(kept)], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(
            np.column_stack([got[c] for c in ("F_des", "phi_des", "stage", "abort")]),
            expected[list(kept)],
            err_msg=name,
        )
    assert (
        main(
            [
                "replay",
                str(log),
                "--mission",
                str(mission_path),
                "--csv",
                str(tmp_path / "x.csv"),
                "--max-gap",
                "1",
            ]
        )
        == 2
    )
    assert not (tmp_path / "x.csv").exists()


def test_the_page_says_which_tick_blocks_and_for_how_long():
    """docs/desktop.md does not promise that step() never blocks: it names the tick on which
    stage 4 plans the stop, its cost and what the vehicle does meanwhile."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "desktop.md").read_text()
    assert "never blocks" not in text
    flat = " ".join(text.split())
    assert "the tick on which stage 4 begins" in flat and "`plan_stop`" in flat
    assert "50–65 ms" in flat and "the vehicle flies on the last command sent" in flat
