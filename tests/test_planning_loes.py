"""Swing-up plans on the paper's LOES (Eq 9, 24–29), checked against physics, not the solver."""

import dataclasses
import logging

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from pydrake.solvers import ClarabelSolver, SolverOptions
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from quadload_drake.common.errors import InputError
from quadload_drake.identification.loes import PAPER_LOES, Loes
from quadload_drake.planning import active_set, solvers
from quadload_drake.planning.collocation import plan_swing, sweep_tf
from quadload_drake.planning.solvers import drake_notes_muted
from quadload_drake.planning.spec import SwingSpec, paper_cases

CASES = paper_cases()


@pytest.fixture(scope="module")
def plans():
    return {case: plan_swing(PAPER_LOES, spec, verify=False) for case, spec in CASES}


def drake_simulation(loes, plan):
    """The LOES as Drake's C++ LinearSystem under the plan's input, logged every 1 ms."""
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(plan.input_trajectory))
    system = builder.AddSystem(loes.linear_system())
    builder.Connect(source.get_output_port(), system.get_input_port())
    logger = LogVectorOutput(system.get_output_port(), builder, 1e-3)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-11, max_step_size=1e-3),
        simulator,
    )
    context = simulator.get_mutable_context()
    system.GetMyMutableContextFromRoot(context).SetContinuousState(plan.spec.x0)
    simulator.AdvanceTo(plan.tf)
    log = logger.FindLog(context)
    final = system.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector()
    return log.sample_times(), log.data(), final


def gramian_optimum(loes, spec, tf):
    """J* = dᵀ W(t_F)⁻¹ d, W the controllability Gramian (Van Loan), d = x_F − e^{A t_F} x_0."""
    A, B = loes.A, loes.B
    M = np.block([[-A, B @ B.T], [np.zeros((4, 4)), A.T]])
    E = scipy.linalg.expm(M * tf)
    W = E[4:, 4:].T @ E[:4, 4:]
    d = np.array(spec.xf) - scipy.linalg.expm(A * tf) @ np.array(spec.x0)
    lam = np.linalg.solve(W, d)
    return d @ lam, lam


@pytest.mark.parametrize("case", [c for c, _ in CASES], ids=lambda c: f"y0={c[0]:g},tF={c[1]:g}")
def test_every_paper_case_reaches_x_F_within_1mm_on_the_exact_loes(plans, case):
    plan = plans[case]
    _, _, final = drake_simulation(PAPER_LOES, plan)
    np.testing.assert_allclose(final, plan.spec.xf, atol=1e-3)


@pytest.mark.parametrize("case", [c for c, _ in CASES], ids=lambda c: f"y0={c[0]:g},tF={c[1]:g}")
def test_every_paper_case_keeps_all_bounds_within_1mm_on_a_1ms_grid(plans, case):
    plan = plans[case]
    t, X, _ = drake_simulation(PAPER_LOES, plan)
    assert np.all(np.diff(t) <= 1e-3 + 1e-9)
    spec = plan.spec
    assert np.all(X >= np.array(spec.x_min)[:, None] - 1e-3)
    assert np.all(X <= np.array(spec.x_max)[:, None] + 1e-3)
    u = plan.input_trajectory.vector_values(t)
    assert np.all((u >= spec.u_min - 1e-3) & (u <= spec.u_max + 1e-3))


def test_cost_is_the_continuous_optimum_within_0p1_percent_where_no_bound_is_active(plans):
    spec = dict(CASES)[(0.0, 7.0)]
    J_star, lam = gramian_optimum(PAPER_LOES, spec, 7.0)
    # the unconstrained optimum u*(t) = Bᵀe^{Aᵀ(t_F−t)}W⁻¹d stays inside |u| <= 6: no active bound
    u_star = [
        (PAPER_LOES.B.T @ scipy.linalg.expm(PAPER_LOES.A.T * (7.0 - t)) @ lam)[0]
        for t in np.linspace(0, 7, 141)
    ]
    assert max(abs(np.array(u_star))) < spec.u_max
    assert plans[(0.0, 7.0)].cost == pytest.approx(J_star, rel=1e-3)


def test_cost_is_the_exact_integral_of_the_returned_input_squared(plans):
    plan = plans[(1.0, 5.0)]
    t = np.linspace(0, plan.tf, 200001)
    u = plan.input_trajectory.vector_values(t)[0]
    assert plan.cost == pytest.approx(scipy.integrate.trapezoid(u**2, t), rel=1e-7)


def test_cost_falls_as_tf_grows():
    costs = sweep_tf(PAPER_LOES, SwingSpec(), [3.0, 4.0, 5.0, 6.0, 7.0])
    assert np.all(np.diff(costs) < 0)


def test_the_default_program_on_the_loes_is_a_convex_qp(plans):
    """Drake's own reading of the program (``GetProgramType``): a QP, so no NLP solver is needed."""
    assert plans[(0.0, 5.0)].program_type == "QP"


