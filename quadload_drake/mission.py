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

import numpy as np

from quadload_drake.beliefs import belief_checks, evidence_of
from quadload_drake.errors import InputError, Refusal
from quadload_drake.identification_flight import fly_identification
from quadload_drake.identification import identify
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.terminal import PAPER_XF, centred_altitude, choose_terminal, swing_bound
from quadload_drake.systems.clearance import wall_faces
from quadload_drake.systems.mode_switcher import ABORT, ABORT_REPLAN, ABORT_SWING, ABORT_TRACKING
from quadload_drake.systems.plant import PlantState, swing_offset
from quadload_drake.rehearsal import DIVES, SLACK_DIVES
from quadload_drake.verdict import PASS_CLEARANCE_M, fit_check, preflight, refused_outcome
from quadload_drake.window_flight import fly_window
from quadload_drake.world import TRACKERS, as_scenario

__all__ = ["PASS_CLEARANCE_M", "PAPER_BASELINE", "MissionPlan", "MissionResult", "centred_altitude",
           "plan_mission", "judge_plan", "fly_pass", "evaluate_flight", "outcome_line", "planner",
           "planner_text", "run_mission", "trial"]

ABORT_CAUSES = {ABORT_TRACKING: "tracking error", ABORT_SWING: "swing predicted off the plan",
                ABORT_REPLAN: "no feasible re-plan to x_F"}
REST_SPEED = 0.1  # m/s: the vehicle has come to rest when its speed is under this at the end
BEHIND_START_M = 2.0  # m: a window-chosen swing-up may back up this far behind its start point
SPEED_BOUND = 4.0     # m/s: |ẏ_Q| and |ẏ_e| of a window-chosen swing-up (the paper's Eq 27 bound)


@dataclasses.dataclass
class MissionPlan:
    """What the planner chose: the spec (Eq 25–29), the plan, the cruise altitude (m), how x_F
    was chosen, the predicted least clearance (m) and the verdict before stage II. A mission
    refused while planning (no terminal state gets through) has ``plan`` None."""
    spec: SwingSpec
    plan: object
    z_cruise: float
    terminal: str
    predicted_clearance_m: float
    planning_time_s: float
    verdict: object = None
    refusal: str = None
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
    world: object
    lab: object
    identification: object        # FlightRecord of the chirp flight
    estimate: object              # LoesEstimate
    evidence: object              # beliefs.Evidence: what the identification says beyond it
    mission_plan: MissionPlan
    flights: dict                 # tracker -> FlightRecord
    outcomes: dict                # tracker -> evaluate_flight(...) dict
    timings: dict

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


