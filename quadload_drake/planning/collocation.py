"""Swing-up planning with Drake's DirectCollocation (paper §III, Eq 21–22 with Eq 25–29).

On the LOES (Eq 9) with a fixed time step every collocation constraint is linear, so the default
path turns each into the exact linear equality it is (its Jacobian by AutoDiff) and solves the
resulting convex QP with Clarabel: the answer is the global optimum of the transcription, with
Clarabel's primal-dual certificate. SNOPT, IPOPT and NLopt solve the same transcription with
Drake's generic constraints, and the nonlinear pendulum of Eq 7 (``model="pendulum"``).

Two corrections make the numbers honest:

* the cost is the exact ∫u² dt of the first-order-hold input that is returned,
  Σ h/3 (u_k² + u_k u_{k+1} + u_{k+1}²), not Drake's trapezoid rule on knot values;
* bounds hold between knots too: after each solve the collocation trajectory (Drake's cubic
  Hermite interpolant, ``ReconstructStateTrajectory``) is sampled every ≤ 1 ms, and wherever a
  bound is exceeded a constraint on the interpolant at that instant of the interval is added
  (linear in the knot values on the LOES), then the program is solved again.
"""

import dataclasses
import logging
import math
import time
from typing import Callable, Optional

import numpy as np
import scipy.optimize
import scipy.sparse
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.planning import DirectCollocation
from pydrake.solvers import (ClarabelSolver, GetProgramType, IpoptSolver, NloptSolver,
                             OsqpSolver, SnoptSolver, SolverOptions)

from quadload_drake.errors import InputError
from quadload_drake.planning.pendulum import (from_loes_state, pendulum_for, simulate_pendulum,
                                              to_loes_state)
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.verify import GRID_STEP, bound_violation, simulate_loes

__all__ = ["plan_swing", "sweep_tf", "SwingPlan", "SOLVERS", "available_solvers", "MODELS"]

SOLVERS = {"clarabel": ClarabelSolver, "osqp": OsqpSolver,
           "snopt": SnoptSolver, "ipopt": IpoptSolver, "nlopt": NloptSolver}
CONVEX_SOLVERS = ("clarabel", "osqp")
MODELS = ("loes", "pendulum")

PHASE_STEP = 0.3    # rad: ω_n·h per knot interval; Hermite–Simpson then lands within ~2e-4 of x_F
CUT_TOLERANCE = 1e-6  # m, m/s, m/s²: bound excess of the trajectory that triggers a cut
NLP_ROUNDS = 4      # the same for an NLP solver: on Eq 7 the interpolant's peaks drift between
                    # rounds and the cuts need not settle (seen: 30 rounds, 160 s with SNOPT on a
                    # 47° swing, when the simulated violation was 6e-6 after the first few);
                    # the verification's simulated violation is what the plan reports
NEAR_ACTIVE = 1e-3  # m, m/s, m/s²: how close to a bound a local maximum is cut along with it
MAX_ROUNDS = 30     # solves per t_F (the first one and its refinements)
FREE_TF_GRID = 5    # t_F values tried before the bounded Brent search of a free t_F


def available_solvers():
    """Names (keys of SOLVERS) of the solvers this Drake build can run."""
    names = []
    for name, cls in SOLVERS.items():
        solver = cls()
        if solver.available() and solver.enabled():
            names.append(name)
    return names


def _solver(name):
    name = name.lower()
    available = available_solvers()
    if name not in available:
        raise InputError(f"unknown or unavailable solver '{name}' "
                         f"(available: {', '.join(available)})")
    options = SolverOptions()
    if name == "clarabel":  # a small, well-scaled QP: refinement and equilibration only cost time;
        fast = SolverOptions()  # on a failure the round is solved again with Clarabel's defaults
        fast.SetOption(ClarabelSolver.id(), "iterative_refinement_enable", False)
        fast.SetOption(ClarabelSolver.id(), "equilibrate_enable", False)
        return SOLVERS[name](), [fast, options]
    if name == "osqp":  # OSQP's defaults (1e-3) are far looser than the accuracy asked here
        for key, value in (("eps_abs", 1e-9), ("eps_rel", 1e-9), ("max_iter", 100000)):
            options.SetOption(OsqpSolver.id(), key, value)
    if name == "ipopt":
        options.SetOption(IpoptSolver.id(), "print_level", 0)
    return SOLVERS[name](), [options]


