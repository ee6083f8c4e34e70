"""The mission end to end (paper §IV): identification flight → identify → plan → window pass.

Design notes: docs/method.md#the-mission.
"""

import dataclasses
import time

from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.flights.vehicle import FlightRecord
from quadload_drake.flights.window_flight import fly_window
from quadload_drake.identification import LoesEstimate, identify
from quadload_drake.mission.beliefs import Evidence, evidence_of
from quadload_drake.mission.judging import Outcome, evaluate_flight, fly_pass, outcome_line
from quadload_drake.mission.planning_step import MissionPlan, plan_mission, planner_text
from quadload_drake.planning.terminal import PAPER_XF, centred_altitude
from quadload_drake.world import TRACKERS, World, as_scenario


@dataclasses.dataclass
class MissionResult:
    """The whole mission: identification, plan, and one evaluated flight per tracker.
    ``world`` is the simulated truth, ``lab`` what the desktop believed."""

    world: World
    lab: World
    identification: FlightRecord  # the chirp flight
    estimate: LoesEstimate
    evidence: Evidence  # what the identification says beyond the LOES
    mission_plan: MissionPlan
    flights: dict[str, FlightRecord]
    outcomes: dict[str, Outcome]  # tracker -> its judged flight (or refusal)
    timings: dict[str, float]

    @property
    def default(self):
        return self.outcomes[self.lab.mission.tracker]

    def plan_flown_by(self, tracker):
        """The plan ``tracker`` flew: the mission's plan for the trackers, None for the paper's
        baseline (``PAPER_BASELINE``), flown on a plan of its own."""
        return self.mission_plan.plan if tracker in TRACKERS else None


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
    say(
        f"identified LOES: K = {estimate.K:.4f}, wn = {estimate.wn:.4f} rad/s, "
        f"zeta = {estimate.zeta:.4f}, fit {estimate.fit_percent:.1f} %"
    )
    for warning in estimate.warnings:
        say(f"  warning: {warning}")
    say(
        f"planning the swing-up ({lab.mission.planning_model} model, "
        f"x_F from the {terminal or lab.mission.terminal}) ..."
    )
    mission_plan = plan_mission(lab, estimate.loes, terminal=terminal, evidence=evidence)
    timings["planning_s"] = mission_plan.planning_time_s
    plan = mission_plan.plan
    if plan is not None:
        say(
            f"  x_F = ({', '.join(f'{v:.2f}' for v in mission_plan.spec.xf)}), cruise z = "
            f"{mission_plan.z_cruise:.3f} m, cost {plan.cost:.3f}, t_F {plan.tf:.1f} s, "
            f"{planner_text(plan)} in {plan.solve_time_s * 1e3:.1f} ms; predicted least "
            f"clearance {mission_plan.predicted_clearance_m * 100:.1f} cm"
        )
    say(
        "verdict before stage II: "
        + ("GO" if not mission_plan.refused else f"REFUSED — {mission_plan.refusal}")
    )
    flights, outcomes = {}, {}
    for tracker in trackers:
        if not mission_plan.refused:
            say(f"window flight, tracker '{tracker}' ...")
        flown, outcomes[tracker] = fly_pass(scenario, estimate.loes, mission_plan, tracker=tracker)
        if flown is not None:
            flights[tracker] = flown
            say("  " + outcome_line(outcomes[tracker]))
    if paper_baseline and not mission_plan.refused:  # the paper had no verdict: its experiment
        # is flown as it was, where the mission itself is not refused
        say(f"the paper's experiment: its PD on its x_F = {PAPER_XF} ...")
        baseline = plan_mission(
            lab,
            estimate.loes,
            terminal="paper",
            tracker="paper",
            dive=0.0,
            z_cruise=centred_altitude(lab, PAPER_XF[2]),
            evidence=evidence,
        )
        flights[PAPER_BASELINE] = fly_window(
            scenario, baseline.plan, estimate.loes, z_cruise=baseline.z_cruise, tracker="paper"
        )
        judged = evaluate_flight(world, flights[PAPER_BASELINE], baseline.plan)
        outcomes[PAPER_BASELINE] = dataclasses.replace(judged, verdict=baseline.verdict)
        say("  " + outcome_line(outcomes[PAPER_BASELINE]))
    timings["window_flights_s"] = sum(f.wall_time_s for f in flights.values())
    timings["total_s"] = time.perf_counter() - start
    return MissionResult(
        world=world,
        lab=lab,
        identification=record,
        estimate=estimate,
        evidence=evidence,
        mission_plan=mission_plan,
        flights=flights,
        outcomes=outcomes,
        timings=timings,
    )
