"""The nonlinear pendulum of Eq 7: its link to the LOES, and plans on it."""

import dataclasses

import numpy as np
import pytest
import scipy.integrate
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.planning import DirectCollocation
from pydrake.systems.primitives import Linearize

from quadload_drake.common.errors import InputError
from quadload_drake.identification.loes import PAPER_LOES, Loes
from quadload_drake.planning import transcription
from quadload_drake.planning.collocation import available_solvers, plan_swing
from quadload_drake.planning.condensed_scp import CondensedQP
from quadload_drake.planning.pendulum import (
    Pendulum,
    load_acceleration_for,
    load_acceleration_jacobian,
    pendulum_for,
    swing_acceleration,
)
from quadload_drake.planning.solvers import INFEASIBLE_RESULTS, solver_for
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.world import GRAVITY


def eq7_y_e_ddot(y_e, y_e_dot, u, L, g=GRAVITY):
    """Paper Eq 5–6 with z̈_Q = 0: ÿ_e = −(ÿ_Q + y_e (L² ẏ_e²/(L² − y_e²)² + g/√(L² − y_e²)))/M."""
    M = L**2 / (L**2 - y_e**2)
    return -(u + y_e * (L**2 * y_e_dot**2 / (L**2 - y_e**2) ** 2 + g / np.sqrt(L**2 - y_e**2))) / M


def test_pendulum_linearises_to_the_loes_for_any_cable_length():
    L = 0.8
    system = pendulum_for(PAPER_LOES, length=L)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [0.0])
    linear = Linearize(
        system,
        context,
        input_port_index=system.get_input_port().get_index(),
        output_port_index=system.GetOutputPort("state").get_index(),
    )
    T = np.diag([1.0, 1.0, L, L])  # (y_Q, ẏ_Q, θ, θ̇) → (y_Q, ẏ_Q, y_e, ẏ_e) near hover
    np.testing.assert_allclose(T @ linear.A() @ np.linalg.inv(T), PAPER_LOES.A, atol=1e-12)
    np.testing.assert_allclose(T @ linear.B(), PAPER_LOES.B, atol=1e-12)


def test_with_g_over_L_and_unit_gain_it_is_eq7():
    L = 0.8
    system = Pendulum(L, np.sqrt(GRAVITY / L), 0.0, -1.0)
    theta, theta_dot, u = 0.6, -1.3, 2.5
    x_dot = system.derivatives(np.array([0.0, 0.0, theta, theta_dot]), u)
    y_e, y_e_dot = L * np.sin(theta), L * np.cos(theta) * theta_dot
    y_e_ddot = L * np.cos(theta) * x_dot[3] - L * np.sin(theta) * theta_dot**2
    assert y_e_ddot == pytest.approx(eq7_y_e_ddot(y_e, y_e_dot, u, L), rel=1e-12)


def integrate_eq7(plan, loes, L):
    """Eq 7 in the paper's own y_e form, with the LOES's gain and damping, by scipy's DOP853."""
    K, wn, zeta = loes.K, loes.wn, loes.zeta
    g = wn**2 * L  # the gravity term ω_n² L of the LOES-matched pendulum (g when L = g/ω_n²)

    def f(t, x):
        u = plan.input_trajectory.value(t)[0, 0]
        y_e, y_e_dot = x[2], x[3]
        # the input enters as −K·ÿ_Q (K = −1: Eq 7), damping as −2ζω_n ẏ_e
        return [
            x[1],
            u,
            y_e_dot,
            eq7_y_e_ddot(y_e, y_e_dot, -K * u, L, g) - 2 * zeta * wn * y_e_dot,
        ]

    knots = plan.input_trajectory.get_segment_times()
    x = np.array(plan.spec.x0, float)
    for a, b in zip(knots[:-1], knots[1:]):  # piecewise, so the FOH kinks are met exactly
        x = scipy.integrate.solve_ivp(f, (a, b), x, method="DOP853", rtol=1e-11, atol=1e-12).y[
            :, -1
        ]
    return x