@dataclasses.dataclass
class _Model:
    """What the transcription needs of a model: its system, ẋ = f(x, u), the map to LOES
    coordinates (y_Q, ẏ_Q, y_e, ẏ_e) and back, and [A B] if f is linear (else None)."""
    name: str
    system: object
    derivatives: Callable
    to_loes: Callable
    from_loes: Callable
    AB: Optional[np.ndarray]
    length: float


def _make_model(loes, model, length):
    if model == "loes":
        A, b = loes.A, loes.B[:, 0]
        return _Model("loes", loes.linear_system(),
                      lambda x, u: A @ x + np.multiply.outer(b, u),
                      lambda x: x, lambda x: x, np.hstack([A, loes.B]), length)
    system = pendulum_for(loes, length)
    L = system.length
    return _Model("pendulum", system, system.derivatives,
                  lambda x: to_loes_state(x, L), lambda x: from_loes_state(x, L), None, L)


def _hermite_basis(s):
    """Cubic Hermite weights of (x_k, h·ẋ_k, x_{k+1}, h·ẋ_{k+1}) at s = τ/h (rows: s)."""
    s = np.atleast_1d(s)
    return np.column_stack([2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s,
                            -2 * s**3 + 3 * s**2, s**3 - s**2])


class _Transcription:
    """DirectCollocation of Eq 21–22 for one model, spec and knot count; t_F set by set_tf.

    A bound is a "cut" (k, s, i): component i of (y_Q, ẏ_Q, y_e, ẏ_e, u) at t_k + s·h on the
    collocation trajectory (cubic Hermite state, first-order-hold input). With a convex solver
    every bound, at knots too, is added lazily where the previous solution broke it (an active
    set: the final program's optimum is feasible for all of them, hence optimal for all); NLP
    solvers also get the knot bounds as bounding boxes from the start.
    """

    def __init__(self, model, spec, knots, convex):
        self.model, self.spec, self.knots, self.convex = model, spec, knots, convex
        if convex and model.AB is None:
            raise InputError("a convex solver needs the LOES model; the pendulum is nonlinear")
        system = model.system
        h = spec.tf_min / (knots - 1)
        self.dc = DirectCollocation(system, system.CreateDefaultContext(), knots, h, h)
        prog = self.prog = self.dc.prog()
        self._h_box = prog.bounding_box_constraints()[0]  # DirectCollocation's h_min ≤ h ≤ h_max
        self.X = np.column_stack([self.dc.state(k) for k in range(knots)])
        self.U = np.array([self.dc.input(k)[0] for k in range(knots)])
        self._xu = np.concatenate([self.X.T.ravel(), self.U])  # x_0, x_1, ..., u_0, u_1, ...
        x0, xf = model.from_loes(np.array(spec.x0)), model.from_loes(np.array(spec.xf))
        prog.AddBoundingBoxConstraint(x0, x0, self.dc.initial_state())
        prog.AddBoundingBoxConstraint(xf, xf, self.dc.final_state())
        self.lo = np.r_[spec.x_min, spec.u_min]
        self.hi = np.r_[spec.x_max, spec.u_max]
        if not convex:
            lo, hi = self._knot_box()
            prog.AddBoundingBoxConstraint(np.repeat(lo[:, None], knots, 1),
                                          np.repeat(hi[:, None], knots, 1), self.X)
            prog.AddBoundingBoxConstraint(np.full(knots, spec.u_min), np.full(knots, spec.u_max),
                                          self.U)
        self._cost = prog.AddQuadraticCost(np.eye(knots), np.zeros(knots), self.U, is_convex=True)
        self._collocation = list(prog.generic_constraints())
        if convex:
            column = {v.get_id(): j for j, v in enumerate(self._xu)}
            self._collocation_columns = np.array(  # variables (h_k, x_k, x_{k+1}, u_k, u_{k+1})
                [[column[v.get_id()] for v in b.variables()[1:]] for b in self._collocation])
            # every interval's constraint is the same function of (h, x_k, x_k+1, u_k, u_k+1)
            self._evaluator = self._collocation[0].evaluator()
            for binding in self._collocation:
                prog.RemoveConstraint(binding)
        self._dynamics = None
        self.cuts = []
        self._cut_bindings = []
        self.h = None

    def _knot_box(self):
        """Bounds of the state at the knots: the spec's, as far as the model's state says them."""
        lo, hi = np.array(self.spec.x_min, float), np.array(self.spec.x_max, float)
        if self.model.AB is not None:
            return lo, hi
        L = self.model.length
        theta = np.arcsin(np.clip([lo[2] / L, hi[2] / L], -1, 1))  # y_e = L sin θ
        return (np.array([lo[0], lo[1], theta[0], -np.inf]),
                np.array([hi[0], hi[1], theta[1], np.inf]))

    def set_tf(self, tf):
        """Fix t_F: the time step, the exact FOH cost, the linear collocation rows, the cuts."""
        n = self.knots
        h = self.h = tf / (n - 1)
        self._h_box.evaluator().set_bounds(np.full(n - 1, h), np.full(n - 1, h))
        H = (np.diag(np.r_[1, np.full(n - 2, 2), 1] * h / 3)
             + np.diag(np.full(n - 1, h / 6), 1) + np.diag(np.full(n - 1, h / 6), -1))
        self._cost.evaluator().UpdateCoefficients(2 * H, np.zeros(n))  # ∫u² = uᵀHu
        if self.convex:
            self._set_linear_dynamics(h)
        cuts, self.cuts = self.cuts, []
        for binding in self._cut_bindings:
            self.prog.RemoveConstraint(binding)
        self._cut_bindings = []
        self.add_cuts(cuts)

    def _set_linear_dynamics(self, h):
        """The DirectCollocationConstraints as the exact linear equalities they are at fixed h."""
        y = self._evaluator.Eval(InitializeAutoDiff(np.r_[h, np.zeros(10)]))
        J, c = ExtractGradient(y)[:, 1:], ExtractValue(y).ravel()  # linear: exact everywhere
        m = len(self._collocation)
        rows = np.repeat(np.arange(4 * m).reshape(m, 4), 10, axis=1)
        cols = np.repeat(self._collocation_columns, 4, axis=0).reshape(m, 4, 10)
        A = scipy.sparse.csc_matrix((np.tile(J, (m, 1)).ravel(), (rows.ravel(), cols.ravel())),
                                    shape=(4 * m, len(self._xu)))
        if self._dynamics is None:
            self._dynamics = self.prog.AddLinearEqualityConstraint(A, -np.tile(c, m), self._xu)
        else:
            self._dynamics.evaluator().UpdateCoefficients(A, -np.tile(c, m))

    def _columns(self, k):
        """Columns in the (x, u) ordering of (x_k, u_k, x_{k+1}, u_{k+1})."""
        n = 4 * self.knots
        return np.r_[4 * k:4 * k + 4, n + k, 4 * k + 4:4 * k + 8, n + k + 1]

    def interpolant(self, Xk, Uk, s):
        """(y_Q, ẏ_Q, y_e, ẏ_e, u) of the collocation trajectory at fractions s of each interval.

        Xk (4 × N) and Uk (N) are knot values; returns (5, N−1, len(s)).
        """
        F = self.h * self.model.derivatives(Xk, Uk)
        P = np.stack([Xk[:, :-1], F[:, :-1], Xk[:, 1:], F[:, 1:]], axis=-1)  # (4, N−1, 4)
        states = P @ _hermite_basis(s).T
        states = self.model.to_loes(states.reshape(4, -1)).reshape(states.shape)
        u = Uk[:-1, None] * (1 - s) + Uk[1:, None] * s
        return np.concatenate([states, u[None]])

    def _cut_value(self, z, s, i):
        """Cut (·, s, i) from z = (x_k, u_k, x_{k+1}, u_{k+1}), float or AutoDiffXd."""
        if i == 4:
            return np.array([(1 - s) * z[4] + s * z[9]])
        w = _hermite_basis(s)[0]
        x = (w[0] * z[0:4] + w[1] * self.h * self.model.derivatives(z[0:4], z[4])
             + w[2] * z[5:9] + w[3] * self.h * self.model.derivatives(z[5:9], z[9]))
        return self.model.to_loes(x)[i:i + 1]

    def _cut_rows(self, cuts):
        """Rows over (x_k, u_k, x_{k+1}, u_{k+1}) of linear-model cuts (Hermite weights × [A B])."""
        k, s, i = (np.array(v) for v in zip(*cuts))
        w = _hermite_basis(s)
        eye = np.eye(5)[i]                          # (c, 5) picks the component
        ab = np.vstack([self.model.AB, np.zeros((1, 5))])[i] * self.h  # (c, 5): h·ẋ_i
        state = np.hstack([w[:, :1] * eye + w[:, 1:2] * ab, w[:, 2:3] * eye + w[:, 3:4] * ab])
        foh = np.hstack([(1 - s)[:, None] * eye, s[:, None] * eye])
        return np.where((i == 4)[:, None], foh, state)

    def add_cuts(self, cuts):
        """Bound the trajectory at each cut: a linear row each on the LOES, else a constraint."""
        if not cuts:
            return
        self.cuts += cuts
        if self.model.AB is not None:
            rows = self._cut_rows(cuts)
            cols = np.array([self._columns(k) for k, _, _ in cuts])
            A = scipy.sparse.csc_matrix(
                (rows.ravel(), (np.repeat(np.arange(len(cuts)), 10), cols.ravel())),
                shape=(len(cuts), len(self._xu)))
            i_s = [i for _, _, i in cuts]
            self._cut_bindings.append(
                self.prog.AddLinearConstraint(A, self.lo[i_s], self.hi[i_s], self._xu))
            return
        for k, s, i in cuts:
            self._cut_bindings.append(self.prog.AddConstraint(
                lambda z, s=s, i=i: self._cut_value(z, s, i), self.lo[i:i + 1],
                self.hi[i:i + 1], self._xu[self._columns(k)],
                description=f"bound_{i}_interval_{k}"))

    def new_cuts(self, result):
        """Cuts for the trajectory of ``result`` sampled every ≤ 1 ms: none if no bound is broken
        by more than CUT_TOLERANCE, else every local maximum of the excess over a bound that
        comes within NEAR_ACTIVE of it (so that one round usually settles a bound arc)."""
        Xk, Uk = result.GetSolution(self.X), result.GetSolution(self.U)
        m = max(1, math.ceil(self.h / GRID_STEP))
        values = self.interpolant(Xk, Uk, np.arange(m + 1) / m)[..., :-1]  # (5, N−1, m)
        values = np.concatenate([values.reshape(5, -1), Xk[:, -1:].tolist() + [[Uk[-1]]]], 1)
        excess = np.maximum(values - self.hi[:, None], self.lo[:, None] - values)
        if excess.max() <= CUT_TOLERANCE:
            return []
        padded = np.pad(excess, ((0, 0), (1, 1)), constant_values=-np.inf)
        peak = ((excess >= padded[:, :-2]) & (excess > padded[:, 2:])
                & (excess > -NEAR_ACTIVE))
        i_s, j_s = np.nonzero(peak)
        k_s = np.minimum(j_s // m, self.knots - 2)
        return [(int(k), float(j / m - k), int(i)) for i, j, k in zip(i_s, j_s, k_s)]

    def solve(self, solver, options, guess=None):
        """Solve, add cuts where bounds break, solve again until none do; (result, solve time).

        ``options``: solver options to try in turn while a round fails.
        """
        solve_time = 0.0
        for _ in range(MAX_ROUNDS if self.convex else NLP_ROUNDS):
            start = time.perf_counter()
            for option in options:
                result = solver.Solve(self.prog, guess, option)
                if result.is_success():
                    break
            solve_time += time.perf_counter() - start
            if not result.is_success():
                break
            cuts = self.new_cuts(result)
            if not cuts:
                break
            self.add_cuts(cuts)
            guess = result.GetSolution()
        return result, solve_time


def _status(result):
    """The solver's own word on the result (Clarabel/OSQP status, SNOPT info) and Drake's."""
    details = result.get_solver_details()
    own = getattr(details, "status", getattr(details, "info", None))
    text = result.get_solution_result().name.lstrip("k")
    if isinstance(own, (int, np.integer)):
        own = f"{type(details).__name__.replace('SolverDetails', '')} code {own}"
    elif own is not None and not isinstance(own, str):
        own = str(own)
    return f"{text} ({own})" if own else text


@dataclasses.dataclass
class SwingPlan:
    """A planned swing-up: Drake trajectories, the true cost and checks against physics.

    ``state_trajectory`` is in the model's state ((y_Q, ẏ_Q, y_e, ẏ_e) for the LOES,
    (y_Q, ẏ_Q, θ, θ̇) for the pendulum); ``input_trajectory`` is ÿ_Q, first-order hold.
    ``terminal_error`` (x(t_F) − x_F, LOES coordinates) and ``max_bound_violation`` come from
    simulating the planning model on a 1 ms grid (the LOES exactly, Eq 7 by RK5);
    ``pendulum_miss`` is x(t_F) − x_F for the same input through Eq 7.
    """
    loes: object
    spec: SwingSpec
    model: str
    tf: float
    knots: int
    solver: str
    status: str
    program_type: str
    cost: float
    objective: float
    solve_time_s: float
    build_time_s: float
    state_trajectory: object
    input_trajectory: object
    pendulum_length: float
    cuts: int
    tf_sweep: list
    terminal_error: np.ndarray = None
    max_bound_violation: float = None
    pendulum_miss: np.ndarray = None

    def loes_state(self, t):
        """(y_Q, ẏ_Q, y_e, ẏ_e) rows at times t (clamped to [0, t_F]), whatever the model."""
        return self._loes_state(t)[1]

    def _loes_state(self, t):
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.tf)
        x = self.state_trajectory.vector_values(t)
        if self.model == "pendulum":
            x = to_loes_state(x, self.pendulum_length)
        return t, x

    def reference(self, t):
        """(y_r, ẏ_r, ÿ_r) at t (clamped to [0, t_F]): the quadrotor setpoints of Eq 18."""
        t, x = self._loes_state(t)
        return x[0], x[1], self.input_trajectory.vector_values(t)[0]

    def y_e_pred(self, t):
        """The load offset y_e = y_P − y_Q the plan predicts at t (clamped to [0, t_F])."""
        return self._loes_state(t)[1][2]

    def setpoints(self, rate_hz=50.0):
        """Rows (t, y_r, yd_r, ydd_r, y_e_pred) every 1/rate_hz s from 0 to t_F."""
        n = int(math.floor(self.tf * rate_hz + 1e-9))
        t = np.arange(n + 1) / rate_hz
        if t[-1] < self.tf - 1e-9:
            t = np.append(t, self.tf)
        return np.column_stack([t, *self.reference(t), self.y_e_pred(t)])

    def setpoints_csv(self, rate_hz=50.0) -> str:
        """The 50 Hz setpoint stream a lab sends its controller, as CSV."""
        lines = ["t,y_r,yd_r,ydd_r,y_e_pred"]
        lines += [",".join(f"{v:.9g}" for v in row) for row in self.setpoints(rate_hz)]
        return "\n".join(lines) + "\n"

    def summary(self) -> dict:
        """JSON-ready numbers of the plan."""
        def floats(v):
            return None if v is None else [float(a) for a in v]
        return {
            "success": True, "model": self.model, "solver": self.solver, "status": self.status,
            "program_type": self.program_type, "y0": float(self.spec.x0[0]), "tf": self.tf,
            "knots": self.knots, "cost": self.cost, "objective": self.objective,
            "solve_time_s": self.solve_time_s, "build_time_s": self.build_time_s,
            "refinement_cuts": self.cuts,
            "terminal_error": None if self.terminal_error is None
            else float(np.max(np.abs(self.terminal_error))),
            "terminal_error_vector": floats(self.terminal_error),
            "max_bound_violation": self.max_bound_violation,
            "pendulum_length": self.pendulum_length,
            "pendulum_miss": floats(self.pendulum_miss),
            "tf_sweep": [[float(t), float(j)] for t, j in self.tf_sweep],
        }


