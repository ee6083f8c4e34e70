"""The window pass (paper §IV-B/C): the three-stage flight on the hybrid plant, with the tracker
of stage II (``trackers.py``), the mode switcher and the clearance monitor as its referee.
"""

import dataclasses
import math
import time

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from quadload_drake.flown import FlownTrajectory, add_step_log
from quadload_drake.planning.slack import plan_slack_phase
from quadload_drake.planning.terminal import plan_stop
from quadload_drake.systems.clearance import ClearanceMonitor, flown_clearance
from quadload_drake.systems.mode_switcher import ModeSwitcher
from quadload_drake.systems.motion_capture import DELAY_TICK
from quadload_drake.systems.plant import hover_state
from quadload_drake.trackers import ReplanTracker, actuation_latency, stop_gains, tracker_gains
from quadload_drake.vehicle import (VehicleHandles, add_vehicle, configure, end_time, log_port,
                                    record_of, simulate, start_simulation, vehicle_parts)
from quadload_drake.world import as_scenario, whole_multiple

__all__ = ["WindowFlightHandles", "build_window_flight", "fly_window", "fly_window_dives",
           "flight_duration", "event_periods", "on_event_grid"]

EVENT_GRID_S = 0.001  # s: the events of a default window flight are on whole milliseconds
                      # (periods of 5, 10 and 20 ms, offsets of 0, 1 and 2 ms): half one is
                      # between events (``on_event_grid`` checks a world's)
PASS_TIME_S = 2.0       # s: flown after t_F for the pass (stage III), before ``mission.settle``


@dataclasses.dataclass(kw_only=True)
class WindowFlightHandles(VehicleHandles):
    """The vehicle's handles and the window flight's mode switcher, its stage log and the
    referee's: the plant's per-step logs (``flown.add_step_log``), judged after the flight, or
    the clearance monitor in the loop (``monitor``, when built with one)."""
    mode_switcher: ModeSwitcher
    stage_log: VectorLogSink
    step_logs: tuple
    monitor: ClearanceMonitor | None = None

    def clearance_report(self, context):
        """The referee's clearance report of the flight flown into ``context``."""
        if self.monitor is not None:
            return self.monitor.report(self.monitor.GetMyContextFromRoot(context))
        return flown_clearance(self.world, FlownTrajectory(self.plant, self.step_logs, context))

    def record_parts(self, context, data):
        switcher = self.mode_switcher.GetMyContextFromRoot(context)
        return {"stage": data(self.stage_log)[:, 0],
                "clearance": self.clearance_report(context),
                "abort_reason": self.mode_switcher.abort_reason(switcher),
                "slack_window_s": self.mode_switcher.slack_window(switcher)}


def event_periods(world):
    """The periods (s) of a flight's periodic events in ``world``: the onboard loop, the capture,
    the command link and the delay lines (their offsets are whole milliseconds)."""
    return (1.0 / world.attitude_loop.rate_hz, 1.0 / world.motion_capture.rate_hz,
            1.0 / world.command_link.rate_hz, DELAY_TICK)


def on_event_grid(scenario):
    """Whether every periodic event of the scenario's flights is on a whole ``EVENT_GRID_S``."""
    scenario = as_scenario(scenario)
    return all(whole_multiple(period, EVENT_GRID_S)
               for world in (scenario.truth, scenario.lab) for period in event_periods(world))


def flight_duration(world, plan):
    """The whole window flight (s): hover, the swing-up, stage III's PASS_TIME_S, the settle."""
    m = world.mission
    return m.start + plan.tf + PASS_TIME_S + m.settle


