"""The window mission (paper §IV-B/C) on the hybrid plant: a pass, its verdict, its stop, the
paper's own experiment beside it."""

import dataclasses
import json
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from quadload_drake import cli
from quadload_drake.common.errors import Infeasible
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.flights.trackers import tracker_named
from quadload_drake.flights.vehicle import FlightRecord
from quadload_drake.flights.window_flight import fly_window
from quadload_drake.geometry.clearance import BODIES, EDGES, clearance_table
from quadload_drake.identification import identify
from quadload_drake.identification.loes import Loes
from quadload_drake.mission import (
    PAPER_BASELINE,
    PASS_CLEARANCE_M,
    REST_SPEED,
    evaluate_flight,
    plan_mission,
    run_mission,
)
from quadload_drake.mission.verdict import preflight
from quadload_drake.planning.collocation import available_solvers, plan_swing
from quadload_drake.planning.setpoints import SetpointPlan
from quadload_drake.planning.terminal import (
    PAPER_XF,
    STOP_LOAD_GIVES,
    centred_altitude,
    plan_stop,
    stop_spec,
)
from quadload_drake.systems.mode_switcher import (
    ABORT,
    ABORT_TRACKING,
    FOLLOW,
    PASSED,
    Abort,
    ModeSwitcher,
    Stage,
    SwitcherPlan,
)
from quadload_drake.systems.motion_capture import ESTIMATE_NAMES, Estimate
from quadload_drake.world import (
    TRACKERS,
    CommandLink,
    Load,
    Mission,
    MotionCapture,
    Scenario,
    World,
)

NOMINAL_LOES = Loes(K=-1.0, wn=3.13, zeta=0.01)


@pytest.fixture(scope="module")
def demo():
    return run_mission(World(), trackers=TRACKERS, paper_baseline=True)


def level_traverse(y0, y1, duration, rate=50.0):
    """Setpoints of a smooth (quintic) level move from y0 to y1 with the load hanging."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    s = t / duration
    d = y1 - y0
    y = y0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ydd = d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return SetpointPlan(t, y, yd, ydd, np.zeros_like(t))


@pytest.mark.skipif(
    "snopt" not in available_solvers(), reason="SNOPT is not available in this Drake build"
)
@pytest.mark.slow
def test_the_missions_own_plan_is_snopts_optimum_without_snopt(demo):
    mp = demo.mission_plan
    snopt = plan_swing(demo.estimate.loes, mp.spec, model="pendulum", solver="snopt", verify=False)
    assert (mp.plan.solver, mp.plan.method) == ("closed form", "SCP")
    assert mp.plan.cost == pytest.approx(snopt.cost, rel=1e-4)


@pytest.mark.slow
def test_level_flight_without_swing_hits_the_lower_edge(demo):
    """Negative control: at the mission's cruise altitude, flown level with the load hanging
    (the system, 1.08 m tall, is taller than the 1.0 m gap), the load hits the lower edge."""
    world = demo.world
    plan = level_traverse(0.0, world.window.wall_y + 1.0, 6.0)
    record = fly_window(
        world, plan, NOMINAL_LOES, z_cruise=demo.mission_plan.z_cruise, tracker="paper"
    )
    report = record.clearance
    assert report["collided"]
    assert report["contacts"][0]["edge"] == "lower"


@pytest.mark.slow
def test_default_mission_passes_with_margin(demo):
    outcome = demo.default
    assert outcome.passed, outcome.cause
    assert all(v >= PASS_CLEARANCE_M for v in outcome.min_clearance_m.values())
    assert not outcome.contacts and not outcome.aborted


@pytest.mark.slow
def test_system_hovers_past_the_wall_afterwards(demo):
    hover = demo.default.hover_after
    world = demo.world
    assert hover.beyond_wall and hover.speed < REST_SPEED
    assert hover.y == pytest.approx(world.window.wall_y + world.mission.hover_beyond_m, abs=0.1)


@pytest.mark.slow
def test_cable_events_alternate_from_the_taut_hover(demo):
    """The cable hangs taut at the start: its events go slack, taut, slack, … in time order."""
    events = demo.default.cable_events
    assert [e.to for e in events] == ["slack", "taut"] * (len(events) // 2) + ["slack"] * (
        len(events) % 2
    )
    assert all(a.t < b.t for a, b in zip(events, events[1:]))


@pytest.mark.slow
def test_each_cable_event_is_where_the_logged_mode_changes(demo):
    record = demo.flights[demo.world.mission.tracker]
    for event in demo.default.cable_events:
        i = int(np.argmin(np.abs(record.t - event.t)))
        assert bool(record.taut[i]) == (event.to == "taut") != bool(record.taut[i - 1])


@pytest.mark.slow
def test_the_cable_never_pushes(demo):
    assert demo.flights[demo.world.mission.tracker].min_tension_n >= 0.0


@pytest.mark.slow
def test_paper_experiment_is_flown_whatever_its_verdict(demo):
    """The paper had no verdict before stage II: its experiment is flown as it was, whole and
    never aborted, though in the default world the verdict refuses it; it is reported with that
    verdict, whose rehearsal foresaw the flight's first contact and least clearance."""
    record, outcome = demo.flights[PAPER_BASELINE], demo.outcomes[PAPER_BASELINE]
    verdict, rehearsal = outcome.verdict, outcome.verdict.rehearsal
    assert not verdict.go and not outcome.refused and not outcome.aborted
    assert record.t[-1] == demo.flights[demo.world.mission.tracker].t[-1]  # flown whole
    assert ABORT not in record.stage and FOLLOW in record.stage
    first = outcome.contacts[0]
    assert (rehearsal.body, min(rehearsal.by_edge_m, key=rehearsal.by_edge_m.get)) == (
        first["body"],
        first["edge"],
    )
    assert rehearsal.least_clearance_m == pytest.approx(
        min(outcome.min_clearance_m.values()), abs=0.005
    )  # the lab knows the default world


