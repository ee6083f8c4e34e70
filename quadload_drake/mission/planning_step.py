"""The mission's planning step (paper §III–IV): from the identified LOES to a judged plan.

Everything the desktop side knows comes from the identification log (the LOES) and the lab's
beliefs (``scenario.lab``: the measured geometry, the weighed masses, the datasheet delays); the
simulated truth (``scenario.truth``) is flown and judged, never read by the planner.

Design notes: docs/planning.md#x_f-from-the-window.
"""

import dataclasses
import math
import time

from quadload_drake.common.errors import Refusal
from quadload_drake.geometry.clearance import wall_faces
from quadload_drake.mission.beliefs import belief_checks
from quadload_drake.mission.rehearsal import DIVES, SLACK_DIVES
from quadload_drake.mission.verdict import Verdict, fit_check, preflight
from quadload_drake.planning.collocation import cost_bound, plan_swing
from quadload_drake.planning.setpoints import Plan
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.terminal import (
    PAPER_XF,
    centred_altitude,
    choose_terminal,
    swing_bound,
)

BEHIND_START_M = 2.0  # m: a window-chosen swing-up may back up this far behind its start point
SPEED_BOUND = 4.0  # m/s: |ẏ_Q| and |ẏ_e| of a window-chosen swing-up (the paper's Eq 27 bound)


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
        """Whether the rehearsal chose stage III's planned slack phase (never when not
        rehearsed)."""
        return self.rehearsal is not None and self.rehearsal.slack

    @property
    def replanner(self):
        """The rehearsal's ``replan`` tracker, for the flight of this plan to reuse (or None)."""
        return None if self.rehearsal is None else self.rehearsal.replanner


def _spec(world, xf, terminal):
    """The swing spec from the lab's hover point. The paper's terminal keeps its Eq 27 bounds;
    a window-chosen one bounds the swing by the cable (``swing_bound``), and y_Q by the room
    behind the wall and BEHIND_START_M behind the start, its speeds by SPEED_BOUND."""
    m = world.mission
    spec = dataclasses.replace(
        SwingSpec(),
        x0=[world.hover.y, 0.0, 0.0, 0.0],
        xf=list(xf),
        tf_min=m.tf,
        tf_max=m.tf,
        cable_length=world.cable.length,
    )
    if terminal == "paper":
        return spec
    w, bound = world.window, swing_bound(world.cable.length)
    front = wall_faces(w)[0] - world.quadrotor.arm_length
    v = SPEED_BOUND
    return dataclasses.replace(
        spec, x_min=[world.hover.y - BEHIND_START_M, -v, -bound, -v], x_max=[front, v, bound, v]
    )


REHEARSED_CANDIDATES = 3  # of the search's best terminal states, this many at most are rehearsed


def plan_mission(
    world, loes, *, terminal=None, z_cruise=None, tracker=None, dive=None, evidence=None
):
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
    if wrong or not fits:  # (a wrong belief, or geometry alone: no plan can pass, so none is
        return MissionPlan(
            spec=None,
            plan=None,
            z_cruise=math.nan,
            terminal=terminal,  # searched
            predicted_clearance_m=math.nan,  # for)
            planning_time_s=time.perf_counter() - start,
            refusal=wrong[0] if wrong else reason,
        )
    if terminal == "paper":
        spec = _spec(world, PAPER_XF, terminal)
        candidates = [(spec, centred_altitude(world, PAPER_XF[2]), math.nan)]
    else:
        try:
            ranked = choose_terminal(
                world,
                loes,
                spec=_spec(world, PAPER_XF, terminal),
                plan_fn=lambda s: plan_swing(loes, s, verify=False, closed_form=True),
                cost_bound=lambda s: cost_bound(loes, s),
                count=REHEARSED_CANDIDATES,
            )
        except Refusal as refusal:
            return MissionPlan(
                spec=None,
                plan=None,
                z_cruise=math.nan,
                terminal=terminal,
                predicted_clearance_m=math.nan,
                planning_time_s=time.perf_counter() - start,
                refusal=str(refusal),
            )
        candidates = [
            (spec, choice.z_cruise, choice.predicted_clearance_m) for choice, spec, _ in ranked
        ]
    best = None
    for spec, z, predicted in candidates:
        plan = plan_swing(loes, spec, model=model)
        z = z if z_cruise is None else z_cruise
        verdict = preflight(
            world,
            loes,
            plan,
            z_cruise=z,
            tracker=tracker,
            balance=z_cruise is None,
            dives=DIVES if dive is None else (dive,),
            slack_dives=SLACK_DIVES if dive is None else (),
            evidence=evidence,
        )
        z = z if verdict.rehearsal is None else verdict.rehearsal.z_cruise
        if math.isnan(predicted) or z_cruise is not None:
            predicted = verdict.passage.least_clearance_m
        mission_plan = MissionPlan(
            spec=spec,
            plan=plan,
            z_cruise=z,
            terminal=terminal,
            predicted_clearance_m=predicted,
            planning_time_s=math.nan,
            verdict=verdict,
            refusal=None if verdict.go else verdict.reason,
        )
        if verdict.go:
            best = mission_plan
            break
        if best is None or rehearsed_clearance(mission_plan) > rehearsed_clearance(best):
            best = mission_plan
    if not best.verdict.go and len(candidates) > 1:
        best.refusal = (
            f"of {len(candidates)} rehearsed swing-ups none passes; the best: {best.refusal}"
        )
    best.planning_time_s = time.perf_counter() - start
    return best


def judge_plan(world, loes, plan, *, z_cruise=None, tracker=None, dive=0.0, evidence=None):
    """A plan made elsewhere (a setpoint file) judged before stage II as ``plan_mission`` judges
    its own: at ``z_cruise`` (default: quad top and load bottom centred in the gap at the plan's
    final y_e), with the stage-III ``dive`` (m), rehearsed with ``tracker``; ``world`` is the
    lab's, ``evidence`` the identification's (as for ``plan_mission``). A :class:`MissionPlan`
    without a spec."""
    start = time.perf_counter()
    z = (
        z_cruise
        if z_cruise is not None
        else centred_altitude(world, float(plan.y_e_pred(plan.tf)[0]))
    )
    verdict = preflight(
        world, loes, plan, z_cruise=z, tracker=tracker, dives=(dive,), evidence=evidence
    )
    return MissionPlan(
        spec=None,
        plan=plan,
        z_cruise=z,
        terminal="given",
        predicted_clearance_m=verdict.passage.least_clearance_m,
        planning_time_s=time.perf_counter() - start,
        verdict=verdict,
        refusal=None if verdict.go else verdict.reason,
        dive=dive,
    )


def rehearsed_clearance(mission_plan):
    """The rehearsed least clearance of a mission plan (−inf: not rehearsed)."""
    return -math.inf if mission_plan.rehearsal is None else mission_plan.rehearsal.least_clearance_m


def planner(plan) -> dict:
    """Who planned ``plan``: its model, solver and method (QP, SCP with its iterations, NLP)."""
    return {
        "model": plan.model,
        "solver": plan.solver,
        "method": plan.method,
        "iterations": plan.iterations,
        "converged": plan.converged,
    }


def planner_text(plan) -> str:
    """``planner`` in words: "the pendulum model solved by Clarabel (SCP, 6 QPs)"."""
    how = f"SCP, {plan.iterations} QPs" if plan.method == "SCP" else plan.method
    return (
        f"the {plan.model} model solved by {plan.solver} ({how}"
        f"{'' if plan.converged else ', NOT converged'})"
    )
