"""The shrinking-horizon re-solve of the swing-up (quadload_drake.planning.replan)."""

import numpy as np
import pytest
import scipy.integrate

from quadload_drake.common.errors import InputError
from quadload_drake.identification.loes import Loes
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.pendulum import Pendulum, from_loes_state, to_loes_state
from quadload_drake.planning.replan import SwingReplanner
from quadload_drake.planning.spec import SwingSpec

LOES = Loes(K=-1.0, wn=3.13, zeta=0.01)
SPEC = SwingSpec(x0=[0, 0, 0, 0], xf=[1.3, 3.0, 0.7, 0.0], tf_min=5, tf_max=5, cable_length=1.0)
L = 1.0
LAG = 0.05  # s: τ_a


@pytest.fixture(scope="module")
def pendulum_plan():
    return plan_swing(LOES, SPEC, model="pendulum")


@pytest.fixture(scope="module")
def loes_plan():
    return plan_swing(LOES, SPEC, model="loes")


def make(plan, model="pendulum", **kwargs):
    options = dict(x_min=SPEC.x_min, x_max=SPEC.x_max, u_max=8.0, model=model)
    options.update(kwargs)
    return SwingReplanner(plan, LOES, L, LAG, **options)


@pytest.fixture(scope="module")
def replanner(pendulum_plan):
    return make(pendulum_plan)


def simulate(replanner, xi, k, commands):
    """ξ(t_F) from ξ(s_k) = xi under ZOH commands c_k … c_{N−1}, independently of the module:
    the θ-form pendulum of pendulum.py (Pendulum.derivatives) plus the lag, by DOP853."""
    pendulum = Pendulum(L, LOES.wn, LOES.zeta, LOES.K)
    z = np.r_[from_loes_state(xi[:4], L), xi[4]]
    for i, c in zip(range(k, replanner.num_ticks), commands):

        def f(t, z, c=c):
            return np.r_[pendulum.derivatives(z[:4], z[4]), (c - z[4]) / LAG]

        z = scipy.integrate.solve_ivp(
            f, replanner.grid[i : i + 2], z, method="DOP853", rtol=1e-11, atol=1e-12
        ).y[:, -1]
    return np.r_[to_loes_state(z[:4], L), z[4]]