@pytest.mark.slow
def test_a_baseline_that_fails_names_its_cause(demo):
    """The paper's experiment fails in the default world, and its cause names the body, the
    edge and the time of the flight's first contact, as the recorded states show it: the first
    sample of that body inside the wall, at that edge, is the first capture frame after it."""
    record, outcome = demo.flights[PAPER_BASELINE], demo.outcomes[PAPER_BASELINE]
    assert not outcome.passed
    body, edge, t = re.fullmatch(
        r"(\w+) hit the (\w+) edge at t = ([0-9.]+) s", outcome.cause
    ).groups()
    distance, nearest = clearance_table(demo.world, record.state)
    i, b = np.argwhere(distance < 0.0)[0]  # the first sample with a body inside the wall
    assert (BODIES[b], EDGES[nearest[i, b]]) == (body, edge)
    frame = 1.0 / demo.world.motion_capture.rate_hz
    assert float(t) - 0.005 <= record.t[i] <= float(t) + frame + 0.005  # (t to 2 decimals)


@pytest.mark.slow
def test_plan_comes_from_the_identified_loes_not_the_truth():
    """Change only the truth's dynamics (the load's drag, which no planner input reads): the
    identification sees it, and the plan changes through the identified LOES alone."""
    base, draggy = World(), World(load=Load(drag_coefficient=4.0))
    estimates = [
        identify(fly_identification(w).flight_log(), f_max=w.chirp.f_max) for w in (base, draggy)
    ]
    assert estimates[1].zeta > 2 * estimates[0].zeta
    plans = [
        plan_mission(w, e.loes, terminal="paper").plan for w, e in zip((base, draggy), estimates)
    ]
    assert abs(plans[0].cost - plans[1].cost) > 1e-3
    replanned = plan_mission(base, estimates[1].loes, terminal="paper").plan
    assert replanned.cost == pytest.approx(plans[1].cost, rel=1e-9)


@pytest.mark.slow
def test_plan_too_fast_for_the_vehicle_is_refused_before_stage_two(tmp_path):
    """t_F = 2 s needs ~10 m/s² (a 44° tilt); the vehicle tilts 40° at most: the verdict refuses
    it, naming the tilt with its numbers, and ``fly`` exits 3 without flying into the wall."""
    world = World()
    spec = plan_mission(world, NOMINAL_LOES, terminal="paper").spec
    fast = dataclasses.replace(
        spec,
        tf_min=2.0,
        tf_max=2.0,
        u_min=-15.0,
        u_max=15.0,
        x_min=[-3.0, -6.0, -0.7, -6.0],
        x_max=[3.0, 6.0, 0.7, 6.0],
    )
    plan = plan_swing(NOMINAL_LOES, fast)
    verdict = preflight(world, NOMINAL_LOES, plan, z_cruise=centred_altitude(world, PAPER_XF[2]))
    assert not verdict.go and not verdict.checks["tilt"][2]
    assert "tilt limit 0.70 rad allows 8.26 m/s²" in verdict.reason
    csv, out = tmp_path / "fast.csv", tmp_path / "out.json"
    csv.write_text(plan.setpoints_csv())
    assert (
        cli.main(["fly", "--plan", str(csv), "--loes", "-1.0,3.13,0.01", "--json", str(out)]) == 3
    )
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and outcome["min_clearance_m"] is None and "tilt" in outcome["reason"]