def _knots(loes, tf):
    return max(11, math.ceil(tf * loes.wn / PHASE_STEP) + 1)


def _infeasible(spec, tf, solver_name, result):
    return InputError(
        f"infeasible: no swing from x0={list(spec.x0)} to x_F={list(spec.xf)} in t_F={tf:g} s "
        f"within the bounds (|u| in [{spec.u_min:g}, {spec.u_max:g}]); "
        f"{solver_name} reports {_status(result)}")


def sweep_tf(loes, spec, tfs, solver="clarabel", knots=None):
    """Optimal ∫u² (inf where infeasible) on the LOES at each t_F of ``tfs`` (one transcription)."""
    spec.validate()
    solver = solver.lower()
    solver_obj, options = _solver(solver)
    model = _make_model(loes, "loes", spec.cable_length)
    trans = _Transcription(model, spec.with_tf(min(tfs)), knots or _knots(loes, max(tfs)),
                           solver in CONVEX_SOLVERS)
    costs = []
    for tf in tfs:
        trans.set_tf(tf)
        result, _ = trans.solve(solver_obj, options)
        costs.append(result.get_optimal_cost() if result.is_success() else math.inf)
    return np.array(costs)


def plan_swing(loes, spec: SwingSpec, model="loes", solver=None, knots=None, verify=True
               ) -> SwingPlan:
    """Plan the minimum-∫ÿ_Q² swing-up (Eq 21–22) from x0 to x_F (Eq 25–29) on ``loes``.

    model: "loes" (Eq 9) or "pendulum" (Eq 7, warm-started from the LOES plan);
    solver: default "clarabel" for the LOES, "snopt" for the pendulum; any of SOLVERS;
    knots: default one per 0.3 rad of ω_n t (the LOES's swing phase);
    verify: simulate the result (terminal error, bound violation, Eq 7 miss).
    A free t_F (spec.tf_min < spec.tf_max) minimises ∫u² + time_cost·t_F by a grid then a
    bounded Brent search over t_F, each a fixed-t_F program. Infeasible: :class:`InputError`.
    """
    spec.validate()
    drake_log = logging.getLogger("drake")  # solver notes (e.g. "Clarabel returns ...") are
    level = drake_log.level                 # reported in the plan or the error instead
    drake_log.setLevel(logging.WARNING)
    try:
        return _plan(loes, spec, model, solver, knots, verify)
    finally:
        drake_log.setLevel(level)