def test_in_place_resolve_equals_a_fresh_build(pendulum_plan, replanner):
    # the in-place program first solves other ticks from other states (its terminal rows, box
    # and cut pool then hold their numbers), then the one compared
    rng = np.random.default_rng(1)
    for k in (0, 30, 120, 90, 10):
        replanner.solve(k, replanner.nominal_state(k) + rng.normal(0, 0.01, 5))
    k, xi = 60, replanner.nominal_state(60) + np.array([0.01, -0.02, 0.03, 0.05, 0.3])
    again = replanner.solve(k, xi)
    fresh = make(pendulum_plan).solve(k, xi)
    assert again.success and fresh.success
    np.testing.assert_allclose(again.commands, fresh.commands, rtol=0, atol=1e-6)
    np.testing.assert_allclose(again.states, fresh.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(again.times, replanner.grid[k:])


@pytest.mark.parametrize("model", ["pendulum", "loes"])
def test_the_nominal_is_a_fixed_point_and_near_the_plan(pendulum_plan, loes_plan, replanner, model):
    # Nominal = the re-solve's own optimum from the plan's start (SCP from the plan), so the
    # re-solve from the nominal state returns the nominal commands: at tick 0 to the SCP's
    # convergence (1e-7 m/s²), at a later tick to Clarabel's accuracy (its gap tolerance 1e-8
    # gives ~1e-6 m/s² on commands of ~5 m/s²; 1e-5 leaves room).
    r = replanner if model == "pendulum" else make(loes_plan, model="loes")
    assert r.nominal_status.startswith("re-solved")
    at0 = r.solve(0, r.nominal_state(0))
    np.testing.assert_allclose(at0.commands, r.nominal_commands, atol=1e-6, rtol=0)
    for k in (77, 150):
        later = r.solve(k, r.nominal_state(k))
        assert later.success
        np.testing.assert_allclose(later.commands, r.nominal_commands[k:], atol=1e-5, rtol=0)
        np.testing.assert_allclose(later.states, r.nominal_states[k:], atol=1e-6, rtol=0)
    # The plan itself is not a solution here: its ÿ_r is FOH on 0.094 s knots with no lag and
    # ends at 5.1 m/s², which a lagged acceleration buys dearly. So the nominal stays near the
    # plan (measured: y_Q, y_e within 5 cm, 3 cm; commands within 0.3 m/s² before the last
    # second), departs near t_F, and comes nearer as the lag shrinks (τ_a = 0.01 s: 1 cm, 8 mm).
    dx = np.max(np.abs(r.nominal_states - r.plan_states), axis=0)
    assert dx[0] < 0.06 and dx[2] < 0.04
    early = r.grid[:-1] < r.tf - 1.0
    assert np.max(np.abs(r.nominal_commands - r.plan_commands)[early]) < 0.35
    if model == "loes":
        short = SwingReplanner(
            loes_plan, LOES, L, 0.01, x_min=SPEC.x_min, x_max=SPEC.x_max, u_max=8.0, model="loes"
        )
        dx_short = np.max(np.abs(short.nominal_states - short.plan_states), axis=0)
        assert dx_short[0] < 0.3 * dx[0] and dx_short[2] < 0.3 * dx[2]
    # a true trajectory of the model that ends at x_F
    end = r.predict(r.nominal_state(0), 0.0, r.tf, r.nominal_commands)
    np.testing.assert_allclose(end[:4], r.xf, atol=1e-6)


def test_resolved_commands_land_at_xf_from_a_perturbed_state(replanner):
    k = 50
    misses = []
    for dy in (0.05, 0.025):  # y_e off by 5 cm, then 2.5 cm, at tick 50
        xi = replanner.nominal_state(k) + np.array([0, 0, dy, 0, 0])
        result = replanner.solve(k, xi)
        assert result.success
        miss = np.max(np.abs(simulate(replanner, xi, k, result.commands)[:4] - replanner.xf))
        unchanged = np.max(
            np.abs(simulate(replanner, xi, k, replanner.nominal_commands[k:])[:4] - replanner.xf)
        )
        misses.append(miss)
        # measured 1.2e-3 (in ẏ_e) against 5.9e-2 with the nominal commands
        assert miss < 3e-3 and miss < unchanged / 20
    # the miss is the linearisation's second-order error: halving the offset quarters it
    assert 3.0 < misses[0] / misses[1] < 5.5
    # predict() is the same nonlinear model (RK4): it agrees with the independent simulation
    xi = replanner.nominal_state(k) + np.array([0, 0, 0.05, 0, 0])
    result = replanner.solve(k, xi)
    schedule = np.r_[np.zeros(k), result.commands]
    np.testing.assert_allclose(
        replanner.predict(xi, replanner.grid[k], replanner.tf, schedule),
        simulate(replanner, xi, k, result.commands),
        atol=1e-6,
    )


def test_load_row_is_the_pendulum_of_eq7(replanner, loes_plan):
    # a large swing (|y_e| up to 0.79 L) under a prescribed a(t), in y_e (the replanner's row)
    # and in θ (pendulum.py's Pendulum)
    def a(t):
        return 2.3 * np.sin(2.9 * t) * np.exp(-0.1 * t)  # near resonance: 52° at 4 s

    def f_ye(t, z):
        xi = np.array([0.0, 0.0, z[0], z[1], a(t)])
        return replanner.derivatives(xi, 0.0)[2:4]

    pendulum = Pendulum(L, LOES.wn, LOES.zeta, LOES.K)

    def f_theta(t, z):
        return pendulum.derivatives(np.r_[0.0, 0.0, z], a(t))[2:]

    t = np.linspace(0, 4, 81)
    ye = scipy.integrate.solve_ivp(
        f_ye, (0, 4), [0.0, 0.0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12
    ).y
    th = scipy.integrate.solve_ivp(
        f_theta, (0, 4), [0.0, 0.0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12
    ).y
    assert np.max(np.abs(ye[0])) > 0.7 * L
    np.testing.assert_allclose(ye, [L * np.sin(th[0]), L * np.cos(th[0]) * th[1]], atol=1e-7)
    # the "loes" row is Eq 9, and the lag row is (c − a)/τ_a
    linear = make(loes_plan, model="loes")
    xi = np.array([0.3, -1.0, 0.6, 0.8, 2.0])
    np.testing.assert_allclose(
        linear.derivatives(xi, 3.0)[:4], LOES.A @ xi[:4] + LOES.B[:, 0] * xi[4], atol=1e-12
    )
    assert linear.derivatives(xi, 3.0)[4] == pytest.approx((3.0 - 2.0) / LAG)


def test_infeasible_requests_report_and_bad_arguments_raise(pendulum_plan, replanner):
    last = replanner.num_ticks - 1
    far = replanner.nominal_state(last) + np.array([0.5, 0, 0, 0, 0])
    result = replanner.solve(last, far)  # one command cannot fix four terminal states
    assert not result.success and "Infeasible" in result.status
    assert result.commands.shape == (1,) and result.states.shape == (2, 5)
    tiny = make(pendulum_plan, u_max=0.01)  # constructs (the nominal falls back to the plan)
    assert not tiny.nominal_status.startswith("re-solved")
    result = tiny.solve(10, tiny.nominal_state(10))
    assert not result.success and "Infeasible" in result.status
    # the in-place program still solves a feasible request after those
    assert replanner.solve(20, replanner.nominal_state(20)).success
    bad_calls = [
        lambda: replanner.solve(-1, replanner.nominal_state(0)),
        lambda: replanner.solve(replanner.num_ticks, replanner.nominal_state(0)),
        lambda: replanner.solve(2.5, replanner.nominal_state(0)),
        lambda: replanner.solve(3, np.zeros(4)),
        lambda: replanner.solve(3, [0, 0, np.nan, 0, 0]),
        lambda: replanner.nominal_command(replanner.num_ticks),
        lambda: replanner.predict(np.zeros(5), 1.0, 0.5, [0.0] * 300),
        lambda: replanner.predict(np.zeros(5), 0.0, 1.0, [0.0] * 10),
        lambda: SwingReplanner(pendulum_plan, LOES, L, 0.0),
        lambda: SwingReplanner(pendulum_plan, LOES, L, -0.1),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, x_min=[0, 0, 0]),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, xf=[1, 2, 3]),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, period=0.0),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, lead_s=-0.01),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, model="quadratic"),
        lambda: SwingReplanner(pendulum_plan, LOES, L, LAG, solver="snopt"),
        lambda: SwingReplanner(pendulum_plan, LOES, 0.5, LAG),  # y_e = 0.7 m beyond L
    ]
    for call in bad_calls:
        with pytest.raises(InputError) as error:
            call()
        assert "\n" not in str(error.value)


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_bounds_hold_when_they_bind(pendulum_plan, replanner, solver):
    u_max = 0.85 * np.max(np.abs(replanner.nominal_commands))  # 4.8 m/s²: binds near t_F
    r = make(pendulum_plan, u_max=u_max, solver=solver)
    k = 100
    xi = r.nominal_state(k) + np.array([0.0, 0.03, -0.02, 0.05, 0.2])
    result = r.solve(k, xi)
    assert result.success, result.status
    assert np.max(np.abs(result.commands)) <= u_max + 1e-6
    assert np.max(np.abs(result.commands)) >= u_max - 1e-4  # it binds
    x = result.states[:, :4]
    assert np.all(x <= np.array(SPEC.x_max) + 1e-6) and np.all(x >= np.array(SPEC.x_min) - 1e-6)
    assert result.cuts > 0  # a state bound (y_Q ≤ 2 m, y_e ≤ 0.7 m) was active too