def test_the_default_plan_is_the_qps_optimum_an_independent_convex_solver_finds(plans):
    osqp = plan_swing(PAPER_LOES, SwingSpec(), solver="osqp", verify=False)
    assert plans[(0.0, 5.0)].cost == pytest.approx(osqp.cost, rel=1e-6)


def clarabel_to(tolerance):
    """Clarabel's options with its gap, feasibility and KKT-ratio tolerances at ``tolerance``."""

    def options(equilibrate=False):
        option = SolverOptions()
        for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
            option.SetOption(ClarabelSolver.id(), key, tolerance)
        option.SetOption(ClarabelSolver.id(), "max_iter", 400)
        return [option]

    return options


def test_the_default_plan_is_the_closed_form_certified_by_kkt_and_equal_to_clarabels(
    plans, monkeypatch
):
    """Where no input bound is active (the nine Fig 7 cases, four with cuts), the plan is the
    QP's closed form, its status the KKT certificate; Clarabel on the same program, its
    tolerances at 1e-14 (1e-13 where it cannot reach that: "AlmostSolved"; at its defaults it
    stops within ~3e-5 m/s² of the optimum), finds the same cuts, u within 1e-9 m/s² and the
    cost within 1e-12."""
    for case, spec in CASES:
        plan = plans[case]
        assert plan.solver == "closed form" and "KKT conditions hold" in plan.status
        for tolerance in (1e-14, 1e-13):
            monkeypatch.setattr(solvers, "clarabel_options", clarabel_to(tolerance))
            clarabel = plan_swing(PAPER_LOES, spec, solver="clarabel", verify=False)
            if clarabel.status.endswith("(Solved)"):
                break
        assert clarabel.status.endswith("(Solved)")
        assert clarabel.solver == "Clarabel" and clarabel.cuts == plan.cuts
        np.testing.assert_allclose(plan.knot_points[3], clarabel.knot_points[3], rtol=0, atol=1e-9)
        assert plan.cost == pytest.approx(clarabel.cost, rel=1e-12)


def test_clarabel_plans_where_an_input_bound_is_active_or_the_kkt_check_fails(monkeypatch):
    """The saturated (1 m, 2 s) rides |u| = 6: Clarabel's plan. With every KKT residual
    refused (FEASIBILITY below round-off) the closed form never settles: Clarabel's plan, the
    closed form's optimum to Clarabel's accuracy."""
    saturated = plan_swing(PAPER_LOES, SwingSpec().with_y0(1.0).with_tf(2.0), verify=False)
    assert saturated.solver == "Clarabel"
    spec = SwingSpec().with_y0(-1.0).with_tf(3.0)
    closed = plan_swing(PAPER_LOES, spec, verify=False)
    monkeypatch.setattr(active_set, "FEASIBILITY", 0.0)
    refused = plan_swing(PAPER_LOES, spec, verify=False)
    assert closed.solver == "closed form" and refused.solver == "Clarabel"
    assert refused.cost == pytest.approx(closed.cost, rel=1e-7)


def test_default_solve_agrees_with_snopt_on_the_same_transcription_to_1e6th():
    spec = SwingSpec().with_y0(1.0)  # (1 m, 5 s): the load bound is active between knots
    qp = plan_swing(PAPER_LOES, spec, verify=False)
    nlp = plan_swing(PAPER_LOES, spec, solver="snopt", verify=False)
    assert nlp.solver == "SNOPT" and nlp.program_type == "NLP"
    assert qp.cost == pytest.approx(nlp.cost, rel=1e-6)


def test_free_tf_is_in_range_and_no_worse_than_any_fixed_tf_on_a_grid():
    spec = SwingSpec().with_tf(3.0, 7.0)
    spec.time_cost = 0.5
    free = plan_swing(PAPER_LOES, spec, verify=False)
    assert 3.0 <= free.tf <= 7.0
    for tf in np.linspace(3.0, 7.0, 9):
        fixed = plan_swing(PAPER_LOES, spec.with_tf(tf), verify=False)
        assert free.objective <= fixed.cost + spec.time_cost * tf + 1e-9


def test_setpoints_are_the_plan_at_50_hz(plans):
    plan = plans[(0.0, 5.0)]
    rows = np.loadtxt(plan.setpoints_csv().splitlines(), delimiter=",", skiprows=1)
    assert rows.shape == (251, 5)
    np.testing.assert_allclose(np.diff(rows[:, 0]), 0.02)
    np.testing.assert_allclose(
        rows[-1, 1:4], [1.2, 2.0, plan.input_trajectory.value(5.0)[0, 0]], atol=1e-6
    )
    np.testing.assert_allclose(rows[-1, 4], 0.6, atol=1e-3)


