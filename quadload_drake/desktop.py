"""The desktop side as a controller a lab runs: frames in, commands out (paper §IV-C).

:class:`DesktopController` is the lab's half of the window flight's diagram, built by the same
function as the one-diagram flight (``window_flight.add_window_desktop``): the state estimator,
the mode switcher with its tracker and stop, and the outer PD of Eq 18–20. Its diagram has the
input ``frame`` (y_Q, z_Q, y_P, z_P in m) and the outputs ``command`` (F_des in N, φ_des in rad:
what the link carries), ``stage`` and ``abort``; ``step(t, frame)`` feeds one capture frame and
returns the command to send for it.

:func:`fly_split` flies a mission with the truth's vehicle as one diagram and the controller as
the other, exchanging only frames and commands through ``step()``, with the same update order
as the one-diagram flight (``systems.command_hold``).

How a lab runs it: docs/desktop.md.
"""

import collections
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from quadload_drake.common.errors import Refusal
from quadload_drake.flights.vehicle import (
    FlightRecord,
    configure,
    end_time,
    frames_of,
    logged,
    start_vehicle,
    vehicle_record,
)
from quadload_drake.flights.window_flight import (
    add_window_desktop,
    add_window_vehicle,
    flight_duration,
)
from quadload_drake.mission.judging import ABORT_CAUSES, evaluate_flight
from quadload_drake.mission.mission_file import read_mission
from quadload_drake.mission.verdict import RefusedOutcome
from quadload_drake.systems.command_hold import CommandHold
from quadload_drake.systems.mode_switcher import Abort, Stage
from quadload_drake.systems.motion_capture import start_estimate
from quadload_drake.systems.plant import hover_state

__all__ = ["Command", "DesktopController", "STAGE_NAMES", "fly_split"]

STAGE_NAMES = {
    Stage.ABORT: "abort",
    Stage.HOVER: "hover",
    Stage.SWING: "swing-up",
    Stage.FOLLOW: "follow the load",
    Stage.PASSED: "stop beyond the wall",
}
Command = collections.namedtuple("Command", "F_des phi_des stage abort since")
Command.__doc__ = """What to send for a frame: thrust F_des (N) and roll φ_des (rad) (the link's
pair), the :class:`Stage` and the :class:`Abort` reason (NONE: none) after the frame's decision,
and ``since``, the controller's time (s) from which the command acts (its outer PD's instant)."""


def _mission_of(mission):
    """A mission read from its file (``mission_file.read_mission``) or one already read."""
    if isinstance(mission, (str, Path)):
        return read_mission(mission)
    return mission


