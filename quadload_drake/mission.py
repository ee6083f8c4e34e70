"""The mission end to end (paper §IV): identification flight → identify → plan → window pass.

Everything the desktop side knows comes from the identification log (the LOES) and the lab's
beliefs (``scenario.lab``: the measured geometry, the weighed masses, the datasheet delays); the
simulated truth (``scenario.truth``) is flown and judged, never read by the planner.
``trial(scenario, seed)`` is a pure function of its arguments returning a small record, so a
process pool (or a distributed executor) can run many.
"""

import dataclasses
import math
import time
import traceback
import typing

import numpy as np

from quadload_drake.beliefs import Evidence, belief_checks, evidence_of
from quadload_drake.errors import InputError, Refusal
from quadload_drake.identification_flight import fly_identification
from quadload_drake.identification import LoesEstimate, identify
from quadload_drake.planning.collocation import cost_bound, plan_swing
from quadload_drake.planning.setpoints import Plan
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.terminal import PAPER_XF, centred_altitude, choose_terminal, swing_bound
from quadload_drake.systems.clearance import wall_faces
from quadload_drake.systems.mode_switcher import Abort, Stage
from quadload_drake.systems.plant import PlantState, swing_offset
from quadload_drake.rehearsal import DIVES, SLACK_DIVES
from quadload_drake.verdict import PASS_CLEARANCE_M, RefusedOutcome, Verdict, fit_check, preflight
from quadload_drake.window_flight import fly_window
from quadload_drake.vehicle import FlightRecord
from quadload_drake.world import TRACKERS, World, as_scenario

__all__ = ["PASS_CLEARANCE_M", "PAPER_BASELINE", "MissionPlan", "MissionResult", "AfterPass",
           "HoverAfter", "CableEvent", "FlightOutcome", "RefusedOutcome", "Outcome",
           "TrackerTrial", "TrialRecord", "FailedTrial", "centred_altitude", "plan_mission",
           "judge_plan", "fly_pass", "evaluate_flight", "outcome_line", "planner",
           "planner_text", "run_mission", "trial"]

ABORT_CAUSES = {Abort.TRACKING: "tracking error", Abort.SWING: "swing predicted off the plan",
                Abort.REPLAN: "no feasible re-plan to x_F"}
REST_SPEED = 0.1  # m/s: the vehicle has come to rest when its speed is under this at the end
BEHIND_START_M = 2.0  # m: a window-chosen swing-up may back up this far behind its start point
SPEED_BOUND = 4.0     # m/s: |ẏ_Q| and |ẏ_e| of a window-chosen swing-up (the paper's Eq 27 bound)


@dataclasses.dataclass
class MissionPlan:
    """What the planner chose: the spec (Eq 25–29), the plan, the cruise altitude (m), how x_F
    was chosen, the predicted least clearance (m) and the verdict before stage II. A mission
    refused while planning (no terminal state gets through) has ``plan`` None."""
    spec: SwingSpec | None
    plan: Plan | None
    z_cruise: float
    terminal: str
    predicted_clearance_m: float
    planning_time_s: float
    verdict: Verdict | None = None
    refusal: str | None = None
    dive: float = 0.0  # m: the stage-III dive asked for, reported when it was not rehearsed

    @property
    def refused(self) -> bool:
        return self.refusal is not None

    @property
    def rehearsal(self):
        """The rehearsal the verdict read (None: refused while planning or before rehearsing)."""
        return None if self.verdict is None else self.verdict.rehearsal

    @property
    def dive_m(self) -> float:
        """The stage-III dive the rehearsal chose (m; when not rehearsed, the one asked for)."""
        return self.dive if self.rehearsal is None else self.rehearsal.dive_m

    @property
    def slack(self) -> bool:
        """Whether the rehearsal chose stage III's planned slack phase (never when not rehearsed)."""
        return self.rehearsal is not None and self.rehearsal.slack

    @property
    def replanner(self):
        """The rehearsal's ``replan`` tracker, for the flight of this plan to reuse (or None)."""
        return None if self.rehearsal is None else self.rehearsal.replanner