def test_a_tracker_is_built_from_its_name_and_an_unknown_name_is_bad_input():
    """Every tracker a world may name is the Tracker of that name: the paper's alone without the
    cable's pull, the feed-forward of feedforward and tvlqr one actuation latency ahead, tvlqr's
    gains the LQR's K(τ) and the others' Eq 18's PD, replan alone re-solving, tvlqr and replan
    configured by the LQR's weights; another name is an InputError."""
    from quadload_drake.common.errors import InputError
    from quadload_drake.flights.trackers import actuation_latency

    world, tf = World(), 5.0
    trackers = {name: tracker_named(name) for name in TRACKERS}
    assert [tracker.name for tracker in trackers.values()] == list(TRACKERS)
    assert [n for n, t in trackers.items() if not t.cable_feedforward] == ["paper"]
    assert {n: t.lead(world) for n, t in trackers.items()} == {
        "paper": 0.0,
        "feedforward": actuation_latency(world),
        "tvlqr": actuation_latency(world),
        "replan": 0.0,
    }
    k = world.gains
    for name, tracker in trackers.items():
        gains = [tuple(tracker.gains(world, NOMINAL_LOES, tf)(tau)) for tau in (0.0, 2.5, tf)]
        if name == "tvlqr":  # time-varying, with feedback on the swing
            assert gains[0] != gains[1] and all(g[2] != 0.0 for g in gains)
        else:
            assert gains == [(k.kp_y, k.kd_y, 0.0, 0.0)] * 3, name
    assert [n for n, t in trackers.items() if t.replans] == ["replan"]
    assert [n for n, t in trackers.items() if t.lqr] == ["tvlqr", "replan"]
    with pytest.raises(InputError, match="unknown tracker 'pid'"):
        tracker_named("pid")


@pytest.mark.parametrize("tracker", ["paper", "tvlqr"])
def test_abort_prediction_is_the_closed_loop_loes(tracker):
    """The mode switcher's terminal prediction r(τ)·e(τ) equals the LOES closed by the
    tracker's gains, simulated from the error e(τ) to t_F."""
    from scipy.integrate import solve_ivp

    from quadload_drake.systems.mode_switcher import terminal_sensitivity

    world, tf = World(), 5.0
    gains = tracker_named(tracker).gains(world, NOMINAL_LOES, tf)
    rows = terminal_sensitivity(NOMINAL_LOES, gains, tf, 0.02)
    A, B = NOMINAL_LOES.A, NOMINAL_LOES.B[:, 0]
    error = np.array([0.05, -0.1, 0.04, 0.2])
    for tau in (0.0, 2.0, 4.5):
        sol = solve_ivp(
            lambda t, e: (A - np.outer(B, gains(t))) @ e, (tau, tf), error, rtol=1e-10, atol=1e-12
        )
        k = int(round(tau / 0.02))
        assert rows[k] @ error == pytest.approx(sol.y[2, -1], abs=1e-6)