@pytest.fixture(scope="module")
def pendulum_plan():
    return plan_swing(PAPER_LOES, SwingSpec(), model="pendulum")


def test_pendulum_plan_lands_on_x_F_on_eq7_within_1mm(pendulum_plan):
    final = integrate_eq7(pendulum_plan, PAPER_LOES, SwingSpec().cable_length)
    np.testing.assert_allclose(final, SwingSpec().xf, atol=1e-3)


def test_pendulum_plan_is_checked_on_eq7_and_keeps_its_bounds(pendulum_plan):
    assert np.max(np.abs(pendulum_plan.terminal_error)) < 1e-3
    assert pendulum_plan.max_bound_violation < 1e-3
    assert (pendulum_plan.solver, pendulum_plan.method) == ("closed form", "SCP")


def test_loes_plan_misses_x_F_on_eq7_by_the_reported_amount():
    plan = plan_swing(PAPER_LOES, SwingSpec())
    final = integrate_eq7(plan, PAPER_LOES, SwingSpec().cable_length)
    np.testing.assert_allclose(plan.pendulum_miss, final - SwingSpec().xf, atol=1e-5)
    assert plan.pendulum_miss[2] == pytest.approx(-0.05, abs=0.01)  # lands near y_e = 0.55 m
    assert plan.summary()["pendulum_miss"] == pytest.approx(list(plan.pendulum_miss))


def test_pendulum_cannot_reach_a_load_offset_beyond_its_cable():
    spec = SwingSpec()
    spec.cable_length = None  # L_eff = g/ω_n² = 0.576 m < y_e(t_F) = 0.6 m
    assert Loes(PAPER_LOES.K, PAPER_LOES.wn, PAPER_LOES.zeta).pendulum_length < 0.6
    with pytest.raises(InputError, match="infeasible.*beyond"):
        plan_swing(PAPER_LOES, spec, model="pendulum")


def test_the_convex_iterations_linearise_drakes_own_collocation_constraint():
    """The defects and Jacobian the SCP linearises are DirectCollocationConstraint's (AutoDiff)."""
    model = transcription.make_model(PAPER_LOES, "pendulum", 1.0)
    rng = np.random.default_rng(7)
    h, X, U = 0.07, rng.normal(scale=0.6, size=(4, 2)), rng.normal(scale=3.0, size=2)
    z = np.r_[X[:, 0], X[:, 1], U]  # (x_k, x_k+1, u_k, u_k+1): the transcription's knot values
    trans = transcription.Transcription(model, 2, "scp")
    trans.set_mesh(h)
    trans.linearise(z)
    (rows,) = trans.prog.linear_equality_constraints()  # the collocation rows D z' = D z − d(z)
    D, rhs = rows.evaluator().GetDenseA(), rows.evaluator().lower_bound()
    dc = DirectCollocation(model.system, model.system.CreateDefaultContext(), 2, h, h)
    y = dc.prog().generic_constraints()[0].evaluator().Eval(InitializeAutoDiff(np.r_[h, z]))
    d = ExtractValue(y).ravel()
    np.testing.assert_allclose(trans.defects(z)[:, 0], d, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D, ExtractGradient(y)[:, 1:], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D @ z - rhs, d, rtol=1e-12, atol=1e-12)


