"""The referee (paper §IV): a flown window pass judged on the truth, and the pass flown.

Design notes: docs/method.md#a-pass.
"""

import dataclasses
import typing

import numpy as np

from quadload_drake.flights.window_flight import fly_window
from quadload_drake.geometry.clearance import wall_faces
from quadload_drake.mission.verdict import PASS_CLEARANCE_M, RefusedOutcome, Verdict
from quadload_drake.systems.mode_switcher import Abort, Stage
from quadload_drake.systems.plant import PlantState, swing_offset
from quadload_drake.world import as_scenario

ABORT_CAUSES = {
    Abort.TRACKING: "tracking error",
    Abort.SWING: "swing predicted off the plan",
    Abort.REPLAN: "no feasible re-plan to x_F",
}
REST_SPEED = 0.1  # m/s: the vehicle has come to rest when its speed is under this at the end


@dataclasses.dataclass(frozen=True, kw_only=True)
class AfterPass:
    """How a flight ended after the quad's rear passed the wall's far face (on the truth): the
    pass time (s; None: it never passed, and the figures after it are None), whether it ended
    beyond the wall, the stopping distance beyond the far face (m), the peak speed (m/s), the
    largest swing (deg), the time the swing last exceeded the settle bound (None: it settled by
    the end), whether it came to rest and whether its swing settled in time."""

    t_pass: float | None
    beyond_wall: bool
    stopping_distance_m: float | None = None
    peak_speed_after_pass: float | None = None
    largest_swing_deg_after_pass: float | None = None
    swing_settled_at_s: float | None = None
    at_rest: bool
    swing_settled: bool = False

    def to_json(self) -> dict:
        if self.t_pass is None:
            return {"t_pass": None, "beyond_wall": self.beyond_wall, "at_rest": self.at_rest}
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class HoverAfter:
    """Where the flight ended: y_Q (m), the speed (m/s), and whether beyond the wall."""

    y: float
    speed: float
    beyond_wall: bool


class CableEvent(typing.NamedTuple):
    """The cable went ``to`` "taut" or "slack" at ``t`` (s)."""

    t: float
    to: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class FlightOutcome:
    """A flown window pass judged on the truth (``evaluate_flight``). Clearances map each body
    (quad, cable, load) to its least clearance (m) and its time (s), None for an abort that met
    no wall; ``contacts`` are the clearance monitor's (body, edge, t, y, z); ``verdict`` is set
    only for a flight judged apart from the mission's plan (the paper's baseline)."""

    refused: typing.ClassVar[bool] = False
    reason: typing.ClassVar[None] = None
    passed: bool
    cause: str | None
    min_clearance_m: dict[str, float] | None
    min_clearance_time_s: dict[str, float] | None
    contacts: list[dict[str, str | float]]
    aborted: bool
    abort_time_s: float | None
    passed_wall_time_s: float | None
    after_pass: AfterPass
    hover_after: HoverAfter
    cable_events: tuple[CableEvent, ...]
    planned_slack_s: tuple[float, float] | None
    y_e_at_tf: float
    y_q_at_tf: float
    wall_time_s: float
    real_time_factor: float
    verdict: Verdict | None = None

    def to_json(self) -> dict:
        """The outcome as the verbs write it (``fly --json``, report.json)."""
        return {
            "passed": self.passed,
            "refused": False,
            "cause": self.cause,
            "min_clearance_m": self.min_clearance_m,
            "min_clearance_time_s": self.min_clearance_time_s,
            "contacts": self.contacts,
            "aborted": self.aborted,
            "abort_time_s": self.abort_time_s,
            "passed_wall_time_s": self.passed_wall_time_s,
            "after_pass": self.after_pass.to_json(),
            "hover_after": dataclasses.asdict(self.hover_after),
            "cable_events": [event._asdict() for event in self.cable_events],
            "planned_slack_s": None if self.planned_slack_s is None else list(self.planned_slack_s),
            "y_e_at_tf": self.y_e_at_tf,
            "y_q_at_tf": self.y_q_at_tf,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            **({} if self.verdict is None else {"verdict": self.verdict.summary()}),
        }


Outcome = FlightOutcome | RefusedOutcome  # what a mission's flight came to


def _after_the_pass(world, record) -> AfterPass:
    """How the flight ended after the quad's rear passed the wall's far face (the truth)."""
    m, far = world.mission, wall_faces(world.window)[1]
    x = PlantState(record.state.T)
    past = x.y_Q - world.quadrotor.arm_length > far
    speed = np.hypot(x.yd_Q, x.zd_Q)
    if not past.any():
        return AfterPass(t_pass=None, beyond_wall=False, at_rest=bool(speed[-1] < REST_SPEED))
    i = int(np.argmax(past))
    swing = np.degrees(np.abs(x.theta[i:]))
    over = np.flatnonzero(swing >= m.settle_swing_deg)
    t_swing = float(record.t[i + over[-1]]) if over.size else float(record.t[i])
    t_pass = float(record.t[i])
    return AfterPass(
        t_pass=t_pass,
        beyond_wall=bool(past[-1]),
        stopping_distance_m=float(np.max(x.y_Q[i:]) - far),
        peak_speed_after_pass=float(np.max(speed[i:])),
        largest_swing_deg_after_pass=float(np.max(swing)),
        swing_settled_at_s=t_swing if t_swing < record.t[-1] else None,
        at_rest=bool(speed[-1] < REST_SPEED),
        swing_settled=bool(
            t_swing - t_pass <= m.settle_time_s and record.t[-1] - t_pass >= m.settle_time_s
        ),
    )


