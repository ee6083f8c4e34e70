"""The window pass (paper §IV-B/C): the three-stage flight on the hybrid plant, with the tracker
of stage II (``trackers.py``), the mode switcher and a referee of its clearance.

Design notes: docs/method.md#stages-iiv.
"""

import dataclasses
import math
import time

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, VectorLogSink

from quadload_drake.flights.flown import FlownReferee
from quadload_drake.flights.trackers import (
    ReplanTracker,
    actuation_latency,
    stop_gains,
    tracker_named,
)
from quadload_drake.flights.vehicle import (
    VehicleHandles,
    add_log,
    add_outer_loop,
    add_vehicle_half,
    configure,
    end_time,
    record_of,
    simulate,
    start_simulation,
    vehicle_handles,
    vehicle_parts,
)
from quadload_drake.planning.slack import plan_slack_phase
from quadload_drake.planning.terminal import plan_stop
from quadload_drake.systems.clearance import ClearanceMonitor
from quadload_drake.systems.mode_switcher import ModeSwitcher, SwitcherPlan
from quadload_drake.systems.motion_capture import DELAY_TICK
from quadload_drake.systems.plant import hover_state
from quadload_drake.systems.position_pd import PositionPD
from quadload_drake.world import World, as_scenario, whole_multiple

__all__ = [
    "WindowFlightHandles",
    "WindowDesktop",
    "add_window_desktop",
    "add_window_vehicle",
    "build_window_flight",
    "fly_window",
    "fly_window_dives",
    "flight_duration",
    "event_periods",
    "on_event_grid",
]

EVENT_GRID_S = 0.001  # s: the events of a default window flight are on whole milliseconds
# (periods of 5, 10 and 20 ms, offsets of 0, 1 and 2 ms): half one is
# between events (``on_event_grid`` checks a world's)
PASS_TIME_S = 2.0  # s: flown after t_F for the pass (stage III), before ``mission.settle``


def _switcher_parts(switcher, stage_log, context, data):
    """The record's fields of the mode switcher: its stage log, the abort's reason and stage
    III's slack window."""
    switcher_context = switcher.GetMyContextFromRoot(context)
    return {
        "stage": data(stage_log)[:, 0],
        "abort_reason": switcher.abort_reason(switcher_context),
        "slack_window_s": switcher.slack_window(switcher_context),
    }


@dataclasses.dataclass(kw_only=True)
class WindowFlightHandles(VehicleHandles):
    """The vehicle's handles and the window flight's mode switcher, its stage log and the
    referee (``add_window_vehicle``)."""

    mode_switcher: ModeSwitcher
    stage_log: VectorLogSink
    referee: object

    def record_parts(self, context, data):
        return {
            **_switcher_parts(self.mode_switcher, self.stage_log, context, data),
            "clearance": self.referee.report(context),
        }


@dataclasses.dataclass(kw_only=True)
class WindowDesktop:
    """The window flight's desktop half (all the lab's): the state estimator, the mode switcher
    with its tracker and its stop, the outer PD, and the logs of the reference and the stage."""

    lab: World
    estimator: LinearSystem
    controller: PositionPD
    mode_switcher: ModeSwitcher
    reference_log: VectorLogSink
    stage_log: VectorLogSink

    def record_parts(self, context, data):
        """The record's fields the desktop fills: the reference, the stage, the abort's reason
        and stage III's slack window."""
        return {
            "reference": data(self.reference_log),
            **_switcher_parts(self.mode_switcher, self.stage_log, context, data),
        }


def event_periods(world):
    """The periods (s) of a flight's periodic events in ``world``: the onboard loop, the capture,
    the command link and the delay lines (their offsets are whole milliseconds)."""
    return (
        1.0 / world.attitude_loop.rate_hz,
        1.0 / world.motion_capture.rate_hz,
        1.0 / world.command_link.rate_hz,
        DELAY_TICK,
    )


def on_event_grid(scenario):
    """Whether every periodic event of the scenario's flights is on a whole ``EVENT_GRID_S``."""
    scenario = as_scenario(scenario)
    return all(
        whole_multiple(period, EVENT_GRID_S)
        for world in (scenario.truth, scenario.lab)
        for period in event_periods(world)
    )


def flight_duration(world, plan):
    """The whole window flight (s): hover, the swing-up, stage III's PASS_TIME_S, the settle."""
    m = world.mission
    return m.start + plan.tf + PASS_TIME_S + m.settle