def build_window_flight(scenario, plan, loes, z_cruise, tracker=None, replanner=None, dive=0.0,
                        slack=False, monitor=False):
    """The three-stage window flight flying ``plan`` (from hover at its y_0, at ``z_cruise``;
    stage III ``dive`` m lower: ``ModeSwitcher``; with ``slack``, and the lab's
    ``mission.slack_phase_s`` > 0, stage III begins with a planned slack cable,
    ``planning.slack``).

    The mode switcher and the tracker are the lab's (its window, its mission, its beliefs of
    the vehicle); the referee judges the true wall after the flight, from the plant's
    trajectory between steps (``systems.clearance.flown_clearance``; nothing in the flight
    reads it), or with ``monitor`` by the witness functions of a ``ClearanceMonitor`` in the
    loop (the same report; what the after-flight referee is tested against).
    ``replanner``: the ``replan`` tracker's :class:`ReplanTracker` for this lab, plan and LOES,
    built once and reused by the flights of one plan (its nominal solve is the costly part).
    Returns ``(diagram, handles)``, :class:`WindowFlightHandles`.
    """
    scenario = as_scenario(scenario)
    lab = scenario.lab
    tracker = tracker or lab.mission.tracker
    builder = DiagramBuilder()
    vehicle = add_vehicle(builder, scenario, cable_feedforward=tracker != "paper")
    y0 = float(plan.loes_state(0.0)[0][0])
    lead = 0.0 if tracker in ("paper", "replan") else actuation_latency(lab)
    if tracker != "replan":
        replanner = None
    elif replanner is None:
        replanner = ReplanTracker(lab, plan, loes)
    latency = actuation_latency(lab)
    slack_planner = (None if lab.mission.slack_phase_s == 0.0 else   # (the latency's commands:
                     lambda estimate, tau: plan_slack_phase(           # the plan's, as sent)
                         lab, estimate, latency,
                         lambda s: float(plan.reference(min(tau + s, plan.tf))[2][0])))
    switcher = builder.AddNamedSystem("mode_switcher", ModeSwitcher(
        lab, plan, loes, tracker_gains(lab, loes, plan.tf, tracker), y0, z_cruise, lead,
        replanner=replanner, stop_gains=stop_gains(loes),
        stop_planner=lambda entry: plan_stop(lab, loes, entry, in_flight=True), dive=dive,
        slack=slack, slack_planner=slack_planner, slack_lead=latency))
    builder.Connect(vehicle.estimator.get_output_port(0), switcher.GetInputPort("estimate"))
    builder.Connect(switcher.GetOutputPort("reference"), vehicle.controller.GetInputPort("reference"))
    builder.Connect(switcher.GetOutputPort("feedback"), vehicle.controller.GetInputPort("feedback"))
    reference_log = log_port(builder, vehicle, switcher.GetOutputPort("reference"), "reference_log")
    stage_log = log_port(builder, vehicle, switcher.GetOutputPort("stage"), "stage_log")
    step_logs = add_step_log(builder, vehicle.plant, vehicle.attitude_loop.get_output_port())
    if monitor:
        monitor = builder.AddNamedSystem("clearance", ClearanceMonitor(scenario.truth))
        builder.Connect(vehicle.plant.GetOutputPort("state"), monitor.GetInputPort("state"))
    handles = WindowFlightHandles(**{**vehicle_parts(vehicle), "reference_log": reference_log},
                                  mode_switcher=switcher, stage_log=stage_log,
                                  step_logs=step_logs, monitor=monitor or None)
    diagram = builder.Build()
    diagram.set_name("window_flight")
    return diagram, handles


def fly_window(scenario, plan, loes, z_cruise, tracker=None, duration=None, replanner=None,
               dive=0.0, slack=False, monitor=False):
    """Build and fly the window pass (for ``duration`` s, default ``flight_duration``); return
    its :class:`FlightRecord`. ``replanner``, ``dive``, ``slack`` and ``monitor`` as for
    :func:`build_window_flight`."""
    diagram, handles = build_window_flight(scenario, plan, loes, z_cruise, tracker, replanner, dive,
                                           slack, monitor)
    y0 = float(plan.loes_state(0.0)[0][0])
    return simulate(diagram, handles, duration or flight_duration(handles.lab, plan),
                    x0=hover_state(handles.world, y=y0, z=z_cruise))


def fly_window_dives(scenario, plan, loes, z_cruise, stages, tracker=None, duration=None,
                     replanner=None):
    """The window pass flown once per stage III of ``stages``, each a (dive, slack) pair (as for
    :func:`build_window_flight`): one flight until just before the earliest stage III (where a
    dive or a slack phase first acts), its context then cloned and flown on with each (between
    two events; a world whose events are off the millisecond grid flies each whole). Yields each
    one's :class:`FlightRecord` in turn (lazily: a caller may stop at the first that suffices);
    arguments as for :func:`fly_window`."""
    scenario = as_scenario(scenario)
    if not on_event_grid(scenario):
        for dive, slack in stages:
            yield fly_window(scenario, plan, loes, z_cruise, tracker, duration, replanner, dive,
                             slack)
        return
    diagram, handles = build_window_flight(scenario, plan, loes, z_cruise, tracker, replanner,
                                           *stages[0])
    world, switcher = handles.world, handles.mode_switcher
    duration = duration or flight_duration(handles.lab, plan)
    y0 = float(plan.loes_state(0.0)[0][0])
    simulator = start_simulation(diagram, handles, x0=hover_state(world, y=y0, z=z_cruise))
    start = time.perf_counter()
    earliest = switcher.follow_start(any(slack for _, slack in stages))
    simulator.AdvanceTo(math.floor(earliest / EVENT_GRID_S + 1e-9) * EVENT_GRID_S
                        - 0.5 * EVENT_GRID_S)
    common = time.perf_counter() - start
    for dive, slack in stages:
        branch = Simulator(diagram, simulator.get_context().Clone())
        configure(branch, world)
        switcher.set_stage_three(switcher.GetMyMutableContextFromRoot(branch.get_mutable_context()),
                                 dive, slack)
        branch.Initialize()
        start = time.perf_counter()
        branch.AdvanceTo(end_time(world, duration))
        yield record_of(handles, branch.get_context(), duration,
                        common + time.perf_counter() - start)
        common = 0.0
