"""Swing-up planning with Drake's DirectCollocation (paper §III, Eq 21–22 with Eq 25–29).

``plan_swing`` plans the minimum-∫ÿ_Q² swing-up on the LOES (Eq 9: one convex QP, its closed
form certified by its KKT conditions where it settles, else Clarabel) or on the Eq 7 pendulum
(sequential convex programming on the same transcription, each QP condensed and solved by its
active set, started from the LOES plan; SNOPT, IPOPT and NLopt as a check). The cost is the
exact ∫u² of the first-order-hold input, Σ h/3 (u_k² + u_k u_{k+1} + u_{k+1}²); bounds hold
between knots by cuts on Drake's cubic Hermite interpolant; a plan whose input meets and leaves
its bound is planned again on a mesh refined about the input's corners. This module chooses the
knot count, searches a free t_F, refines and verifies; the solvers are in ``solvers.py``, the
transcription (QP, SCP, cuts) in ``transcription.py`` and ``condensed_scp.py``, the plan in
``swing_plan.py``.

Design notes: docs/planning.md#how-a-plan-is-made.
"""

import math
import time

import numpy as np
import scipy.optimize
from pydrake.solvers import GetProgramType

from quadload_drake.common.errors import Infeasible, InputError
from quadload_drake.planning.solvers import (
    SOLVERS,
    available_solvers,
    drake_notes_muted,
    solution_status,
    solver_for,
)
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.swing_plan import SwingPlan, knot_trajectories
from quadload_drake.planning.transcription import (
    foh_square_form,
    foh_square_integral,
    transcription,
)
from quadload_drake.planning.verify import bound_violation, simulate_loes
from quadload_drake.world import PLANNING_MODELS

__all__ = [
    "plan_swing",
    "sweep_tf",
    "cost_bound",
    "SwingPlan",
    "SOLVERS",
    "available_solvers",
    "MODELS",
    "foh_square_integral",
    "foh_square_form",
]

MODELS = PLANNING_MODELS
PHASE_STEP = 0.3  # rad: ω_n·h per knot interval; Hermite–Simpson then lands within ~2e-4 of x_F
FREE_TF_GRID = 5  # t_F values tried before the bounded Brent search of a free t_F
MESH_SPLIT = 4  # a saturated input's mesh: the intervals about its corners split in four
BOUND_MARGIN = 1e-2  # ``cost_bound``'s allowance for a refined mesh's optimum below a uniform one


def _refined_steps(tf, knots, corners):
    """The mesh for a saturated input: twice the knots, and every interval within one of a
    corner (a kink of the optimal input) split in MESH_SPLIT, so that the first-order hold can
    turn close to where the optimum does."""
    n = 2 * (knots - 1)
    h = tf / n
    near = set()
    for t in corners:
        j = min(int(t / h), n - 1)
        near.update(range(max(j - 1, 0), min(j + 2, n)))
    return np.concatenate(
        [np.full(MESH_SPLIT, h / MESH_SPLIT) if j in near else [h] for j in range(n)]
    )


def _knots(loes, tf):
    return max(11, math.ceil(tf * loes.wn / PHASE_STEP) + 1)


def _infeasible(spec, tf, solver_name, result):
    return Infeasible(
        f"infeasible: no swing from x0={list(spec.x0)} to x_F={list(spec.xf)} in t_F={tf:g} s "
        f"within the bounds (|u| in [{spec.u_min:g}, {spec.u_max:g}]); "
        f"{solver_name} reports {solution_status(result)}"
    )


def sweep_tf(loes, spec, tfs, solver="clarabel", knots=None):
    """Optimal ∫u² (inf where infeasible) on the LOES at each t_F of ``tfs`` (one transcription)."""
    spec.validate()
    solver = solver.lower()
    solver_obj, options = solver_for(solver)
    knots = knots or _knots(loes, max(tfs))
    trans = transcription(loes, "loes", None, knots, solver)
    trans.set_problem(spec)
    costs = []
    for tf in tfs:
        trans.set_mesh(tf / (knots - 1))
        result = trans.solve(solver_obj, options)[0]
        costs.append(result.get_optimal_cost() if result.is_success() else math.inf)
    return np.array(costs)