def test_the_condensed_qp_is_the_program_clarabel_solves():
    """An SCP QP condensed onto the inputs and solved by its active set (trust region, knot
    bounds and cuts) has Clarabel's optimum of the whole program, the box binding or not; where
    the region holds no linearised swing both say so (None; Clarabel: infeasible)."""
    spec = SwingSpec().with_y0(1.0).with_tf(3.0)  # bounds active between knots: cuts
    plan = plan_swing(PAPER_LOES, spec, model="pendulum", verify=False)
    trans = transcription.transcription(
        PAPER_LOES, "pendulum", spec.cable_length, plan.knots, "clarabel"
    )
    assert trans.cuts
    _, X, _, U = plan.knot_points
    lo, hi = trans.box
    z = np.clip(
        np.r_[trans.model.from_loes(X).T.ravel(), U]
        + 0.05 * np.random.default_rng(3).normal(size=5 * trans.knots),
        lo,
        hi,
    )
    qp = CondensedQP(trans, z)
    trans.linearise(z)
    solver, options = solver_for("clarabel")
    box_rows = 4 * (trans.knots - 2) + trans.knots
    for radius, box_binds in ((0.6, False), (0.45, True), (0.2, None)):
        region = np.maximum(lo, z - radius), np.minimum(hi, z + radius)
        z_qp, active = qp.solve(*region)
        result = trans.solve_in(region, solver, options)
        if box_binds is None:
            assert z_qp is None and result.get_solution_result() in INFEASIBLE_RESULTS
            continue
        assert result.is_success()
        np.testing.assert_allclose(z_qp, trans.knot_values(result), atol=1e-7)
        assert any(row < box_rows for row, _ in active) == box_binds
        assert any(row >= box_rows for row, _ in active)  # a cut holds


def test_where_the_condensed_qp_declines_clarabel_solves_the_same_plan(monkeypatch):
    """The fallback: every SCP QP declined by the active set goes to Clarabel (the whole
    program, elastic cuts and all); the plan is the same optimum, and says Clarabel made it."""
    spec = SwingSpec().with_y0(1.0).with_tf(3.0)  # cuts, as in the flown cases
    condensed = plan_swing(PAPER_LOES, spec, model="pendulum", verify=False)
    monkeypatch.setattr(CondensedQP, "solve", lambda self, lo, hi, start=(): (None, None))
    clarabel = plan_swing(PAPER_LOES, spec, model="pendulum", verify=False)
    assert (condensed.solver, clarabel.solver) == ("closed form", "Clarabel")
    assert clarabel.converged and clarabel.cuts == condensed.cuts
    assert clarabel.cost == pytest.approx(condensed.cost, rel=1e-9)
    t = np.array(clarabel.input_trajectory.get_segment_times())
    np.testing.assert_allclose(
        clarabel.input_trajectory.vector_values(t),
        condensed.input_trajectory.vector_values(t),
        atol=1e-6,
    )


def test_the_hull_bounds_every_sample_of_the_pendulum_trajectory():
    """``hull_excess`` on Eq 7 (interval arithmetic on the Bézier hull of the θ-form cubic)
    is never below the excess of the trajectory's samples in y_e, ẏ_e, y_P: the intervals it
    leaves unsampled cannot break a bound."""
    trans = transcription.Transcription(
        transcription.make_model(PAPER_LOES, "pendulum", 1.0), 12, "scp"
    )
    trans.set_problem(SwingSpec())
    trans.set_mesh(0.15)
    rng = np.random.default_rng(5)
    m = 200  # samples at j/200 of each interval
    for _ in range(20):
        X = np.vstack(
            [
                rng.normal(scale=1.5, size=(2, 12)),
                rng.uniform(-1.3, 1.3, size=12),
                rng.normal(scale=3.0, size=12),
            ]
        )
        U = rng.normal(scale=4.0, size=12)
        values = trans.interpolant(X, U, m)
        sampled = np.maximum(
            values - trans.hi[:, None, None], trans.lo[:, None, None] - values
        ).max(axis=(0, 2))
        bound = trans.hull_excess(X, U)
        assert np.all(bound >= sampled - 1e-12)
        assert np.any(bound < sampled + 0.5)  # a bound, not just large


needs_snopt = pytest.mark.skipif(
    "snopt" not in available_solvers(), reason="SNOPT is not available in this Drake build"
)
AGAINST_SNOPT = {(0.0, 5.0): "the flown case", (1.0, 3.0): "bounds active between knots"}


@pytest.fixture(scope="module")
def scp_and_snopt():
    plans = {}
    for y0, tf in AGAINST_SNOPT:
        spec = SwingSpec().with_y0(y0).with_tf(tf)
        plans[y0, tf] = (
            plan_swing(PAPER_LOES, spec, model="pendulum"),
            plan_swing(PAPER_LOES, spec, model="pendulum", solver="snopt"),
            plan_swing(PAPER_LOES, spec),
        )
    return plans


