"""The verdict before stage II: go, or refuse with the binding constraint, on what the lab knows.

Every check reads the lab's world and the identified LOES, never the simulated truth:

    cable, mass  the lab's beliefs against its identification (``beliefs.py``);
    fit          the gap against the thinnest body's height plus the required clearance;
    tilt         the plan's largest |ÿ_r| against g·tan φ_max;
    thrust       m·√(ÿ_r² + g²) against THRUST_SHARE of the rotors' 4·f_max;
    room         the stop after the wall within ``mission.stop_room_m`` (``terminal.stop_spec``);
    ground       the rehearsal's lowest load point above GROUND_CLEARANCE_M;
    clearance    the rehearsal's least clearance (``rehearsal.py``) against the pass margin plus
                 ``mission.clearance_allowance_m``.

The belief checks come first; the rehearsal is flown only when the others pass. A refused
flight is not flown (``RefusedOutcome``; exit status 3 from the verbs). Design notes:
docs/method.md#the-verdict-before-stage-ii.
"""

import dataclasses
import math
import typing

import numpy as np

from quadload_drake.mission.beliefs import belief_checks
from quadload_drake.mission.rehearsal import GROUND_CLEARANCE_M, Rehearsal, rehearse
from quadload_drake.planning.terminal import CLEARANCE_ENOUGH, Passage, predict_passage, stop_accel

__all__ = [
    "Verdict",
    "required_clearance",
    "fit_check",
    "preflight",
    "stage_three_text",
    "RefusedOutcome",
    "THRUST_SHARE",
    "PASS_CLEARANCE_M",
]

PASS_CLEARANCE_M = 0.02  # m: a pass counts when every body clears every edge by this much.
THRUST_SHARE = 0.9  # of the rotors' total thrust a plan may ask for (10 % left for attitude)
CHECK_STEP = 0.01  # s: the plan is checked on this grid
REHEARSAL_CUSHION_M = 0.005  # m: the gentlest dive is taken whose balanced clearance (expected
# from the flight at the search's altitude) clears the check by this
# much and reaches the search's CLEARANCE_ENOUGH; else the best dive


@dataclasses.dataclass(frozen=True)
class Verdict:
    """``go`` or not; ``reason`` names the first binding check with its numbers; ``checks`` maps
    each check to (value, limit, ok); ``passage`` is the search's quick prediction (and the stop
    the room check used), ``rehearsal`` the rehearsed flight the clearance check read (None when
    an earlier check refused)."""

    go: bool
    reason: str | None
    checks: dict[str, tuple[float, float, bool]]
    passage: Passage
    rehearsal: Rehearsal | None = None

    def summary(self) -> dict:
        return {
            "go": self.go,
            "reason": self.reason,
            "checks": {
                name: {"value": value, "limit": limit, "ok": ok}
                for name, (value, limit, ok) in self.checks.items()
            },
            "predicted_clearance_m": self.passage.least_clearance_m,
            "rehearsal": None if self.rehearsal is None else self.rehearsal.summary(),
        }


def required_clearance(lab):
    """The least clearance (m) a rehearsal must reach: the pass margin plus the lab's allowance."""
    return PASS_CLEARANCE_M + lab.mission.clearance_allowance_m


def fit_check(lab):
    """The fit check, (value, limit, ok, reason): the gap's height against what the bodies need to
    pass with the required clearance to both edges. The quad's box, rolled by φ, spans
    2·arm·|sin φ| + body_height·cos φ in z, at least min(body_height, 2·arm); the load spans
    2·radius; a pass needs the larger plus twice the required clearance. Necessary, not
    sufficient: a gap refused here cannot be passed by any plan."""
    q, w = lab.quadrotor, lab.window
    required = required_clearance(lab)
    quad, load = min(q.body_height, 2.0 * q.arm_length), 2.0 * lab.load.radius
    body, name = (quad, "quad") if quad >= load else (load, "load")
    need = body + 2.0 * required
    reason = (
        f"the gap is {w.gap_height * 100:.1f} cm high, but the {name} ({body * 100:.1f} cm at its "
        f"thinnest) "
        f"with the {required * 100:g} cm required clearance above and below needs {need * 100:.1f} "
        f"cm"
    )
    return w.gap_height, need, w.gap_height >= need, reason


def stage_three_text(rehearsal):
    """How a rehearsal flew stage III, in words: "stage-III dive 0.5 m (after a slack phase)"."""
    return f"stage-III dive {rehearsal.dive_m:g} m" + (
        " after a slack phase" if rehearsal.slack else ""
    )