def settled_record(world, stop_at, swing_deg, decay_s):
    """A synthetic flight: the quad crosses the wall at t = 1 s at 2 m/s, brakes to rest at
    ``stop_at`` m past the far face by t = 3 s, the load swinging with amplitude ``swing_deg``
    decaying with time constant ``decay_s``; clear of the wall by 10 cm throughout."""
    t = np.arange(0.0, 10.0, 0.01)
    far = world.window.wall_y + 0.5 * world.window.thickness
    y_pass = far + world.quadrotor.arm_length
    s = np.clip((t - 1.0) / 2.0, 0.0, 1.0)
    y = np.where(
        t < 1.0,
        y_pass - 2.0 * (1.0 - t),
        y_pass + (far + stop_at - y_pass) * (10 * s**3 - 15 * s**4 + 6 * s**5),
    )
    state = np.zeros((t.size, 10))
    state[:, 0], state[:, 1], state[:, 4] = y, 1.7, world.cable.length
    state[:, 5] = np.gradient(y, t)
    state[:, 3] = (
        np.radians(swing_deg) * np.exp(-np.maximum(t - 1.0, 0.0) / decay_s) * np.sin(3.1 * t)
    )
    clearance = {
        "min_clearance_m": {"quad": 0.1, "cable": 0.1, "load": 0.1},
        "min_clearance_time_s": {"quad": 1.0, "cable": 1.0, "load": 1.0},
        "contacts": [],
        "collided": False,
    }
    return FlightRecord(
        t=t,
        markers=state[:, [0, 1, 0, 1]],
        state=state,
        tension=np.ones(t.size),
        taut=np.ones(t.size, bool),
        reference=np.zeros((t.size, 4)),
        wall_time_s=1.0,
        stage=np.full(t.size, PASSED),
        clearance=clearance,
    )


PLAN = SetpointPlan(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))


@pytest.mark.parametrize(
    "stop_at, swing_deg, decay_s, cause",
    [
        (1.0, 30.0, 1.0, None),  # rest 1.0 m past, swing 30° → 2° in 3 s
        (1.7, 30.0, 1.0, "did not settle: ran 1.70 m past"),  # beyond the 1.5 m room
        (
            1.0,
            30.0,
            20.0,
            "did not settle: swing over 10 deg",
        ),  # barely damped: still 23° after 5 s
    ],
)
def test_the_pass_ends_in_a_stop(stop_at, swing_deg, decay_s, cause):
    """A pass needs the vehicle at rest within 1.5 m of the wall's far face and the swing under
    10° within 5 s of the pass; the stopping distance, the peak speed and the swing are reported."""
    world = World(mission=Mission(start=0.0))
    outcome = evaluate_flight(world, settled_record(world, stop_at, swing_deg, decay_s), PLAN)
    after = outcome.after_pass
    assert after.stopping_distance_m == pytest.approx(stop_at, abs=1e-6)
    assert after.peak_speed_after_pass == pytest.approx(
        1.875 * (stop_at - 0.17) / 2.0, rel=0.02
    )  # quintic
    assert after.largest_swing_deg_after_pass <= swing_deg
    assert outcome.passed == (cause is None)
    if cause:
        assert outcome.cause.startswith(cause)


def test_an_in_flight_stop_that_cannot_keep_the_load_off_the_wall_lets_it_come_nearest():
    """Quad and load just past the wall, the load swinging back at 0.9 m/s 12 cm from the far face
    (a gusted 0.8 m pass): no stop keeps it off the wall, so the planning-time stop refuses it,
    but the in-flight one plans the stop of the least eased load bound that fits (braking
    forward, the quad never back towards the wall), not a hover that would pull it back."""
    world = World()
    entry = (2.268, 1.624, -0.116, -2.517)  # (y_Q, ẏ_Q, y_e, ẏ_e) as stage IV began
    far = world.window.wall_y + 0.5 * world.window.thickness
    touching = far + world.load.radius
    assert plan_stop(world, NOMINAL_LOES, entry) is None
    stop = plan_stop(world, NOMINAL_LOES, entry, in_flight=True)
    tau = np.linspace(0.0, stop.tf, 601)
    y_q, _, y_e, _ = np.hstack([stop.loes_state(t) for t in tau])
    give = next(g for g in STOP_LOAD_GIVES if touching - (y_q + y_e).min() <= g + 1e-6)
    eased = [g for g in STOP_LOAD_GIVES if g < give]
    for g in eased:  # no smaller give fits
        with pytest.raises(Infeasible):
            plan_swing(
                NOMINAL_LOES,
                stop_spec(world, entry, margin=0.05, share=1.0, load_give=g),
                verify=False,
            )
    assert 0.0 < touching - (y_q + y_e).min() <= give + 1e-6
    assert float(stop.reference(0.0)[2][0]) > 0.0 and y_q.min() >= entry[0] - 1e-6


