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

import numpy as np

from quadload_drake.flights import fly_identification
from quadload_drake.identification import identify
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.terminal import PAPER_XF, centred_altitude, choose_terminal
from quadload_drake.systems.mode_switcher import (ABORT, ABORT_INFEASIBLE, ABORT_SWING,
                                                  ABORT_TRACKING, PASSED)
from quadload_drake.window_flight import TRACKERS, fly_window
from quadload_drake.world import as_scenario

__all__ = ["PASS_CLEARANCE_M", "PAPER_BASELINE", "MissionPlan", "MissionResult", "centred_altitude",
           "plan_mission", "evaluate_flight", "run_mission", "trial"]

PASS_CLEARANCE_M = 0.02  # m: a pass counts when every body clears every edge by this much.
ABORT_CAUSES = {ABORT_TRACKING: "tracking error", ABORT_SWING: "swing predicted off the plan",
                ABORT_INFEASIBLE: "plan beyond the vehicle's acceleration"}


@dataclasses.dataclass
class MissionPlan:
    """What the planner chose: the spec (Eq 25–29), the plan, the cruise altitude (m), how x_F
    was chosen and the predicted least clearance (m, for a window-chosen x_F)."""
    spec: SwingSpec
    plan: object
    z_cruise: float
    terminal: str
    predicted_clearance_m: float
    planning_time_s: float


@dataclasses.dataclass
class MissionResult:
    """The whole mission: identification, plan, and one evaluated flight per tracker.
    ``world`` is the simulated truth, ``lab`` what the desktop believed."""
    world: object
    lab: object
    identification: object        # FlightRecord of the chirp flight
    estimate: object              # LoesEstimate
    mission_plan: MissionPlan
    flights: dict                 # tracker -> FlightRecord
    outcomes: dict                # tracker -> evaluate_flight(...) dict
    timings: dict

    @property
    def default(self):
        return self.outcomes[self.lab.mission.tracker]


def _spec(world, xf):
    m = world.mission
    return dataclasses.replace(SwingSpec(), x0=[world.hover.y, 0.0, 0.0, 0.0], xf=list(xf),
                               tf_min=m.tf, tf_max=m.tf, cable_length=world.cable.length)


def plan_mission(world, loes, terminal=None):
    """Plan the swing-up on the identified ``loes`` (x_F from the window or the paper's);
    ``world`` is what the lab believes (its window, its cable, its mission)."""
    start = time.perf_counter()
    terminal = terminal or world.mission.terminal
    model = world.mission.planning_model
    if terminal == "paper":
        spec, z, predicted = _spec(world, PAPER_XF), centred_altitude(world, PAPER_XF[2]), math.nan
    else:
        choice, spec, _ = choose_terminal(world, loes, _spec(world, PAPER_XF),
                                          lambda s: plan_swing(loes, s, verify=False))
        z, predicted = choice.z_cruise, choice.predicted_clearance_m
    plan = plan_swing(loes, spec, model=model)
    return MissionPlan(spec, plan, z, terminal, predicted, time.perf_counter() - start)