class DesktopController:
    """The lab's half of the window flight for ``mission_plan`` (a not refused
    :class:`~quadload_drake.mission.MissionPlan` on the identified ``loes``), flown with
    ``tracker`` (default the ``lab``'s), everything from the ``lab``'s beliefs.

    ``diagram`` (input ``frame``; outputs ``command``, ``stage``, ``abort``) and ``simulator``,
    its :class:`~pydrake.systems.analysis.Simulator`; ``step`` feeds it, ``reset`` starts over.
    After a step, ``command`` is the :class:`Command` it returned and ``instants`` the times
    (s) at which the step handled the diagram's updates (the frame's tick first), where a vehicle
    simulated with it stops (``fly_split``).
    """

    def __init__(self, lab, loes, mission_plan, tracker=None):
        if mission_plan.refused:
            raise Refusal(mission_plan.refusal)
        self.lab, self.mission_plan = lab, mission_plan
        self.tracker = tracker or lab.mission.tracker
        self.period = 1.0 / lab.motion_capture.rate_hz
        builder = DiagramBuilder()
        self.desktop = add_window_desktop(
            builder,
            lab,
            mission_plan.plan,
            loes=loes,
            z_cruise=mission_plan.z_cruise,
            frame_port=None,
            log_period=self.period,
            tracker=self.tracker,
            replanner=mission_plan.replanner,
            dive=mission_plan.dive_m,
            slack=mission_plan.slack,
        )
        if self.desktop.controller.period < self.period:
            raise ValueError(
                "the command period is shorter than the capture period: a frame "
                "would have more than one command"
            )
        builder.ExportInput(self.desktop.estimator.get_input_port(0), "frame")
        builder.ExportOutput(self.desktop.controller.GetOutputPort("command"), "command")
        builder.ExportOutput(self.desktop.mode_switcher.GetOutputPort("stage"), "stage")
        builder.ExportOutput(self.desktop.mode_switcher.GetOutputPort("abort"), "abort")
        self.diagram = builder.Build()
        self.diagram.set_name("desktop")
        self._frame = self.diagram.GetInputPort("frame")
        self._outputs = [self.diagram.GetOutputPort(name) for name in ("command", "stage", "abort")]
        self.hover_command = self.desktop.controller.command(0.0, 0.0)
        self.reset()

    @classmethod
    def from_mission(cls, path, tracker=None):
        """The controller of the mission at ``path`` (``mission.json``); ``tracker`` flies its
        plan with another tracker (default the mission's). A refused mission raises
        :class:`~quadload_drake.common.errors.Refusal`."""
        return cls.of_mission(_mission_of(path), tracker)

    @classmethod
    def of_mission(cls, mission, tracker=None):
        """The controller of a mission already read (its ``lab``, ``loes``, ``mission_plan``
        and ``tracker``); ``__init__`` refuses a refused plan."""
        return cls(mission.lab, mission.loes, mission.mission_plan, tracker or mission.tracker)

    def reset(self):
        """Start over: a new context, the next frame the first."""
        self.simulator = Simulator(self.diagram)
        self.simulator.set_monitor(self._monitor)
        self.context = self.simulator.get_mutable_context()
        self._tick = None  # the last frame's capture tick
        self._stops, self._since = [0.0], 0.0
        self._held = np.array(self.hover_command)  # the command output at the last stop
        self.command = Command(*self._held, Stage.HOVER, Abort.NONE, 0.0)
        self.instants = ()  # where the last step's updates were handled

    def _monitor(self, context):
        """At each stop of the simulator (before the updates pending there): note where it
        stopped, and where the command output last changed."""
        self._stops.append(context.get_time())
        command = self._outputs[0].Eval(context)
        if not np.array_equal(command, self._held):
            self._held = command.copy()
            self._since = self._stops[-2]  # (the list holds where the step began)
        return EventStatus.Succeeded()

    def step(self, t, frame):
        """Feed the frame (y_Q, z_Q, y_P, z_P) (m, the world file's frame) captured ``t`` s after
        the first (non-decreasing; it goes to the nearest capture tick), or None for a missing
        frame (the estimator predicts without a measurement); returns the :class:`Command` to
        send for it. The first frame sets the estimate at rest. A frame on the tick of the one
        before changes nothing; frames skipped are missing ones."""
        k = int(round(t / self.period))
        if self._tick is None:
            if frame is None:
                raise ValueError(
                    "the first frame must be complete (y_Q, z_Q, y_P, z_P), not "
                    "None: it sets the estimate; start t at the first complete one"
                )
            if k != 0:
                raise ValueError(
                    f"the first frame must be at t = 0 (t counts from it), got t = {t} s"
                )
            start_estimate(self.context, self.desktop.estimator, np.asarray(frame, float))
            self.simulator.Initialize()
        elif k < self._tick:
            raise ValueError(f"t = {t} s is before the frame before ({self._tick * self.period} s)")
        elif k == self._tick:
            return self.command
        start = 0 if self._tick is None else self._tick + 1
        for tick in range(start, k + 1):
            self._advance(tick, frame if tick == k else None)
        return self.command

    def _advance(self, tick, frame):
        """Handle the updates of capture tick ``tick`` and those until the next one."""
        if frame is None:  # z = H F x̂: the filter's update is then its prediction x̂ ← F x̂
            estimator = self.desktop.estimator.GetMyContextFromRoot(self.context)
            x = estimator.get_discrete_state_vector().CopyToVector()
            frame = x[:4] + self.period * x[4:]
        self._frame.FixValue(self.context, np.asarray(frame, float))
        self._stops, self._since = [self.context.get_time()], self.command.since
        self.simulator.AdvanceTo((tick + 1) * self.period)
        self._tick = tick
        self.instants = tuple(self._stops[:-1])
        command, stage, abort = (port.Eval(self.context) for port in self._outputs)
        self.command = Command(
            command[0], command[1], Stage(int(stage[0])), Abort(int(abort[0])), self._since
        )

    def stage_line(self):
        """The stage in words, with the abort's reason: "t = 4.20 s: stage 2 (swing-up)"."""
        c = self.command
        t = 0.0 if self._tick is None else self._tick * self.period
        line = f"t = {t:.2f} s: stage {c.stage} ({STAGE_NAMES[c.stage]})"
        return line + (f", aborted: {ABORT_CAUSES[c.abort]}" if c.abort else "")

    def outcome(self):
        """The stage reached and an abort's reason (None: no abort). Whether the flight passed
        is the referee's (``mission.evaluate_flight``), not the desktop's."""
        c = self.command
        return {
            "stage": c.stage,
            "stage_name": STAGE_NAMES[c.stage],
            "abort": ABORT_CAUSES[c.abort] if c.abort else None,
        }

    def record_parts(self, frames):
        """The record's fields the desktop logged over the first ``frames`` + 1 ticks: the
        reference, the stage, the abort's reason and stage III's slack window."""
        return self.desktop.record_parts(self.context, logged(self.context, frames))