def test_stage_three_drops_its_damping_once_the_load_swings_back():
    """Stage III follows the load's (y_P, ẏ_P) with Eq 18's PD while the load moves away from the
    wall; once it swings back (ẏ_P ≤ 0) the follower keeps its position gain and drops its
    damping, latched, so the quad is not braked to the load's speed (braking would pull the
    load, through the cable, back onto the wall); the reference is still the load's."""
    world = World()
    plan = level_traverse(0.0, 1.0, 2.0)
    gains = tracker_named("paper").gains(world, NOMINAL_LOES, plan.tf)
    switcher = ModeSwitcher(
        world, SwitcherPlan(plan=plan, loes=NOMINAL_LOES, gains=gains, y0=0.0, z_cruise=1.5)
    )
    context = switcher.CreateDefaultContext()
    follow = world.mission.start + plan.tf + 0.01
    context.SetTime(follow)
    simulator = Simulator(switcher, context)
    estimate = Estimate(np.zeros(len(ESTIMATE_NAMES)))
    estimate.y_Q, estimate.z_Q, estimate.y_P, estimate.z_P = 1.5, 1.5, 2.1, 0.7  # load ahead
    k = world.gains

    def fly_on(yd_p, seconds=0.05):
        estimate.yd_Q, estimate.yd_P = 2.0, yd_p
        switcher.GetInputPort("estimate").FixValue(context, estimate[:])
        simulator.AdvanceTo(context.get_time() + seconds)
        assert switcher.stage(context) == FOLLOW
        assert switcher.GetOutputPort("reference").Eval(context)[:2] == pytest.approx((2.1, yd_p))
        return switcher.GetOutputPort("feedback").Eval(context)[:2]

    assert fly_on(0.5) == pytest.approx((k.kp_y, k.kd_y))  # moving away: followed, damped
    assert fly_on(-0.3) == pytest.approx((k.kp_y, 0.0))  # swinging back: undamped
    assert fly_on(0.5) == pytest.approx((k.kp_y, 0.0))  # latched for the rest of stage III


def test_stage_and_abort_codes_keep_the_values_the_flight_records_log():
    assert [int(stage) for stage in Stage] == [0, 1, 2, 3, 4]
    assert (ABORT, FOLLOW, PASSED) == (Stage.ABORT, Stage.FOLLOW, Stage.PASSED)
    assert [int(reason) for reason in Abort] == [0, 1, 2, 3] and ABORT_TRACKING is Abort.TRACKING
    assert f"stage {Stage.SWING}" == "stage 2"


def test_a_flight_that_never_passed_the_wall_has_no_figures_after_it():
    """Its after-pass figures are None, and its JSON keeps only the pass time, whether beyond
    the wall and at rest (the keys fly --json writes)."""
    world = World()
    record = settled_record(world, 1.0, 30.0, 1.0)
    record = dataclasses.replace(record, state=record.state.copy())
    record.state[:, 0] = world.window.wall_y - 1.0  # (hovering before the wall throughout)
    outcome = evaluate_flight(world, record, PLAN)
    assert outcome.after_pass.t_pass is None and outcome.after_pass.stopping_distance_m is None
    assert outcome.after_pass.to_json() == {"t_pass": None, "beyond_wall": False, "at_rest": True}
    assert not outcome.passed and outcome.cause == "did not settle: not beyond the wall at the end"
    with pytest.raises(dataclasses.FrozenInstanceError):
        outcome.passed = True


def test_an_aborted_flight_reports_no_clearance():
    world = World()
    record = settled_record(world, 1.0, 30.0, 1.0)
    record.stage[:] = ABORT
    record.abort_reason = ABORT_TRACKING
    outcome = evaluate_flight(world, record, PLAN)
    assert outcome.aborted and outcome.min_clearance_m is None and not outcome.passed
    assert outcome.cause == "aborted before the wall: tracking error"


@pytest.mark.slow
def test_the_replanning_tracker_holds_under_a_delay_the_lab_does_not_know():
    """60 ms of link delay and capture latency where the lab believes 30 ms: the replanning
    tracker (the default) still passes with margin, at rest in the room beyond the wall."""
    truth = World(
        command_link=CommandLink(delay_s=0.04), motion_capture=MotionCapture(latency_s=0.02)
    )
    result = run_mission(Scenario(truth, World()), trackers=("replan",))
    outcome = result.outcomes["replan"]
    assert World().mission.tracker == "replan"
    assert outcome.passed, outcome.cause
    assert min(outcome.min_clearance_m.values()) >= 2 * PASS_CLEARANCE_M
    assert outcome.after_pass.stopping_distance_m <= truth.mission.stop_room_m