def evaluate_flight(world, record, plan):
    """Did the flight pass? Clearances, contacts, stages, cable events, the hover after.
    The referee: ``world`` is the truth (where the wall really is)."""
    clearance = record.clearance
    stage = record.stage
    least = clearance["min_clearance_m"]
    final_speed = float(np.hypot(record.state[-1, 5], record.state[-1, 6]))
    beyond = bool(record.state[-1, 0] > world.window.wall_y + 0.5 * world.window.thickness
                  + world.quadrotor.arm_length)
    aborted = bool(np.any(stage == ABORT))
    slack = np.flatnonzero(np.diff(record.taut.astype(int)) != 0)
    t_f = world.mission.start + plan.tf
    i_f = int(np.argmin(np.abs(record.t - t_f)))
    x_f = record.state[i_f]
    passed = (not clearance["collided"] and not aborted and beyond and final_speed < 0.2
              and min(least.values()) >= PASS_CLEARANCE_M)
    if aborted:
        cause = "aborted before the wall: " + ABORT_CAUSES[record.abort_reason]
    elif clearance["collided"]:
        first = clearance["contacts"][0]
        cause = f"{first['body']} hit the {first['edge']} edge at t = {first['t']:.2f} s"
    elif min(least.values()) < PASS_CLEARANCE_M:
        body = min(least, key=least.get)
        cause = f"{body} cleared by only {least[body] * 100:.1f} cm"
    elif not beyond or final_speed >= 0.2:
        cause = "did not come to hover beyond the wall"
    else:
        cause = None
    return {
        "passed": passed, "cause": cause,
        "min_clearance_m": {k: float(v) for k, v in least.items()},
        "min_clearance_time_s": {k: float(v) for k, v in clearance["min_clearance_time_s"].items()},
        "contacts": clearance["contacts"], "aborted": aborted,
        "abort_time_s": float(record.t[np.argmax(stage == ABORT)]) if aborted else None,
        "passed_wall_time_s": (float(record.t[np.argmax(stage == PASSED)])
                               if np.any(stage == PASSED) else None),
        "hover_after": {"y": float(record.state[-1, 0]), "speed": final_speed, "beyond_wall": beyond},
        "cable_events": [{"t": float(record.t[i + 1]),
                          "to": "taut" if record.taut[i + 1] else "slack"} for i in slack],
        "y_e_at_tf": float(x_f[4] * math.sin(x_f[3])), "y_q_at_tf": float(x_f[0]),
        "wall_time_s": record.wall_time_s, "real_time_factor": float(record.t[-1] / record.wall_time_s),
    }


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
    estimate = identify(record.flight_log(), f_max=lab.chirp.f_max)
    timings["identify_s"] = time.perf_counter() - start - timings["identification_flight_s"]
    say(f"identified LOES: K = {estimate.K:.4f}, wn = {estimate.wn:.4f} rad/s, "
        f"zeta = {estimate.zeta:.4f}, fit {estimate.fit_percent:.1f} %")
    for warning in estimate.warnings:
        say(f"  warning: {warning}")
    say(f"planning the swing-up ({lab.mission.planning_model} model, "
        f"x_F from the {terminal or lab.mission.terminal}) ...")
    mission_plan = plan_mission(lab, estimate.loes, terminal)
    timings["planning_s"] = mission_plan.planning_time_s
    plan = mission_plan.plan
    say(f"  x_F = ({', '.join(f'{v:.2f}' for v in mission_plan.spec.xf)}), cruise z = "
        f"{mission_plan.z_cruise:.3f} m, cost {plan.cost:.3f}, t_F {plan.tf:.1f} s, "
        f"solved by {plan.solver} in {plan.solve_time_s * 1e3:.1f} ms")
    flights, outcomes = {}, {}
    for tracker in trackers:
        say(f"window flight, tracker '{tracker}' ...")
        flights[tracker] = fly_window(scenario, plan, estimate.loes, mission_plan.z_cruise, tracker)
        outcomes[tracker] = evaluate_flight(world, flights[tracker], plan)
        o = outcomes[tracker]
        say(f"  {'PASSED' if o['passed'] else 'FAILED'}: clearance quad "
            f"{o['min_clearance_m']['quad'] * 100:.1f} cm, cable {o['min_clearance_m']['cable'] * 100:.1f} cm, "
            f"load {o['min_clearance_m']['load'] * 100:.1f} cm" + (f" ({o['cause']})" if o["cause"] else ""))
    if paper_baseline:
        say(f"the paper's experiment: its PD on its x_F = {PAPER_XF} ...")
        baseline = plan_mission(lab, estimate.loes, terminal="paper")
        flights[PAPER_BASELINE] = fly_window(scenario, baseline.plan, estimate.loes, baseline.z_cruise,
                                             "paper")
        o = outcomes[PAPER_BASELINE] = evaluate_flight(world, flights[PAPER_BASELINE], baseline.plan)
        say(f"  {'PASSED' if o['passed'] else 'FAILED'}" + (f" ({o['cause']})" if o["cause"] else ""))
    timings["window_flights_s"] = sum(f.wall_time_s for f in flights.values())
    timings["total_s"] = time.perf_counter() - start
    return MissionResult(world, lab, record, estimate, mission_plan, flights, outcomes, timings)


def trial(scenario, seed, trackers=TRACKERS):
    """One Monte Carlo trial on ``scenario`` with mocap noise seed ``seed``: a small record."""
    scenario = as_scenario(scenario)
    truth = scenario.truth
    truth = dataclasses.replace(truth, motion_capture=dataclasses.replace(truth.motion_capture, seed=seed))
    try:
        result = run_mission(dataclasses.replace(scenario, truth=truth), trackers=trackers)
    except Exception as e:  # a trial that cannot plan is a failed trial with its reason
        return {"seed": seed, "error": f"{type(e).__name__}: {str(e).splitlines()[0]}"}
    est = result.estimate
    return {"seed": seed, "K": est.K, "wn": est.wn, "zeta": est.zeta,
            "xf": list(result.mission_plan.spec.xf), "z_cruise": result.mission_plan.z_cruise,
            "trackers": {name: {k: o[k] for k in ("passed", "cause", "min_clearance_m", "aborted",
                                                  "y_e_at_tf")}
                         for name, o in result.outcomes.items()}}
