"""The mission (paper §IV): the planning step and its verdict, the referee, the end-to-end run and
the Monte Carlo trial. The names below are the package's scripting interface."""

from quadload_drake.mission.judging import (
    ABORT_CAUSES,
    REST_SPEED,
    AfterPass,
    CableEvent,
    FlightOutcome,
    HoverAfter,
    Outcome,
    evaluate_flight,
    fly_pass,
    outcome_line,
)
from quadload_drake.mission.planning_step import (
    MissionPlan,
    judge_plan,
    plan_mission,
    planner,
    planner_text,
)
from quadload_drake.mission.run import PAPER_BASELINE, MissionResult, run_mission
from quadload_drake.mission.trials import FailedTrial, TrackerTrial, TrialRecord, trial
from quadload_drake.mission.verdict import PASS_CLEARANCE_M, RefusedOutcome
from quadload_drake.planning.terminal import centred_altitude

__all__ = [
    "ABORT_CAUSES",
    "PASS_CLEARANCE_M",
    "PAPER_BASELINE",
    "REST_SPEED",
    "AfterPass",
    "CableEvent",
    "FailedTrial",
    "FlightOutcome",
    "HoverAfter",
    "MissionPlan",
    "MissionResult",
    "Outcome",
    "RefusedOutcome",
    "TrackerTrial",
    "TrialRecord",
    "centred_altitude",
    "evaluate_flight",
    "fly_pass",
    "judge_plan",
    "outcome_line",
    "plan_mission",
    "planner",
    "planner_text",
    "run_mission",
    "trial",
]