def evaluate_flight(world, record, plan) -> FlightOutcome:
    """Did the flight pass? Clearances, contacts, stages, cable events, and the stop after.
    The referee: ``world`` is the truth (where the wall really is).

    A pass: no contact, not aborted, every clearance ≥ PASS_CLEARANCE_M, and after the wall the
    vehicle comes to rest (speed < REST_SPEED at the end) beyond it, no more than
    ``mission.stop_room_m`` past its far face, with the load's swing under
    ``mission.settle_swing_deg`` within ``mission.settle_time_s`` of the pass and after it.
    An aborted flight reports no clearance, unless it touched the wall (then its cause is the
    contact and its clearances are reported).
    """
    clearance = record.clearance
    stage = record.stage
    least = clearance["min_clearance_m"]
    aborted = bool(np.any(stage == Stage.ABORT))
    slack = np.flatnonzero(np.diff(record.taut.astype(int)) != 0)
    t_f = world.mission.start + plan.tf
    i_f = int(np.argmin(np.abs(record.t - t_f)))
    x_f, last = record.state[i_f], PlantState(record.state[-1])
    after = _after_the_pass(world, record)
    room = world.mission.stop_room_m
    reported = not aborted or clearance["collided"]  # an abort's clearance is to no wall it met
    stopped = (
        after.beyond_wall
        and after.at_rest
        and after.swing_settled
        and after.stopping_distance_m <= room
    )
    passed = (
        not clearance["collided"]
        and not aborted
        and stopped
        and min(least.values()) >= PASS_CLEARANCE_M
    )
    if clearance["collided"]:  # (an aborted flight too: its contacts are never hidden)
        first = clearance["contacts"][0]
        cause = f"{first['body']} hit the {first['edge']} edge at t = {first['t']:.2f} s"
    elif aborted:
        cause = "aborted before the wall: " + ABORT_CAUSES[Abort(record.abort_reason)]
    elif min(least.values()) < PASS_CLEARANCE_M:
        body = min(least, key=least.get)
        cause = f"{body} cleared by only {least[body] * 100:.1f} cm"
    elif not after.beyond_wall:
        cause = "did not settle: not beyond the wall at the end"
    elif after.stopping_distance_m > room:
        cause = (
            f"did not settle: ran {after.stopping_distance_m:.2f} m past the wall (room {room:g} m)"
        )
    elif not after.at_rest:
        cause = "did not settle: still moving at the end"
    elif not after.swing_settled:
        cause = (
            f"did not settle: swing over {world.mission.settle_swing_deg:g} deg "
            f"{world.mission.settle_time_s:g} s after the pass"
        )
    else:
        cause = None
    times = clearance["min_clearance_time_s"]
    return FlightOutcome(
        passed=bool(passed),
        cause=cause,
        min_clearance_m={k: float(v) for k, v in least.items()} if reported else None,
        min_clearance_time_s={k: float(v) for k, v in times.items()} if reported else None,
        contacts=clearance["contacts"],
        aborted=aborted,
        abort_time_s=float(record.t[np.argmax(stage == Stage.ABORT)]) if aborted else None,
        passed_wall_time_s=after.t_pass,
        after_pass=after,
        hover_after=HoverAfter(
            y=float(last.y_Q),
            speed=float(np.hypot(last.yd_Q, last.zd_Q)),
            beyond_wall=after.beyond_wall,
        ),
        cable_events=tuple(
            CableEvent(float(record.t[i + 1]), "taut" if record.taut[i + 1] else "slack")
            for i in slack
        ),
        planned_slack_s=None if record.slack_window_s is None else tuple(record.slack_window_s),
        y_e_at_tf=float(swing_offset(x_f)),
        y_q_at_tf=float(x_f[0]),
        wall_time_s=record.wall_time_s,
        real_time_factor=float(record.t[-1] / record.wall_time_s),
    )


def fly_pass(scenario, loes, mission_plan, *, tracker=None):
    """Fly ``mission_plan`` with ``tracker`` (default the lab's) through the window and judge it
    on the truth (``evaluate_flight``); a refused plan is not flown. ``(record, outcome)``, the
    record None when not flown."""
    scenario = as_scenario(scenario)
    if mission_plan.refused:
        return None, RefusedOutcome(mission_plan.refusal, mission_plan.verdict)
    record = fly_window(
        scenario,
        mission_plan.plan,
        loes,
        z_cruise=mission_plan.z_cruise,
        tracker=tracker or scenario.lab.mission.tracker,
        replanner=mission_plan.replanner,
        dive=mission_plan.dive_m,
        slack=mission_plan.slack,
    )
    return record, evaluate_flight(scenario.truth, record, mission_plan.plan)


def outcome_line(outcome):
    """One line of an outcome: the verdict, the clearances (or why there are none) and the stop."""
    if outcome.refused:
        return f"REFUSED before take-off: {outcome.reason}"
    verdict = "PASSED" if outcome.passed else "FAILED"
    least = outcome.min_clearance_m
    text = verdict + (
        f": clearance quad {least['quad'] * 100:.1f} cm, cable "
        f"{least['cable'] * 100:.1f} cm, load {least['load'] * 100:.1f} cm"
        if least
        else ""
    )
    after = outcome.after_pass
    if after.t_pass is not None:
        text += (
            f"; stopped {after.stopping_distance_m:.2f} m past the wall, peak speed "
            f"{after.peak_speed_after_pass:.2f} m/s, largest swing "
            f"{after.largest_swing_deg_after_pass:.0f} deg"
        )
    return text + (f" ({outcome.cause})" if outcome.cause else "")
