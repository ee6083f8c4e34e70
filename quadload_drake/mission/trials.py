"""A Monte Carlo trial (``trial(scenario, seed)``): a pure function of its arguments returning a
small typed record, so that a process pool or a distributed executor can run many.

Design notes: docs/sweeps.md#a-trial.
"""

import dataclasses
import math
import traceback

from quadload_drake.common.errors import InputError
from quadload_drake.mission.judging import Outcome
from quadload_drake.mission.planning_step import planner, rehearsed_clearance
from quadload_drake.mission.run import run_mission
from quadload_drake.world import TRACKERS, as_scenario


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
    def of(cls, outcome: Outcome) -> "TrackerTrial":
        least, after = outcome.min_clearance_m, outcome.after_pass
        return cls(
            passed=outcome.passed,
            refused=outcome.refused,
            cause=outcome.cause,
            aborted=outcome.aborted,
            contacts=len(outcome.contacts),
            min_clearance_m=least,
            least_clearance_m=None if least is None else min(least.values()),
            y_e_at_tf=outcome.y_e_at_tf,
            stopping_distance_m=None if after is None else after.stopping_distance_m,
            peak_speed_after_pass=None if after is None else after.peak_speed_after_pass,
            largest_swing_deg_after_pass=(
                None if after is None else after.largest_swing_deg_after_pass
            ),
        )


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
        return (
            data
            if self.traceback is not None
            else {k: v for k, v in data.items() if k != "traceback"}
        )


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
        seed=int(seed),
        K=float(est.K),
        wn=float(est.wn),
        zeta=float(est.zeta),
        z_cruise=_finite(mp.z_cruise),
        xf=None if mp.spec is None else tuple(float(v) for v in mp.spec.xf),
        dive_m=float(mp.dive_m),
        slack=bool(mp.slack),
        predicted_clearance_m=_finite(mp.predicted_clearance_m),
        refusal=mp.refusal,
        rehearsed_clearance_m=_finite(rehearsed_clearance(mp)),
        planner=None if mp.plan is None else planner(mp.plan),
        trackers={name: TrackerTrial.of(o) for name, o in result.outcomes.items()},
    )