@dataclasses.dataclass
class MissionResult:
    """The whole mission: identification, plan, and one evaluated flight per tracker.
    ``world`` is the simulated truth, ``lab`` what the desktop believed."""
    world: World
    lab: World
    identification: FlightRecord  # the chirp flight
    estimate: LoesEstimate
    evidence: Evidence            # what the identification says beyond the LOES
    mission_plan: MissionPlan
    flights: dict[str, FlightRecord]
    outcomes: dict[str, "Outcome"]  # tracker -> its judged flight (or refusal)
    timings: dict[str, float]

    @property
    def default(self):
        return self.outcomes[self.lab.mission.tracker]

    def plan_flown_by(self, tracker):
        """The plan ``tracker`` flew: the mission's plan for the trackers, None for the paper's
        baseline (``PAPER_BASELINE``), flown on a plan of its own."""
        return self.mission_plan.plan if tracker in TRACKERS else None


def _spec(world, xf, terminal):
    """The swing spec from the lab's hover point. The paper's terminal keeps its Eq 27 bounds;
    a window-chosen one bounds the swing by the cable (``swing_bound``), and y_Q by the room
    behind the wall and BEHIND_START_M behind the start, its speeds by SPEED_BOUND."""
    m = world.mission
    spec = dataclasses.replace(SwingSpec(), x0=[world.hover.y, 0.0, 0.0, 0.0], xf=list(xf),
                               tf_min=m.tf, tf_max=m.tf, cable_length=world.cable.length)
    if terminal == "paper":
        return spec
    w, bound = world.window, swing_bound(world.cable.length)
    front = wall_faces(w)[0] - world.quadrotor.arm_length
    v = SPEED_BOUND
    return dataclasses.replace(spec, x_min=[world.hover.y - BEHIND_START_M, -v, -bound, -v],
                               x_max=[front, v, bound, v])


REHEARSED_CANDIDATES = 3  # of the search's best terminal states, this many at most are rehearsed


def plan_mission(world, loes, *, terminal=None, z_cruise=None, tracker=None, dive=None,
                 evidence=None):
    """Plan the swing-up on the identified ``loes`` (x_F from the window or the paper's) and
    judge it before stage II; ``world`` is what the lab believes (its window, its cable, its
    mission). ``z_cruise`` overrides the chosen altitude and ``dive`` the stage-III dive (m);
    ``tracker`` (default the mission's) is the one the verdict's rehearsal flies; ``evidence``
    is what the identification says beyond the LOES (``beliefs.Evidence``).

    The window's x_F: the search's best REHEARSED_CANDIDATES (``choose_terminal``), each planned
    on the mission's model and rehearsed (``rehearsal.rehearse``, at its balanced altitude)
    until one passes the verdict; none does: refused, with the best one's verdict."""
    start = time.perf_counter()
    terminal = terminal or world.mission.terminal
    model = world.mission.planning_model
    wrong = [check[3] for check in belief_checks(world, loes, evidence).values() if not check[2]]
    *_, fits, reason = fit_check(world)
    if wrong or not fits:   # (a wrong belief, or geometry alone: no plan can pass, so none is
        return MissionPlan(spec=None, plan=None, z_cruise=math.nan, terminal=terminal,  # searched
                           predicted_clearance_m=math.nan,                              # for)
                           planning_time_s=time.perf_counter() - start,
                           refusal=wrong[0] if wrong else reason)
    if terminal == "paper":
        spec = _spec(world, PAPER_XF, terminal)
        candidates = [(spec, centred_altitude(world, PAPER_XF[2]), math.nan)]
    else:
        try:
            ranked = choose_terminal(world, loes, spec=_spec(world, PAPER_XF, terminal),
                                     plan_fn=lambda s: plan_swing(loes, s, verify=False,
                                                                  closed_form=True),
                                     cost_bound=lambda s: cost_bound(loes, s),
                                     count=REHEARSED_CANDIDATES)
        except Refusal as refusal:
            return MissionPlan(spec=None, plan=None, z_cruise=math.nan, terminal=terminal,
                               predicted_clearance_m=math.nan,
                               planning_time_s=time.perf_counter() - start, refusal=str(refusal))
        candidates = [(spec, choice.z_cruise, choice.predicted_clearance_m)
                      for choice, spec, _ in ranked]
    best = None
    for spec, z, predicted in candidates:
        plan = plan_swing(loes, spec, model=model)
        z = z if z_cruise is None else z_cruise
        verdict = preflight(world, loes, plan, z_cruise=z, tracker=tracker,
                            balance=z_cruise is None, dives=DIVES if dive is None else (dive,),
                            slack_dives=SLACK_DIVES if dive is None else (), evidence=evidence)
        z = z if verdict.rehearsal is None else verdict.rehearsal.z_cruise
        if math.isnan(predicted) or z_cruise is not None:
            predicted = verdict.passage.least_clearance_m
        mission_plan = MissionPlan(spec=spec, plan=plan, z_cruise=z, terminal=terminal,
                                   predicted_clearance_m=predicted, planning_time_s=math.nan,
                                   verdict=verdict, refusal=None if verdict.go else verdict.reason)
        if verdict.go:
            best = mission_plan
            break
        if best is None or _rehearsed(mission_plan) > _rehearsed(best):
            best = mission_plan
    if not best.verdict.go and len(candidates) > 1:
        best.refusal = f"of {len(candidates)} rehearsed swing-ups none passes; the best: {best.refusal}"
    best.planning_time_s = time.perf_counter() - start
    return best