def preflight(
    lab,
    loes,
    plan,
    *,
    z_cruise,
    tracker=None,
    balance=False,
    dives=(0.0,),
    slack_dives=(),
    evidence=None,
):
    """Judge flying ``plan`` at ``z_cruise`` with ``tracker`` (default the mission's) on the
    lab's world ``lab``, the identified ``loes`` and the identification's ``evidence``
    (``beliefs.Evidence``; None: the LOES alone). Once the other checks pass, the pass is
    rehearsed (``rehearsal.rehearse``: at ``z_cruise``, or with ``balance`` at the altitude that
    equalises the gap's edges, with the gentlest of ``dives`` that clears, then of
    ``slack_dives`` after a slack phase; the verdict is then for that altitude and stage III,
    ``verdict.rehearsal``)."""
    rehearsal = None
    g = lab.gravity
    t = np.arange(0.0, plan.tf + 1e-9, CHECK_STEP)
    accel = float(np.max(np.abs(plan.reference(t)[2])))
    tilt_accel = g * math.tan(lab.quadrotor.tilt_max)
    thrust = lab.total_mass * math.hypot(accel, g)
    thrust_max = THRUST_SHARE * 4.0 * lab.quadrotor.rotor_thrust_max
    passage = predict_passage(lab, loes, plan, z_cruise)
    required = required_clearance(lab)
    *fit, fit_reason = fit_check(lab)
    beliefs = belief_checks(lab, loes, evidence)
    checks = {
        **{name: check[:3] for name, check in beliefs.items()},
        "fit": tuple(fit),
        "tilt": (accel, tilt_accel, accel <= tilt_accel),
        "thrust": (thrust, thrust_max, thrust <= thrust_max),
        "room": (1.0 if passage.stop is not None else 0.0, 1.0, passage.stop is not None),
    }
    if all(ok for _, _, ok in checks.values()):
        rehearsal = rehearse(
            lab,
            plan,
            loes,
            z_cruise=z_cruise,
            tracker=tracker,
            balance=balance,
            dives=dives,
            enough=max(required + REHEARSAL_CUSHION_M, CLEARANCE_ENOUGH),
            required=required,
            slack_dives=slack_dives,
        )
        least = rehearsal.least_clearance_m  # (inf: never near the wall)
        checks["clearance"] = (least, required, required <= least < math.inf)  # (the wall
        checks["ground"] = (
            rehearsal.lowest_load_m,
            GROUND_CLEARANCE_M,  # first: a pass
            rehearsal.lowest_load_m >= GROUND_CLEARANCE_M,
        )  # into it is worse)
    reasons = {
        **{name: check[3] for name, check in beliefs.items()},
        "fit": fit_reason,
        "tilt": f"the plan asks for {accel:.2f} m/s² but the tilt limit "
        f"{lab.quadrotor.tilt_max:.2f} rad allows {tilt_accel:.2f} m/s²",
        "thrust": f"the plan asks for {thrust:.2f} N of thrust, beyond {thrust_max:.2f} N "
        f"({THRUST_SHARE:.0%} of the rotors' {4 * lab.quadrotor.rotor_thrust_max:.1f} N)",
        "clearance": (
            ""
            if rehearsal is None
            else f"rehearsed least clearance {rehearsal.least_clearance_m * 100:.1f} cm "
            f"({rehearsal.body}, on the lab's model, {stage_three_text(rehearsal)}) "
            f"is under the {PASS_CLEARANCE_M * 100:g} cm pass margin plus "
            f"{lab.mission.clearance_allowance_m * 100:g} cm allowance"
        ),
        "ground": (
            ""
            if rehearsal is None
            else f"the rehearsal brought the load to {rehearsal.lowest_load_m * 100:.0f} cm "
            f"above the "
            f"ground ({stage_three_text(rehearsal)}), under {GROUND_CLEARANCE_M * 100:g} cm"
        ),
        "room": (
            "quad and load are not predicted past the wall"
            if passage.entry is None
            else f"the stop from {passage.entry[1]:.2f} m/s does not fit within "
            f"{lab.mission.stop_room_m:g} m beyond the wall at {stop_accel(lab):.1f} m/s²"
        ),
    }
    failed = [name for name, (_, _, ok) in checks.items() if not ok]
    return Verdict(
        go=not failed,
        reason=reasons[failed[0]] if failed else None,
        checks=checks,
        passage=passage,
        rehearsal=rehearsal,
    )


@dataclasses.dataclass(frozen=True)
class RefusedOutcome:
    """The outcome of a flight refused before stage II: not flown, no clearance to the wall;
    ``reason`` is the verdict's (or the planner's), ``verdict`` the one that refused (None:
    refused while planning)."""

    passed: typing.ClassVar[bool] = False
    refused: typing.ClassVar[bool] = True
    aborted: typing.ClassVar[bool] = False
    min_clearance_m: typing.ClassVar[None] = None
    min_clearance_time_s: typing.ClassVar[None] = None
    contacts: typing.ClassVar[tuple] = ()
    after_pass: typing.ClassVar[None] = None
    y_e_at_tf: typing.ClassVar[None] = None
    reason: str
    verdict: Verdict | None = None

    @property
    def cause(self) -> str:
        return f"refused: {self.reason}"

    def to_json(self) -> dict:
        """The refusal as the verbs write it (``fly --json``, report.json, mission.json)."""
        return {
            "passed": False,
            "refused": True,
            "reason": self.reason,
            "cause": self.cause,
            "aborted": False,
            "min_clearance_m": None,
            "min_clearance_time_s": None,
            "contacts": [],
            "verdict": None if self.verdict is None else self.verdict.summary(),
        }