def fly_split(truth, mission, tracker=None):
    """Fly ``mission`` (the path of its ``mission.json``, or a mission read from one) with the
    truth's vehicle as one diagram and the :class:`DesktopController` as another, exchanging
    only frames and commands, and judge it on ``truth`` (``mission.evaluate_flight``).
    ``(FlightRecord, outcome)``; a refused mission is not flown (the record None)."""
    mission = _mission_of(mission)
    if mission.refused:
        return None, RefusedOutcome(mission.refusal, mission.mission_plan.verdict)
    controller = DesktopController.of_mission(mission, tracker)
    plan = mission.mission_plan.plan
    duration = flight_duration(mission.lab, plan)
    builder = DiagramBuilder()
    half, referee = add_window_vehicle(builder, truth)
    hold = builder.AddNamedSystem("command_hold", CommandHold(controller.hover_command))
    builder.Connect(hold.get_output_port(), half.command)
    builder.ExportOutput(half.frame, "frame")
    vehicle = builder.Build()
    vehicle.set_name("vehicle")
    simulator = Simulator(vehicle)
    configure(simulator, truth)
    context = simulator.get_mutable_context()
    x0 = hover_state(truth, y=float(plan.loes_state(0.0)[0][0]), z=mission.mission_plan.z_cruise)
    start_vehicle(vehicle, context, half, x0, controller.hover_command)
    frame_port = vehicle.get_output_port(0)
    hold_context = hold.GetMyMutableContextFromRoot(context)
    simulator.Initialize()
    end = end_time(truth, duration)
    start = time.perf_counter()
    t = 0.0
    while t < end:
        command = controller.step(t, frame_port.Eval(context))
        for s in controller.instants:
            if s >= end:
                break
            if s > context.get_time():
                simulator.AdvanceTo(s)
            if s == command.since:
                hold.send(hold_context, command, s)
        t = controller.context.get_time()  # (the next frame's instant)
        if t < end:
            simulator.AdvanceTo(t)
    simulator.AdvanceTo(end)
    wall = time.perf_counter() - start
    record = FlightRecord(
        **vehicle_record(half, context, duration),
        wall_time_s=wall,
        clearance=referee.report(context),
        **controller.record_parts(frames_of(truth, duration)),
    )
    return record, evaluate_flight(truth, record, plan)