def _plan(loes, spec, model, solver, knots, verify):
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' (known: {', '.join(MODELS)})")
    solver = (solver or ("clarabel" if model == "loes" else "snopt")).lower()
    solver_obj, options = _solver(solver)
    if model == "pendulum" and solver in CONVEX_SOLVERS:
        raise InputError(f"the pendulum model is nonlinear: choose an NLP solver "
                         f"(snopt, ipopt, nlopt), not {solver}")
    if model == "pendulum" and spec.free_tf:
        raise InputError("a free t_F is searched on the LOES; give the pendulum model one t_F")
    knots = knots or _knots(loes, spec.tf_max)
    build_start = time.perf_counter()
    warm = None
    if model == "pendulum":
        warm = plan_swing(loes, spec, knots=knots, verify=False)
        pendulum = _make_model(loes, "pendulum", spec.cable_length)
        x_loes = warm.state_trajectory.vector_values(np.linspace(0, spec.tf_min, knots))
        x_loes[2] = np.clip(x_loes[2], -0.99 * pendulum.length, 0.99 * pendulum.length)
        guess_x, guess_u = pendulum.from_loes(x_loes), warm.input_trajectory.vector_values(
            np.linspace(0, spec.tf_min, knots))[0]
    trans = _Transcription(_make_model(loes, model, spec.cable_length), spec, knots,
                           solver in CONVEX_SOLVERS)
    solve_time, sweep = 0.0, []
    build_time = time.perf_counter() - build_start

    def evaluate(tf):
        nonlocal solve_time, build_time
        start = time.perf_counter()
        trans.set_tf(tf)
        if warm is not None:
            guess = np.zeros(trans.prog.num_vars())
            guess[trans.prog.FindDecisionVariableIndices(trans._xu)] = np.r_[guess_x.T.ravel(),
                                                                              guess_u]
            guess[trans.prog.FindDecisionVariableIndices(trans._h_box.variables())] = trans.h
        else:
            guess = None
        result, t_solve = trans.solve(solver_obj, options, guess)
        solve_time += t_solve
        build_time += time.perf_counter() - start - t_solve
        value = (result.get_optimal_cost() + spec.time_cost * tf if result.is_success()
                 else math.inf)
        sweep.append((tf, value))
        return value, result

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
            found = scipy.optimize.minimize_scalar(lambda tf: evaluate(tf)[0], bounds=(lo, hi),
                                                   method="bounded", options={"xatol": 5e-3})
            if found.fun < best_value:
                best_value, best = evaluate(found.x)
                best_tf = found.x
        # the program holds the last t_F evaluated; rebuild the winner's for its trajectories
        if trans.h != best_tf / (knots - 1):
            best_value, best = evaluate(best_tf)
    if not best.is_success():
        raise _infeasible(spec, best_tf, solver_obj.solver_id().name(), best)
    u = trans.dc.ReconstructInputTrajectory(best)
    Uk = best.GetSolution(trans.U)
    h = best_tf / (knots - 1)
    cost = float(h / 3 * np.sum(Uk[:-1] ** 2 + Uk[:-1] * Uk[1:] + Uk[1:] ** 2))
    plan = SwingPlan(
        loes=loes, spec=spec.with_tf(best_tf), model=model, tf=float(best_tf), knots=knots,
        solver=best.get_solver_id().name(), status=_status(best),
        program_type=GetProgramType(trans.prog).name.lstrip("k"), cost=cost,
        objective=cost + spec.time_cost * best_tf, solve_time_s=solve_time,
        build_time_s=build_time, state_trajectory=trans.dc.ReconstructStateTrajectory(best),
        input_trajectory=u, pendulum_length=trans.model.length if model == "pendulum"
        else (spec.cable_length or loes.pendulum_length),
        cuts=len(trans.cuts), tf_sweep=sweep)
    if verify:
        _verify(plan)
    return plan


def _verify(plan):
    """Fill the plan's checks: its model simulated on a 1 ms grid, and the Eq 7 miss."""
    spec, u = plan.spec, plan.input_trajectory
    knot_times = np.array(u.get_segment_times())
    Uk = u.vector_values(knot_times)[0]
    xf = np.array(spec.xf)
    try:
        t_p, X_p = simulate_pendulum(plan.loes, u, spec.x0, plan.pendulum_length)
        plan.pendulum_miss = X_p[:, -1] - xf
    except InputError:  # x0 beyond the cable: the pendulum cannot start there
        X_p = None
    if plan.model == "loes":
        t, X = simulate_loes(plan.loes, knot_times, Uk, spec.x0)
    else:
        t, X = t_p, X_p
    plan.terminal_error = X[:, -1] - xf
    plan.max_bound_violation = bound_violation(X, u.vector_values(t), spec)