def test_a_saturated_input_costs_within_1e_4_of_the_exact_optimum():
    """(1 m, 2 s): the input rides |u| = 6 on three arcs and y_e touches −0.7 m. The exact
    optimum, 31.76440 m²/s³, is the transcription's limit on fine uniform meshes (401 and 449
    knots agree within 2e-6); the uniform 29-knot mesh alone costs 0.36 % more."""
    plan = plan_swing(PAPER_LOES, SwingSpec().with_y0(1.0).with_tf(2.0), verify=False)
    assert plan.cost == pytest.approx(31.76440, rel=1e-4)


def test_an_input_on_its_bound_is_found_when_the_rounds_of_cuts_come_back_to_it():
    """A swing (K = −1.88, ω_n = 5.19 rad/s, ζ = 0.09, 7.37 s) whose optimum rides u = 6 m/s²
    with y_Q, y_e and ẏ_e on their bounds, so that later rounds of cuts peak where earlier ones
    cut. Cut twice, the same row made the QP degenerate: Clarabel stopped short ("AlmostSolved",
    u = 5.99998, off the bound it is on), the corners went unseen and the uniform mesh stood,
    1.1 % above the optimum. The optimum, 20.096685 m²/s³: a QP of its own on 4000 and on 8000
    uniform first-order-hold steps, the LOES discretised exactly, bounds at every step (agreeing
    within 1e-7)."""
    loes = Loes(K=-1.8774939439661802, wn=5.18706065044514, zeta=0.09012602444372109)
    spec = dataclasses.replace(
        SwingSpec(),
        x0=[0.3244294766769076, 0.0, 0.0, 0.0],
        xf=[-1.105152552575083, 1.7253716043727643, 0.5339378053739755, 0.8078335763918536],
    ).with_tf(7.37)
    plan = plan_swing(loes, spec, verify=False)
    assert "AlmostSolved" not in plan.status
    assert plan.cost == pytest.approx(20.096685, rel=1e-4)


@pytest.mark.parametrize("model", ["loes", "pendulum"])
def test_a_bound_on_the_load_position_holds_between_knots_and_costs_what_it_binds(model):
    """y_P = y_Q + y_e ≥ load_min (a stop keeping its load off the wall): the plan without it
    swings the load 10 cm further back; with it, Drake's own simulation of the LOES (the
    pendulum's RK5 on Eq 7) keeps the load within 1e-4 m of the bound, the bound is met, and
    the cost rises."""
    spec = SwingSpec().with_y0(0.0).with_tf(5.0)
    free = plan_swing(PAPER_LOES, spec, model=model)
    _, X = (
        free.eq7_response if model == "pendulum" else (None, drake_simulation(PAPER_LOES, free)[1])
    )
    lowest = float(np.min(X[0] + X[2]))
    bounded = plan_swing(PAPER_LOES, dataclasses.replace(spec, load_min=lowest + 0.1), model=model)
    _, X = (
        bounded.eq7_response
        if model == "pendulum"
        else (None, drake_simulation(PAPER_LOES, bounded)[1])
    )
    assert np.min(X[0] + X[2]) >= lowest + 0.1 - 1e-4
    assert np.min(X[0] + X[2]) <= lowest + 0.1 + 1e-3
    assert bounded.cost > free.cost * (1 + 1e-3)
    assert bounded.max_bound_violation <= 1e-4


def test_a_load_bound_above_its_upper_bound_is_bad_input():
    with pytest.raises(InputError, match="load_min"):
        plan_swing(PAPER_LOES, dataclasses.replace(SwingSpec(), load_min=1.0, load_max=0.5))


def test_the_first_order_hold_cost_is_one_integral_as_a_sum_and_as_a_quadratic_form():
    from quadload_drake.planning.transcription import foh_square_form, foh_square_integral

    rng = np.random.default_rng(1)
    h, u = rng.uniform(0.05, 0.2, 9), rng.standard_normal(10)
    t = np.concatenate([[0.0], np.cumsum(h)])
    fine = np.linspace(0.0, t[-1], 400001)
    exact = scipy.integrate.trapezoid(np.interp(fine, t, u) ** 2, fine)
    assert foh_square_integral(h, u) == pytest.approx(exact, rel=1e-8)
    assert u @ foh_square_form(h) @ u == pytest.approx(foh_square_integral(h, u), rel=1e-12)


def test_drake_notes_are_muted_within_the_block_and_the_level_restored_after_an_error(caplog):
    drake_log = logging.getLogger("drake")
    with caplog.at_level(logging.INFO, logger="drake"):
        with pytest.raises(ValueError), drake_notes_muted():
            drake_log.info("a note")
            drake_log.warning("a warning")
            raise ValueError
        assert drake_log.level == logging.INFO
        drake_log.info("a note after")
    assert [r.getMessage() for r in caplog.records] == ["a warning", "a note after"]