def test_the_replanning_trackers_pipeline_timing_is_the_diagrams():
    """The age of the estimate a tick reads, and the lead before its command acts, measured on
    Drake's own pipeline: a ramp through the motion capture (add_motion_capture, no noise), and
    a command stepped at the PD's instant through the link (add_delay) into a hold sampled at the
    onboard loop's instants."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource, ZeroOrderHold
    from pydrake.trajectories import PiecewisePolynomial

    from quadload_drake.flights.trackers import pipeline_timing
    from quadload_drake.systems.mode_switcher import COMPUTE_OFFSET_S
    from quadload_drake.systems.motion_capture import add_delay, add_motion_capture
    from quadload_drake.systems.position_pd import COMMAND_OFFSET_S

    world = World(motion_capture=MotionCapture(noise_std=0.0))
    age, lead = pipeline_timing(world)
    builder = DiagramBuilder()
    ramp = builder.AddSystem(
        TrajectorySource(
            PiecewisePolynomial.FirstOrderHold([0.0, 10.0], np.array([[0.0, 10.0]] * 4))
        )
    )  # every marker at y = t
    _, _, _, estimator = add_motion_capture(builder, ramp.get_output_port(), world)
    step = builder.AddSystem(
        TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(
                [0.0, 3.0 + COMMAND_OFFSET_S, 10.0], np.array([[0.0, 1.0, 1.0]] * 2)
            )
        )
    )  # PD's instant
    link = add_delay(builder, world.command_link.delay_s, 2, "link")
    onboard = builder.AddSystem(ZeroOrderHold(1.0 / world.attitude_loop.rate_hz, 2))
    builder.Connect(step.get_output_port(), link.get_input_port())
    builder.Connect(link.get_output_port(), onboard.get_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    tick = 3.0 + COMPUTE_OFFSET_S
    simulator.AdvanceTo(tick)
    estimate = estimator.get_output_port(0).Eval(estimator.GetMyContextFromRoot(context))
    assert estimate[0] == pytest.approx(tick - age, abs=1e-3)  # the frame of tick − age
    held = lambda: onboard.get_output_port().Eval(onboard.GetMyContextFromRoot(context))[0]  # noqa: E731
    simulator.AdvanceTo(3.0 + lead - 1e-3)
    assert held() == 0.0  # the onboard loop still holds the old command …
    simulator.AdvanceTo(3.0 + lead + 1e-3)
    assert held() == 1.0  # … and has taken the new one at 3 s + lead


def test_an_unavailable_solver_is_not_an_infeasible_window():
    """choose_terminal skips the terminal states no swing reaches (Infeasible), not other errors:
    a planner that cannot run says so instead of "no terminal state is feasible"."""
    from quadload_drake.common.errors import InputError, Refusal
    from quadload_drake.planning.spec import SwingSpec
    from quadload_drake.planning.terminal import choose_terminal

    world = World()
    spec = dataclasses.replace(
        SwingSpec(), x0=[world.hover.y, 0.0, 0.0, 0.0], cable_length=world.cable.length
    )  # the paper's, from the hover
    with pytest.raises(InputError, match="solver") as raised:
        choose_terminal(
            world,
            NOMINAL_LOES,
            spec,
            lambda spec: plan_swing(NOMINAL_LOES, spec, solver="no-such-solver"),
        )
    assert not isinstance(raised.value, Refusal)


def test_a_trial_records_a_bug_with_its_traceback(monkeypatch):
    from quadload_drake.mission import trials

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug in the mission")

    monkeypatch.setattr(trials, "run_mission", broken)
    record = trials.trial(World(), seed=7)
    assert record.error == "ZeroDivisionError: a bug in the mission"
    assert "in broken" in record.traceback and "a bug in the mission" in record.traceback
    assert record.to_json() == {
        "seed": 7,
        "draws": {},
        "error": record.error,
        "traceback": record.traceback,
    }


def test_a_trial_that_cannot_be_planned_is_a_failed_trial_without_a_traceback(monkeypatch):
    from quadload_drake.common.errors import InputError
    from quadload_drake.mission import trials

    def unplannable(*args, **kwargs):
        raise InputError("infeasible: no swing")

    monkeypatch.setattr(trials, "run_mission", unplannable)
    record = trials.trial(World(), seed=7)
    assert record.to_json() == {"seed": 7, "draws": {}, "error": "InputError: infeasible: no swing"}