@needs_snopt
@pytest.mark.parametrize("case", list(AGAINST_SNOPT), ids=lambda c: f"y0={c[0]:g},tF={c[1]:g}")
def test_sequential_convex_programming_reaches_the_snopt_optimum(scp_and_snopt, case):
    scp, snopt, _ = scp_and_snopt[case]
    assert scp.converged and (scp.solver, snopt.solver) == ("closed form", "SNOPT")
    assert scp.cost == pytest.approx(snopt.cost, rel=1e-4)


@needs_snopt
@pytest.mark.parametrize("case", list(AGAINST_SNOPT), ids=lambda c: f"y0={c[0]:g},tF={c[1]:g}")
def test_its_plan_meets_x_F_and_the_bounds_on_eq7_as_the_loes_plan_does_on_the_loes(
    scp_and_snopt, case
):
    scp, _, loes = scp_and_snopt[case]
    assert np.max(np.abs(scp.terminal_error)) <= np.max(np.abs(loes.terminal_error))
    assert scp.max_bound_violation <= max(loes.max_bound_violation, 1e-6)


def test_a_swing_eq7_cannot_make_within_the_bounds_is_reported_infeasible():
    """|u| <= 1.8 m/s² on a 0.72 m cable: the LOES makes it, the pendulum (cos θ less authority)
    cannot (SNOPT agrees: its code 13)."""
    spec = dataclasses.replace(SwingSpec(), cable_length=0.72, u_min=-1.8, u_max=1.8)
    assert plan_swing(PAPER_LOES, spec, verify=False).cost > 0
    with pytest.raises(InputError, match="infeasible"):
        plan_swing(PAPER_LOES, spec, model="pendulum", verify=False)


def test_an_iteration_cut_short_is_reported_not_converged(monkeypatch):
    monkeypatch.setattr(transcription, "SCP_ITERATIONS", 2)
    plan = plan_swing(PAPER_LOES, SwingSpec(), model="pendulum", verify=False)
    assert not plan.converged and "NOT converged after 2 iterations" in plan.status
    assert plan.summary()["converged"] is False


def test_eq7_jacobians_are_drakes_autodiff_ones_and_the_y_e_form_is_the_theta_form():
    """The hand Jacobians of Eq 7 (θ form: the planner's; y_e form: the re-solve's) equal Drake's
    AutoDiffXd derivatives, and the y_e form's ÿ_e is L cos θ θ̈ − L sin θ θ̇² of the θ form."""
    L, loes = 0.9, Loes(K=-0.97, wn=3.2, zeta=0.03)
    eq7 = (L, loes.wn, loes.zeta, loes.K)
    system = pendulum_for(loes, length=L)
    rng = np.random.default_rng(11)
    for _ in range(20):
        theta, theta_dot, u = rng.uniform(-1.2, 1.2), rng.normal(scale=2.0), rng.normal(scale=4.0)
        x = np.array([rng.normal(), rng.normal(), theta, theta_dot])
        z = InitializeAutoDiff(np.r_[x, u]).ravel()
        x_dot = system.derivatives(z[:4], z[4])
        np.testing.assert_allclose(
            system.jacobian(x, u)[0], ExtractGradient(x_dot), rtol=1e-12, atol=1e-12
        )
        y_e, y_e_dot = L * np.sin(theta), L * np.cos(theta) * theta_dot
        w = InitializeAutoDiff(np.array([y_e, y_e_dot, u])).ravel()
        y_e_ddot = load_acceleration_for(*eq7)(*w)
        np.testing.assert_allclose(
            load_acceleration_jacobian(y_e, y_e_dot, u, *eq7),
            y_e_ddot.derivatives(),
            rtol=1e-12,
            atol=1e-12,
        )
        theta_ddot = swing_acceleration(theta, theta_dot, u, *eq7)
        assert y_e_ddot.value() == pytest.approx(
            L * np.cos(theta) * theta_ddot - L * np.sin(theta) * theta_dot**2, rel=1e-12, abs=1e-12
        )