def add_window_desktop(
    builder,
    lab,
    plan,
    *,
    loes,
    z_cruise,
    frame_port,
    log_period,
    tracker=None,
    replanner=None,
    dive=0.0,
    slack=False,
):
    """Add the desktop half of the window flight on the ``lab``'s beliefs, after the captured
    frames' ``frame_port``: the state estimator, the mode switcher flying ``plan`` with
    ``tracker`` (default the lab's) and its stop, and the outer PD, whose ``command`` output is
    left to the caller; the reference and the stage are logged every ``log_period`` s.
    Arguments as for :func:`build_window_flight`; returns :class:`WindowDesktop`."""
    tracker = tracker_named(tracker or lab.mission.tracker)
    estimator, controller = add_outer_loop(
        builder, lab, frame_port, cable_feedforward=tracker.cable_feedforward
    )
    y0 = float(plan.loes_state(0.0)[0][0])
    if not tracker.replans:
        replanner = None
    elif replanner is None:
        replanner = ReplanTracker(lab, plan, loes)
    latency = actuation_latency(lab)
    slack_planner = (
        None
        if lab.mission.slack_phase_s == 0.0
        # (the latency's commands:
        else lambda estimate, tau: plan_slack_phase(  # the plan's, as sent)
            lab, estimate, latency, lambda s: float(plan.reference(min(tau + s, plan.tf))[2][0])
        )
    )
    switcher = builder.AddNamedSystem(
        "mode_switcher",
        ModeSwitcher(
            lab,
            SwitcherPlan(
                plan=plan,
                loes=loes,
                gains=tracker.gains(lab, loes, plan.tf),
                y0=y0,
                z_cruise=z_cruise,
                lead=tracker.lead(lab),
                replanner=replanner,
                stop_gains=stop_gains(loes),
                stop_planner=lambda entry: plan_stop(lab, loes, entry, in_flight=True),
                dive=dive,
                slack=slack,
                slack_planner=slack_planner,
                slack_lead=latency,
            ),
        ),
    )
    builder.Connect(estimator.get_output_port(0), switcher.GetInputPort("estimate"))
    builder.Connect(switcher.GetOutputPort("reference"), controller.GetInputPort("reference"))
    builder.Connect(switcher.GetOutputPort("feedback"), controller.GetInputPort("feedback"))
    return WindowDesktop(
        lab=lab,
        estimator=estimator,
        controller=controller,
        mode_switcher=switcher,
        reference_log=add_log(
            builder, switcher.GetOutputPort("reference"), log_period, "reference_log"
        ),
        stage_log=add_log(builder, switcher.GetOutputPort("stage"), log_period, "stage_log"),
    )


@dataclasses.dataclass(frozen=True)
class MonitorReferee:
    """The referee in the loop: a :class:`ClearanceMonitor`'s witness functions (what the
    after-flight referee, ``flown.FlownReferee``, is tested against)."""

    monitor: ClearanceMonitor

    def report(self, root_context):
        return self.monitor.report(self.monitor.GetMyContextFromRoot(root_context))


def add_window_vehicle(builder, truth, monitor=False):
    """Add the vehicle half of the window flight, all the ``truth``'s: the plant, the onboard
    loop, the link and the markers (``add_vehicle_half``) and the referee of the true wall:
    the plant's per-step logs, judged after the flight (``flown.FlownReferee``; nothing in the
    flight reads it), or with ``monitor`` a :class:`MonitorReferee` in the loop (the same
    report). ``(VehicleHalf, referee)``; ``referee.report(root_context)`` is the report."""
    half = add_vehicle_half(builder, truth)
    if not monitor:
        return half, FlownReferee(builder, truth, half.plant, half.attitude_loop.get_output_port())
    clearance = builder.AddNamedSystem("clearance", ClearanceMonitor(truth))
    builder.Connect(half.plant.GetOutputPort("state"), clearance.GetInputPort("state"))
    return half, MonitorReferee(clearance)