def test_a_prediction_that_carries_the_load_past_the_cable_is_no_state_to_solve_from(replanner):
    """Eq 7 ends at |y_e| = L: a prediction swung out past it is NaN (not a complex number, not a
    crash), and a re-solve from it is refused, which the tracker counts as a failed one."""
    xi = [0.0, 0.0, 0.99 * replanner.length, 2.0, 0.0]
    with np.errstate(invalid="ignore", divide="ignore"):
        beyond = replanner.predict(xi, replanner.lead, replanner.lead + 0.05, lambda t: 0.0)
    assert beyond.dtype == float and np.isnan(beyond[2])
    with pytest.raises(InputError):
        replanner.solve(0, beyond)


def test_the_closed_form_re_solve_is_the_convex_solvers_where_no_bound_is_active(
    pendulum_plan, monkeypatch
):
    """Without an active bound the re-solve is the equality-constrained QP, solved in closed
    form on the terminal rows' 4×4 system: the same commands as Clarabel's to 1e-9, and the
    solver is used again as soon as a bound breaks."""
    free = make(pendulum_plan, x_min=None, x_max=None, u_max=np.inf)
    rng = np.random.default_rng(3)
    cases = [
        (k, free.nominal_state(k) + rng.normal(0, 1, 5) * [2e-3, 5e-3, 2e-3, 5e-3, 5e-2])
        for k in range(0, free.num_ticks - 100, 17)
    ]  # (re-solved until 2 s before t_F,
    # as the replan tracker does: nearer t_F the commands are O(100) m/s² and Clarabel's own
    # tolerance shows, relative 4e-9)
    closed = [free.solve(k, xi) for k, xi in cases]
    monkeypatch.setattr(free, "_closed_form", lambda k, target: None)
    solver = [free.solve(k, xi) for k, xi in cases]
    for a, b in zip(closed, solver):
        assert a.success and b.success and "closed form" in a.status and "closed" not in b.status
        np.testing.assert_allclose(a.commands, b.commands, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9)
    bounded = make(pendulum_plan)  # the spec's bounds bind on this plan: Clarabel's rounds
    result = bounded.solve(0, bounded.nominal_state(0))
    assert result.success and "closed" not in result.status and result.cuts > 0