def cost_bound(loes, spec: SwingSpec):
    """A lower bound on the ∫u² of ``plan_swing(loes, spec)`` at a fixed t_F on the LOES: the
    optimum with no bound active on the plan's mesh (the QP's closed form with no cuts, the
    plan's own first round: equal to its cost where no bound binds), less BOUND_MARGIN of it (a
    saturated input's refined mesh may cost a little less). −inf where it has no closed form."""
    knots = _knots(loes, spec.tf_max)
    trans = transcription(loes, "loes", None, knots, "clarabel")
    trans.set_problem(spec)
    trans.set_mesh(spec.tf_max / (knots - 1))
    z = trans.closed_form()
    return -math.inf if z is None else trans.cost(trans.split(z)[1]) * (1.0 - BOUND_MARGIN)


def plan_swing(
    loes, spec: SwingSpec, *, model="loes", solver=None, knots=None, verify=True, closed_form=False
) -> SwingPlan:
    """Plan the minimum-∫ÿ_Q² swing-up (Eq 21–22) from x0 to x_F (Eq 25–29) on ``loes``.

    model: "loes" (Eq 9) or "pendulum" (Eq 7, started from the LOES plan);
    solver: the LOES's convex QP (the pendulum: sequential convex programming) by "clarabel",
    "osqp"; "snopt", "ipopt", "nlopt" the NLP of the same transcription; default on the LOES the
    QP's closed form (the plan's solver "closed form", its status the KKT certificate) where it
    settles with no input bound active, else Clarabel; on the pendulum Clarabel;
    knots: default one per 0.3 rad of ω_n t (the LOES's swing phase);
    verify: simulate the result (terminal error, bound violation);
    closed_form: on the LOES, the closed form (whatever ``solver``) where it settles, an input
    bound active or not, for the many plans of a search.
    A free t_F (spec.tf_min < spec.tf_max) minimises ∫u² + time_cost·t_F by a grid then a
    bounded Brent search over t_F, each a fixed-t_F program. Infeasible: :class:`InputError`.
    """
    spec.validate()
    with drake_notes_muted():  # the solver's word is in the plan or the error
        return _plan(loes, spec, model, solver, knots, verify, closed_form)