def build_window_flight(
    scenario,
    plan,
    loes,
    *,
    z_cruise,
    tracker=None,
    replanner=None,
    dive=0.0,
    slack=False,
    monitor=False,
):
    """The three-stage window flight flying ``plan`` (from hover at its y_0, at ``z_cruise``;
    stage III ``dive`` m lower: ``ModeSwitcher``; with ``slack``, and the lab's
    ``mission.slack_phase_s`` > 0, stage III begins with a planned slack cable,
    ``planning.slack``): the vehicle half (``add_window_vehicle``; ``monitor`` as there) and
    the desktop half (``add_window_desktop``) in one diagram, the desktop's command sent over
    the link.

    The mode switcher and the tracker are the lab's (its window, its mission, its beliefs of
    the vehicle); the referee judges the true wall.
    ``replanner``: the ``replan`` tracker's :class:`ReplanTracker` for this lab, plan and LOES,
    built once and reused by the flights of one plan (its nominal solve is the costly part).
    Returns ``(diagram, handles)``, :class:`WindowFlightHandles`.
    """
    scenario = as_scenario(scenario)
    builder = DiagramBuilder()
    half, referee = add_window_vehicle(builder, scenario.truth, monitor)
    desktop = add_window_desktop(
        builder,
        scenario.lab,
        plan,
        loes=loes,
        z_cruise=z_cruise,
        frame_port=half.frame,
        log_period=1.0 / scenario.truth.motion_capture.rate_hz,
        tracker=tracker,
        replanner=replanner,
        dive=dive,
        slack=slack,
    )
    builder.Connect(desktop.controller.GetOutputPort("command"), half.command)
    vehicle = vehicle_handles(half, scenario.lab, desktop.estimator, desktop.controller)
    handles = WindowFlightHandles(
        **{**vehicle_parts(vehicle), "reference_log": desktop.reference_log},
        mode_switcher=desktop.mode_switcher,
        stage_log=desktop.stage_log,
        referee=referee,
    )
    diagram = builder.Build()
    diagram.set_name("window_flight")
    return diagram, handles


def fly_window(scenario, plan, loes, *, z_cruise, duration=None, **options):
    """Build and fly the window pass (for ``duration`` s, default ``flight_duration``); return
    its :class:`FlightRecord`. ``options`` (``tracker``, ``replanner``, ``dive``, ``slack``,
    ``monitor``) as for :func:`build_window_flight`."""
    diagram, handles = build_window_flight(scenario, plan, loes, z_cruise=z_cruise, **options)
    y0 = float(plan.loes_state(0.0)[0][0])
    return simulate(
        diagram,
        handles,
        duration or flight_duration(handles.lab, plan),
        x0=hover_state(handles.world, y=y0, z=z_cruise),
    )


def fly_window_dives(
    scenario, plan, loes, *, z_cruise, stages, tracker=None, duration=None, replanner=None
):
    """The window pass flown once per stage III of ``stages``, each a (dive, slack) pair (as for
    :func:`build_window_flight`): one flight until just before the earliest stage III (where a
    dive or a slack phase first acts), its context then cloned and flown on with each (between
    two events; a world whose events are off the millisecond grid flies each whole). Yields each
    one's :class:`FlightRecord` in turn (lazily: a caller may stop at the first that suffices);
    arguments as for :func:`fly_window`."""
    scenario = as_scenario(scenario)
    flight = dict(z_cruise=z_cruise, tracker=tracker, replanner=replanner)
    if not on_event_grid(scenario):
        for dive, slack in stages:
            yield fly_window(
                scenario, plan, loes, **flight, duration=duration, dive=dive, slack=slack
            )
        return
    dive, slack = stages[0]
    diagram, handles = build_window_flight(scenario, plan, loes, **flight, dive=dive, slack=slack)
    world, switcher = handles.world, handles.mode_switcher
    duration = duration or flight_duration(handles.lab, plan)
    y0 = float(plan.loes_state(0.0)[0][0])
    simulator = start_simulation(diagram, handles, x0=hover_state(world, y=y0, z=z_cruise))
    start = time.perf_counter()
    earliest = switcher.follow_start(any(slack for _, slack in stages))
    simulator.AdvanceTo(
        math.floor(earliest / EVENT_GRID_S + 1e-9) * EVENT_GRID_S - 0.5 * EVENT_GRID_S
    )
    common = time.perf_counter() - start
    for dive, slack in stages:
        branch = Simulator(diagram, simulator.get_context().Clone())
        configure(branch, world)
        switcher.set_stage_three(
            switcher.GetMyMutableContextFromRoot(branch.get_mutable_context()), dive, slack
        )
        branch.Initialize()
        start = time.perf_counter()
        branch.AdvanceTo(end_time(world, duration))
        yield record_of(
            handles, branch.get_context(), duration, common + time.perf_counter() - start
        )
        common = 0.0