def plan_mission(world, loes, terminal=None, z_cruise=None, tracker=None, dive=None,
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
        return MissionPlan(None, None, math.nan, terminal, math.nan,  # searched for)
                           time.perf_counter() - start, refusal=wrong[0] if wrong else reason)
    if terminal == "paper":
        spec = _spec(world, PAPER_XF, terminal)
        candidates = [(spec, centred_altitude(world, PAPER_XF[2]), math.nan)]
    else:
        try:
            ranked = choose_terminal(world, loes, _spec(world, PAPER_XF, terminal),
                                     lambda s: plan_swing(loes, s, verify=False),
                                     count=REHEARSED_CANDIDATES)
        except Refusal as refusal:
            return MissionPlan(None, None, math.nan, terminal, math.nan,
                               time.perf_counter() - start, refusal=str(refusal))
        candidates = [(spec, choice.z_cruise, choice.predicted_clearance_m)
                      for choice, spec, _ in ranked]
    best = None
    for spec, z, predicted in candidates:
        plan = plan_swing(loes, spec, model=model)
        z = z if z_cruise is None else z_cruise
        verdict = preflight(world, loes, plan, z, tracker, balance=z_cruise is None,
                            dives=DIVES if dive is None else (dive,),
                            slack_dives=SLACK_DIVES if dive is None else (), evidence=evidence)
        z = z if verdict.rehearsal is None else verdict.rehearsal.z_cruise
        if math.isnan(predicted) or z_cruise is not None:
            predicted = verdict.passage.least_clearance_m
        mission_plan = MissionPlan(spec, plan, z, terminal, predicted, math.nan, verdict,
                                   None if verdict.go else verdict.reason)
        if verdict.go:
            best = mission_plan
            break
        if best is None or _rehearsed(mission_plan) > _rehearsed(best):
            best = mission_plan
    if not best.verdict.go and len(candidates) > 1:
        best.refusal = f"of {len(candidates)} rehearsed swing-ups none passes; the best: {best.refusal}"
    best.planning_time_s = time.perf_counter() - start
    return best


def judge_plan(world, loes, plan, z_cruise=None, tracker=None, dive=0.0, evidence=None):
    """A plan made elsewhere (a setpoint file) judged before stage II as ``plan_mission`` judges
    its own: at ``z_cruise`` (default: quad top and load bottom centred in the gap at the plan's
    final y_e), with the stage-III ``dive`` (m), rehearsed with ``tracker``; ``world`` is the
    lab's, ``evidence`` the identification's (as for ``plan_mission``). A :class:`MissionPlan`
    without a spec."""
    start = time.perf_counter()
    z = z_cruise if z_cruise is not None else centred_altitude(world, float(plan.y_e_pred(plan.tf)[0]))
    verdict = preflight(world, loes, plan, z, tracker, dives=(dive,), evidence=evidence)
    return MissionPlan(None, plan, z, "given", verdict.passage.least_clearance_m,
                       time.perf_counter() - start, verdict, None if verdict.go else verdict.reason,
                       dive=dive)


def _rehearsed(mission_plan):
    """The rehearsed least clearance of a mission plan (−inf: not rehearsed)."""
    return -math.inf if mission_plan.rehearsal is None else mission_plan.rehearsal.least_clearance_m


def _after_the_pass(world, record):
    """How the flight ended after the quad's rear passed the wall's far face (the truth): the
    pass time, the stopping distance beyond the far face (m), the peak speed (m/s), the largest
    swing (deg), the time the swing last exceeded the settle bound, and the verdicts."""
    m, far = world.mission, wall_faces(world.window)[1]
    x = PlantState(record.state.T)
    past = x.y_Q - world.quadrotor.arm_length > far
    speed = np.hypot(x.yd_Q, x.zd_Q)
    if not past.any():
        return {"t_pass": None, "beyond_wall": False, "at_rest": bool(speed[-1] < REST_SPEED)}
    i = int(np.argmax(past))
    swing = np.degrees(np.abs(x.theta[i:]))
    over = np.flatnonzero(swing >= m.settle_swing_deg)
    t_swing = float(record.t[i + over[-1]]) if over.size else float(record.t[i])
    t_pass = float(record.t[i])
    return {
        "t_pass": t_pass, "beyond_wall": bool(past[-1]),
        "stopping_distance_m": float(np.max(x.y_Q[i:]) - far),
        "peak_speed_after_pass": float(np.max(speed[i:])),
        "largest_swing_deg_after_pass": float(np.max(swing)),
        "swing_settled_at_s": t_swing if t_swing < record.t[-1] else None,
        "at_rest": bool(speed[-1] < REST_SPEED),
        "swing_settled": bool(t_swing - t_pass <= m.settle_time_s
                              and record.t[-1] - t_pass >= m.settle_time_s),
    }


def evaluate_flight(world, record, plan):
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
    aborted = bool(np.any(stage == ABORT))
    slack = np.flatnonzero(np.diff(record.taut.astype(int)) != 0)
    t_f = world.mission.start + plan.tf
    i_f = int(np.argmin(np.abs(record.t - t_f)))
    x_f, last = record.state[i_f], PlantState(record.state[-1])
    after = _after_the_pass(world, record)
    room = world.mission.stop_room_m
    reported = not aborted or clearance["collided"]  # an abort's clearance is to no wall it met
    stopped = (after["beyond_wall"] and after["at_rest"] and after["swing_settled"]
               and after["stopping_distance_m"] <= room)
    passed = (not clearance["collided"] and not aborted and stopped
              and min(least.values()) >= PASS_CLEARANCE_M)
    if clearance["collided"]:  # (an aborted flight too: its contacts are never hidden)
        first = clearance["contacts"][0]
        cause = f"{first['body']} hit the {first['edge']} edge at t = {first['t']:.2f} s"
    elif aborted:
        cause = "aborted before the wall: " + ABORT_CAUSES[record.abort_reason]
    elif min(least.values()) < PASS_CLEARANCE_M:
        body = min(least, key=least.get)
        cause = f"{body} cleared by only {least[body] * 100:.1f} cm"
    elif not after["beyond_wall"]:
        cause = "did not settle: not beyond the wall at the end"
    elif after["stopping_distance_m"] > room:
        cause = (f"did not settle: ran {after['stopping_distance_m']:.2f} m past the wall "
                 f"(room {room:g} m)")
    elif not after["at_rest"]:
        cause = "did not settle: still moving at the end"
    elif not after["swing_settled"]:
        cause = (f"did not settle: swing over {world.mission.settle_swing_deg:g} deg "
                 f"{world.mission.settle_time_s:g} s after the pass")
    else:
        cause = None
    return {
        "passed": passed, "refused": False, "cause": cause,
        "min_clearance_m": {k: float(v) for k, v in least.items()} if reported else None,
        "min_clearance_time_s": ({k: float(v) for k, v in clearance["min_clearance_time_s"].items()}
                                 if reported else None),
        "contacts": clearance["contacts"], "aborted": aborted,
        "abort_time_s": float(record.t[np.argmax(stage == ABORT)]) if aborted else None,
        "passed_wall_time_s": after["t_pass"],
        "after_pass": after,
        "hover_after": {"y": float(last.y_Q), "speed": float(np.hypot(last.yd_Q, last.zd_Q)),
                        "beyond_wall": after["beyond_wall"]},
        "cable_events": [{"t": float(record.t[i + 1]),
                          "to": "taut" if record.taut[i + 1] else "slack"} for i in slack],
        "planned_slack_s": None if record.slack_window_s is None else list(record.slack_window_s),
        "y_e_at_tf": float(swing_offset(x_f)), "y_q_at_tf": float(x_f[0]),
        "wall_time_s": record.wall_time_s, "real_time_factor": float(record.t[-1] / record.wall_time_s),
    }


def fly_pass(scenario, loes, mission_plan, tracker=None):
    """Fly ``mission_plan`` with ``tracker`` (default the lab's) through the window and judge it
    on the truth (``evaluate_flight``); a refused plan is not flown. ``(record, outcome)``, the
    record None when not flown."""
    scenario = as_scenario(scenario)
    if mission_plan.refused:
        return None, refused_outcome(mission_plan.refusal, mission_plan.verdict)
    record = fly_window(scenario, mission_plan.plan, loes, mission_plan.z_cruise,
                        tracker or scenario.lab.mission.tracker,
                        replanner=mission_plan.replanner, dive=mission_plan.dive_m,
                        slack=mission_plan.slack)
    return record, evaluate_flight(scenario.truth, record, mission_plan.plan)


PAPER_BASELINE = "paper PD, paper x_F"  # the paper's experiment as it was flown (Eq 18–20, Eq 26)


def run_mission(scenario, trackers=None, progress=None, terminal=None, paper_baseline=False):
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
    mission_plan = plan_mission(lab, estimate.loes, terminal, evidence=evidence)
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
        flown, outcomes[tracker] = fly_pass(scenario, estimate.loes, mission_plan, tracker)
        if flown is not None:
            flights[tracker] = flown
            say("  " + outcome_line(outcomes[tracker]))
    if paper_baseline and not mission_plan.refused:  # the paper had no verdict: its experiment
        # is flown as it was, where the mission itself is not refused
        say(f"the paper's experiment: its PD on its x_F = {PAPER_XF} ...")
        baseline = plan_mission(lab, estimate.loes, terminal="paper", tracker="paper", dive=0.0,
                                z_cruise=centred_altitude(lab, PAPER_XF[2]), evidence=evidence)
        flights[PAPER_BASELINE] = fly_window(scenario, baseline.plan, estimate.loes, baseline.z_cruise,
                                             "paper")
        o = outcomes[PAPER_BASELINE] = evaluate_flight(world, flights[PAPER_BASELINE], baseline.plan)
        o["verdict"] = baseline.verdict.summary()
        say("  " + outcome_line(o))
    timings["window_flights_s"] = sum(f.wall_time_s for f in flights.values())
    timings["total_s"] = time.perf_counter() - start
    return MissionResult(world, lab, record, estimate, evidence, mission_plan, flights, outcomes,
                         timings)


def outcome_line(outcome):
    """One line of an outcome: the verdict, the clearances (or why there are none) and the stop."""
    if outcome["refused"]:
        return f"REFUSED before take-off: {outcome['reason']}"
    verdict = "PASSED" if outcome["passed"] else "FAILED"
    least = outcome["min_clearance_m"]
    text = verdict + (f": clearance quad {least['quad'] * 100:.1f} cm, cable {least['cable'] * 100:.1f} cm, "
                      f"load {least['load'] * 100:.1f} cm" if least else "")
    after = outcome.get("after_pass") or {}
    if after.get("t_pass") is not None:
        text += (f"; stopped {after['stopping_distance_m']:.2f} m past the wall, peak speed "
                 f"{after['peak_speed_after_pass']:.2f} m/s, largest swing "
                 f"{after['largest_swing_deg_after_pass']:.0f} deg")
    return text + (f" ({outcome['cause']})" if outcome["cause"] else "")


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


def trial(scenario, seed, trackers=TRACKERS):
    """One Monte Carlo trial on ``scenario`` with mocap noise seed ``seed``: a small record.

    A mission that raises :class:`InputError` (the trial's world cannot be planned) is a failed
    trial whose ``error`` says why; any other exception is a bug, recorded with its
    ``traceback`` as well."""
    scenario = as_scenario(scenario)
    truth = scenario.truth
    truth = dataclasses.replace(truth, motion_capture=dataclasses.replace(truth.motion_capture, seed=seed))
    try:
        result = run_mission(dataclasses.replace(scenario, truth=truth), trackers=trackers)
    except InputError as e:  # a world this trial drew that cannot be planned: a failed trial
        return {"seed": seed, "error": _first_line(e)}
    except Exception as e:  # a bug: the sweep goes on, and the record keeps where it happened
        return {"seed": seed, "error": _first_line(e), "traceback": traceback.format_exc()}
    est, mp = result.estimate, result.mission_plan
    keys = ("passed", "refused", "cause", "min_clearance_m", "aborted", "y_e_at_tf", "after_pass")
    return {"seed": seed, "K": est.K, "wn": est.wn, "zeta": est.zeta,
            "xf": None if mp.spec is None else list(mp.spec.xf), "z_cruise": mp.z_cruise,
            "dive_m": mp.dive_m, "slack": mp.slack,
            "predicted_clearance_m": mp.predicted_clearance_m, "refusal": mp.refusal,
            "rehearsed_clearance_m": _rehearsed(mp),
            "planner": None if mp.plan is None else planner(mp.plan),
            "trackers": {name: {**{k: o.get(k) for k in keys}, "contacts": len(o["contacts"])}
                         for name, o in result.outcomes.items()}}