def _plan(loes, spec, model, solver, knots, verify, closed_form=False):
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' (known: {', '.join(MODELS)})")
    answer = solver is None or closed_form  # the LOES's closed form as the plan where it settles
    solver = (solver or "clarabel").lower()
    solver_obj, options = solver_for(solver)
    if model == "pendulum" and spec.free_tf:
        raise InputError("a free t_F is searched on the LOES; give the pendulum model one t_F")
    knots = knots or _knots(loes, spec.tf_max)
    build_start = time.perf_counter()
    warm = None
    if model == "pendulum":
        warm = plan_swing(loes, spec, knots=knots, verify=False, closed_form=True)
    trans = transcription(loes, model, spec.cable_length, knots, solver)
    trans.set_problem(spec)
    solve_time, sweep, iterations, outcome = 0.0, [], 0, "converged"
    build_time = time.perf_counter() - build_start

    def knot_guess(state, u):
        """Knot values of the trajectories (state in LOES coordinates) on the current mesh."""
        t = np.r_[0.0, np.cumsum(trans.h)]
        x = state(t)
        x[2] = np.clip(x[2], -0.99 * trans.model.length, 0.99 * trans.model.length)
        return trans.guess(np.r_[trans.model.from_loes(x).T.ravel(), u(t)])

    def evaluate(tf, steps=None, previous=None):
        """Solve at t_F on a uniform mesh (or ``steps``), started from the LOES plan (or the
        ``previous`` plan's trajectories); the objective and the result."""
        nonlocal solve_time, build_time, iterations, outcome
        start = time.perf_counter()
        trans.set_mesh(tf / (trans.knots - 1) if steps is None else steps)
        guess = None
        if warm is not None:
            source = warm if previous is None else previous
            guess = knot_guess(
                source.loes_state, lambda t: source.input_trajectory.vector_values(t)[0]
            )
        result, t_solve, scp_iterations, outcome = trans.solve(
            solver_obj, options, guess, answer, closed_form
        )
        if scp_iterations is not None:
            iterations += scp_iterations
        solve_time += t_solve
        build_time += time.perf_counter() - start - t_solve
        value = (
            trans.cost(trans.split(trans.knot_values(result))[1]) + spec.time_cost * tf
            if result.is_success() and outcome != "stalled"
            else math.inf
        )
        if steps is None:
            sweep.append((tf, value))
        return value, result

    def plan_of(result, status=""):
        z = trans.knot_values(result)
        cost, tf = trans.cost(trans.split(z)[1]), trans.tf
        knots = trans.knots_of(z)
        state, u = knot_trajectories(*knots)
        return SwingPlan(
            loes=loes,
            spec=spec.with_tf(tf),
            model=model,
            tf=tf,
            knots=trans.knots,
            solver=result.get_solver_id().name(),
            status=status,
            program_type=GetProgramType(trans.prog).name.lstrip("k"),
            cost=cost,
            objective=cost + spec.time_cost * tf,
            solve_time_s=solve_time,
            build_time_s=build_time,
            state_trajectory=state,
            input_trajectory=u,
            pendulum_length=trans.model.length
            if model == "pendulum"
            else (spec.cable_length or loes.pendulum_length),
            cuts=len(trans.cuts),
            tf_sweep=sweep,
            method="NLP" if trans.kind == "nlp" else trans.kind.upper(),
            iterations=iterations if trans.kind == "scp" else None,
            converged=outcome == "converged",
            knot_points=knots,
        )

    def refine(tf, result):
        """A saturated input is planned again on ``_refined_steps`` (its own transcription);
        if that fails, the plan on the uniform mesh stands."""
        nonlocal trans, outcome
        corners = trans.corners(trans.knot_values(result))
        if not corners or trans.kind == "nlp":
            return result
        previous = None if warm is None else plan_of(result)
        coarse = (trans, outcome)
        steps = _refined_steps(tf, knots, corners)
        trans = transcription(loes, model, spec.cable_length, len(steps) + 1, solver)
        trans.set_problem(spec)
        _, refined = evaluate(tf, steps, previous)
        if refined.is_success() and outcome != "stalled":
            return refined
        trans, outcome = coarse
        return result

    best_tf = spec.tf_min
    best_value, best = evaluate(best_tf)
    if spec.free_tf:
        grid = np.linspace(spec.tf_min, spec.tf_max, FREE_TF_GRID)
        for tf in grid[1:]:
            value, result = evaluate(tf)
            if value < best_value:
                best_tf, best_value, best = tf, value, result
        if math.isfinite(best_value):
            j = int(np.argmin([v for _, v in sweep]))
            lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
            found = scipy.optimize.minimize_scalar(
                lambda tf: evaluate(tf)[0],
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 5e-3},
            )
            if found.fun < best_value:
                best_value, best = evaluate(found.x)
                best_tf = found.x
        # the program holds the last t_F evaluated; rebuild the winner's for its trajectories
        if not math.isclose(trans.tf, best_tf, rel_tol=1e-12):
            best_value, best = evaluate(best_tf)
    if best.is_success() and outcome != "stalled":
        best = refine(best_tf, best)
    if not best.is_success():
        raise _infeasible(spec, best_tf, solver_obj.solver_id().name(), best)
    if outcome == "stalled":
        raise Infeasible(
            f"infeasible: no swing from x0={list(spec.x0)} to x_F={list(spec.xf)} in "
            f"t_F={best_tf:g} s within the bounds on Eq 7: sequential convex programming "
            f"stalls with collocation defects up to "
            f"{np.max(np.abs(trans.defects(trans.knot_values(best)))):.2g}"
        )
    status = solution_status(best)
    if trans.kind == "scp":
        status += (
            f"; SCP converged in {iterations} iterations"
            if outcome == "converged"
            else f"; SCP NOT converged after {iterations} iterations (largest defect "
            f"{np.max(np.abs(trans.defects(trans.knot_values(best)))):.2g})"
        )
    plan = plan_of(best, status)
    if verify:
        _verify(plan)
    return plan


def _verify(plan):
    """Fill the plan's checks: its model simulated on a 1 ms grid (the LOES exactly, Eq 7 by
    RK5), terminal error and bound violation."""
    spec, u = plan.spec, plan.input_trajectory
    knot_times = np.array(u.get_segment_times())
    Uk = u.vector_values(knot_times)[0]
    if plan.model == "loes":
        t, X = simulate_loes(plan.loes, knot_times, Uk, spec.x0)
    else:
        t, X = plan.eq7_response
    plan.terminal_error = X[:, -1] - np.array(spec.xf)
    plan.max_bound_violation = bound_violation(X, np.interp(t, knot_times, Uk), spec)