def judge_plan(world, loes, plan, *, z_cruise=None, tracker=None, dive=0.0, evidence=None):
    """A plan made elsewhere (a setpoint file) judged before stage II as ``plan_mission`` judges
    its own: at ``z_cruise`` (default: quad top and load bottom centred in the gap at the plan's
    final y_e), with the stage-III ``dive`` (m), rehearsed with ``tracker``; ``world`` is the
    lab's, ``evidence`` the identification's (as for ``plan_mission``). A :class:`MissionPlan`
    without a spec."""
    start = time.perf_counter()
    z = z_cruise if z_cruise is not None else centred_altitude(world, float(plan.y_e_pred(plan.tf)[0]))
    verdict = preflight(world, loes, plan, z_cruise=z, tracker=tracker, dives=(dive,),
                        evidence=evidence)
    return MissionPlan(spec=None, plan=plan, z_cruise=z, terminal="given",
                       predicted_clearance_m=verdict.passage.least_clearance_m,
                       planning_time_s=time.perf_counter() - start, verdict=verdict,
                       refusal=None if verdict.go else verdict.reason, dive=dive)


def _rehearsed(mission_plan):
    """The rehearsed least clearance of a mission plan (−inf: not rehearsed)."""
    return -math.inf if mission_plan.rehearsal is None else mission_plan.rehearsal.least_clearance_m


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
            "passed": self.passed, "refused": False, "cause": self.cause,
            "min_clearance_m": self.min_clearance_m,
            "min_clearance_time_s": self.min_clearance_time_s,
            "contacts": self.contacts, "aborted": self.aborted, "abort_time_s": self.abort_time_s,
            "passed_wall_time_s": self.passed_wall_time_s, "after_pass": self.after_pass.to_json(),
            "hover_after": dataclasses.asdict(self.hover_after),
            "cable_events": [event._asdict() for event in self.cable_events],
            "planned_slack_s": None if self.planned_slack_s is None else list(self.planned_slack_s),
            "y_e_at_tf": self.y_e_at_tf, "y_q_at_tf": self.y_q_at_tf,
            "wall_time_s": self.wall_time_s, "real_time_factor": self.real_time_factor,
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
        t_pass=t_pass, beyond_wall=bool(past[-1]),
        stopping_distance_m=float(np.max(x.y_Q[i:]) - far),
        peak_speed_after_pass=float(np.max(speed[i:])),
        largest_swing_deg_after_pass=float(np.max(swing)),
        swing_settled_at_s=t_swing if t_swing < record.t[-1] else None,
        at_rest=bool(speed[-1] < REST_SPEED),
        swing_settled=bool(t_swing - t_pass <= m.settle_time_s
                           and record.t[-1] - t_pass >= m.settle_time_s),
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
    stopped = (after.beyond_wall and after.at_rest and after.swing_settled
               and after.stopping_distance_m <= room)
    passed = (not clearance["collided"] and not aborted and stopped
              and min(least.values()) >= PASS_CLEARANCE_M)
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
        cause = (f"did not settle: ran {after.stopping_distance_m:.2f} m past the wall "
                 f"(room {room:g} m)")
    elif not after.at_rest:
        cause = "did not settle: still moving at the end"
    elif not after.swing_settled:
        cause = (f"did not settle: swing over {world.mission.settle_swing_deg:g} deg "
                 f"{world.mission.settle_time_s:g} s after the pass")
    else:
        cause = None
    times = clearance["min_clearance_time_s"]
    return FlightOutcome(
        passed=bool(passed), cause=cause,
        min_clearance_m={k: float(v) for k, v in least.items()} if reported else None,
        min_clearance_time_s={k: float(v) for k, v in times.items()} if reported else None,
        contacts=clearance["contacts"], aborted=aborted,
        abort_time_s=float(record.t[np.argmax(stage == Stage.ABORT)]) if aborted else None,
        passed_wall_time_s=after.t_pass,
        after_pass=after,
        hover_after=HoverAfter(y=float(last.y_Q), speed=float(np.hypot(last.yd_Q, last.zd_Q)),
                               beyond_wall=after.beyond_wall),
        cable_events=tuple(CableEvent(float(record.t[i + 1]),
                                      "taut" if record.taut[i + 1] else "slack") for i in slack),
        planned_slack_s=None if record.slack_window_s is None else tuple(record.slack_window_s),
        y_e_at_tf=float(swing_offset(x_f)), y_q_at_tf=float(x_f[0]),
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
    record = fly_window(scenario, mission_plan.plan, loes, z_cruise=mission_plan.z_cruise,
                        tracker=tracker or scenario.lab.mission.tracker,
                        replanner=mission_plan.replanner, dive=mission_plan.dive_m,
                        slack=mission_plan.slack)
    return record, evaluate_flight(scenario.truth, record, mission_plan.plan)


PAPER_BASELINE = "paper PD, paper x_F"  # the paper's experiment as it was flown (Eq 18–20, Eq 26)


def run_mission(scenario, *, trackers=None, progress=None, terminal=None, paper_baseline=False):
    """Identify, plan and fly: the default tracker (or each of ``trackers``).

    ``scenario``: a :class:`~quadload_drake.world.Scenario` (or a world known exactly). The
    identification, the plan and the trackers use the lab's side; the flights are judged on the
    truth.

    ``paper_baseline`` also flies the paper's own experiment on the same identified LOES: its PD
    (Eq 18–20) on its hand-picked x_F (Eq 26), reported under ``PAPER_BASELINE``.
    """
    scenario = as_scenario(scenario)
    world, lab = scenario.truth, scenario.lab
    say = progress or (lambda message: None)
    trackers = trackers or (lab.mission.tracker,)
    timings = {}
    start = time.perf_counter()
    say("identification flight (chirp, Eq 23) ...")
    record = fly_identification(scenario)
    timings["identification_flight_s"] = time.perf_counter() - start
    log = record.flight_log()
    estimate = identify(log, f_max=lab.chirp.f_max)
    evidence = evidence_of(estimate, log, lab)
    timings["identify_s"] = time.perf_counter() - start - timings["identification_flight_s"]
    say(f"identified LOES: K = {estimate.K:.4f}, wn = {estimate.wn:.4f} rad/s, "
        f"zeta = {estimate.zeta:.4f}, fit {estimate.fit_percent:.1f} %")
    for warning in estimate.warnings:
        say(f"  warning: {warning}")
    say(f"planning the swing-up ({lab.mission.planning_model} model, "
        f"x_F from the {terminal or lab.mission.terminal}) ...")
    mission_plan = plan_mission(lab, estimate.loes, terminal=terminal, evidence=evidence)
    timings["planning_s"] = mission_plan.planning_time_s
    plan = mission_plan.plan
    if plan is not None:
        say(f"  x_F = ({', '.join(f'{v:.2f}' for v in mission_plan.spec.xf)}), cruise z = "
            f"{mission_plan.z_cruise:.3f} m, cost {plan.cost:.3f}, t_F {plan.tf:.1f} s, "
            f"{planner_text(plan)} in {plan.solve_time_s * 1e3:.1f} ms; predicted least "
            f"clearance {mission_plan.predicted_clearance_m * 100:.1f} cm")
    say("verdict before stage II: " + ("GO" if not mission_plan.refused
                                       else f"REFUSED — {mission_plan.refusal}"))
    flights, outcomes = {}, {}
    for tracker in trackers:
        if not mission_plan.refused:
            say(f"window flight, tracker '{tracker}' ...")
        flown, outcomes[tracker] = fly_pass(scenario, estimate.loes, mission_plan,
                                            tracker=tracker)
        if flown is not None:
            flights[tracker] = flown
            say("  " + outcome_line(outcomes[tracker]))
    if paper_baseline and not mission_plan.refused:  # the paper had no verdict: its experiment
        # is flown as it was, where the mission itself is not refused
        say(f"the paper's experiment: its PD on its x_F = {PAPER_XF} ...")
        baseline = plan_mission(lab, estimate.loes, terminal="paper", tracker="paper", dive=0.0,
                                z_cruise=centred_altitude(lab, PAPER_XF[2]), evidence=evidence)
        flights[PAPER_BASELINE] = fly_window(scenario, baseline.plan, estimate.loes,
                                             z_cruise=baseline.z_cruise, tracker="paper")
        judged = evaluate_flight(world, flights[PAPER_BASELINE], baseline.plan)
        outcomes[PAPER_BASELINE] = dataclasses.replace(judged, verdict=baseline.verdict)
        say("  " + outcome_line(outcomes[PAPER_BASELINE]))
    timings["window_flights_s"] = sum(f.wall_time_s for f in flights.values())
    timings["total_s"] = time.perf_counter() - start
    return MissionResult(world=world, lab=lab, identification=record, estimate=estimate,
                         evidence=evidence, mission_plan=mission_plan, flights=flights,
                         outcomes=outcomes, timings=timings)


def outcome_line(outcome):
    """One line of an outcome: the verdict, the clearances (or why there are none) and the stop."""
    if outcome.refused:
        return f"REFUSED before take-off: {outcome.reason}"
    verdict = "PASSED" if outcome.passed else "FAILED"
    least = outcome.min_clearance_m
    text = verdict + (f": clearance quad {least['quad'] * 100:.1f} cm, cable "
                      f"{least['cable'] * 100:.1f} cm, load {least['load'] * 100:.1f} cm"
                      if least else "")
    after = outcome.after_pass
    if after.t_pass is not None:
        text += (f"; stopped {after.stopping_distance_m:.2f} m past the wall, peak speed "
                 f"{after.peak_speed_after_pass:.2f} m/s, largest swing "
                 f"{after.largest_swing_deg_after_pass:.0f} deg")
    return text + (f" ({outcome.cause})" if outcome.cause else "")


def planner(plan) -> dict:
    """Who planned ``plan``: its model, solver and method (QP, SCP with its iterations, NLP)."""
    return {"model": plan.model, "solver": plan.solver, "method": plan.method,
            "iterations": plan.iterations, "converged": plan.converged}


def planner_text(plan) -> str:
    """``planner`` in words: "the pendulum model solved by Clarabel (SCP, 6 QPs)"."""
    how = f"SCP, {plan.iterations} QPs" if plan.method == "SCP" else plan.method
    return (f"the {plan.model} model solved by {plan.solver} ({how}"
            f"{'' if plan.converged else ', NOT converged'})")


def _first_line(error):
    return f"{type(error).__name__}: {(str(error).splitlines() or [''])[0]}"


def _finite(value):
    """``value`` as a float, None when not finite (not chosen, not rehearsed)."""
    return float(value) if math.isfinite(value) else None


@dataclasses.dataclass(frozen=True)
class TrackerTrial:
    """One tracker's flight in a trial: ``Outcome``'s verdict, its contacts counted, its least
    clearances (m; None when not flown to the wall), y_e at t_F (m) and the stop after the
    pass (None when it never passed)."""
    passed: bool
    refused: bool
    cause: str | None
    aborted: bool
    contacts: int
    min_clearance_m: dict[str, float] | None
    least_clearance_m: float | None
    y_e_at_tf: float | None
    stopping_distance_m: float | None
    peak_speed_after_pass: float | None
    largest_swing_deg_after_pass: float | None

    @classmethod
    def of(cls, outcome: "Outcome") -> "TrackerTrial":
        least, after = outcome.min_clearance_m, outcome.after_pass
        return cls(passed=outcome.passed, refused=outcome.refused, cause=outcome.cause,
                   aborted=outcome.aborted, contacts=len(outcome.contacts),
                   min_clearance_m=least,
                   least_clearance_m=None if least is None else min(least.values()),
                   y_e_at_tf=outcome.y_e_at_tf,
                   stopping_distance_m=None if after is None else after.stopping_distance_m,
                   peak_speed_after_pass=None if after is None else after.peak_speed_after_pass,
                   largest_swing_deg_after_pass=(None if after is None
                                                 else after.largest_swing_deg_after_pass))


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrialRecord:
    """A Monte Carlo trial's record: its ``seed`` and ``draws`` (the sweep's perturbation, SI
    units), the identified LOES (``K``, ``wn`` rad/s, ``zeta``), the cruise altitude (m) and
    chosen x_F (None: refused while planning), the stage-III dive (m) and slack phase, the
    search's predicted and the rehearsal's least clearance (m; None when not predicted or not
    rehearsed), the ``refusal`` (None: go), the ``planner`` of the plan (``planner``; None when
    refused while planning) and each tracker's flight."""
    seed: int
    draws: dict[str, float] = dataclasses.field(default_factory=dict)
    K: float
    wn: float
    zeta: float
    z_cruise: float | None
    xf: tuple[float, ...] | None
    dive_m: float
    slack: bool
    predicted_clearance_m: float | None
    refusal: str | None
    rehearsed_clearance_m: float | None
    planner: dict[str, str | int | bool] | None
    trackers: dict[str, TrackerTrial]

    def to_json(self) -> dict:
        """The record as the sweep keeps it (records.jsonl, the sweep's JSON and report)."""
        data = dataclasses.asdict(self)
        return {**data, "xf": None if self.xf is None else list(self.xf)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class FailedTrial:
    """A trial whose mission raised: ``error`` is its first line, ``traceback`` (a bug's; None
    for an :class:`InputError`) where it happened."""
    seed: int
    draws: dict[str, float] = dataclasses.field(default_factory=dict)
    error: str
    traceback: str | None = None

    def to_json(self) -> dict:
        data = dataclasses.asdict(self)
        return data if self.traceback is not None else {k: v for k, v in data.items()
                                                        if k != "traceback"}


def trial(scenario, seed, trackers=TRACKERS) -> TrialRecord | FailedTrial:
    """One Monte Carlo trial on ``scenario`` with mocap noise seed ``seed``: its record.

    A mission that raises :class:`InputError` (the trial's world cannot be planned) is a failed
    trial whose ``error`` says why; any other exception is a bug, recorded with its
    ``traceback`` as well."""
    scenario = as_scenario(scenario)
    truth = scenario.truth
    noise = dataclasses.replace(truth.motion_capture, seed=seed)
    truth = dataclasses.replace(truth, motion_capture=noise)
    try:
        result = run_mission(dataclasses.replace(scenario, truth=truth), trackers=trackers)
    except InputError as e:  # a world this trial drew that cannot be planned: a failed trial
        return FailedTrial(seed=int(seed), error=_first_line(e))
    except Exception as e:  # a bug: the sweep goes on, and the record keeps where it happened
        return FailedTrial(seed=int(seed), error=_first_line(e), traceback=traceback.format_exc())
    est, mp = result.estimate, result.mission_plan
    return TrialRecord(
        seed=int(seed), K=float(est.K), wn=float(est.wn), zeta=float(est.zeta),
        z_cruise=_finite(mp.z_cruise),
        xf=None if mp.spec is None else tuple(float(v) for v in mp.spec.xf),
        dive_m=float(mp.dive_m), slack=bool(mp.slack),
        predicted_clearance_m=_finite(mp.predicted_clearance_m), refusal=mp.refusal,
        rehearsed_clearance_m=_finite(_rehearsed(mp)),
        planner=None if mp.plan is None else planner(mp.plan),
        trackers={name: TrackerTrial.of(o) for name, o in result.outcomes.items()})
