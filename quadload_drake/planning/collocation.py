"""Swing-up planning with Drake's DirectCollocation (paper §III, Eq 21–22 with Eq 25–29).

On the LOES (Eq 9) with fixed time steps every collocation constraint is linear, so the default
path writes each as the exact linear equality it is and solves the resulting convex QP with
Clarabel: the answer is the global optimum of the transcription, with Clarabel's primal-dual
certificate. On the nonlinear pendulum of Eq 7 (``model="pendulum"``) the default is sequential
convex programming on the same transcription: Drake's collocation defects linearised about the
iterate, one Clarabel QP per iteration in a trust region, started from the LOES plan. SNOPT,
IPOPT and NLopt solve the same transcription with Drake's generic constraints, as a check. The
transcription (Drake's DirectCollocation) is built once per model, LOES, cable and knot count;
a plan only writes its numbers into it.

Two corrections make the numbers honest:

* the cost is the exact ∫u² dt of the first-order-hold input that is returned,
  Σ h/3 (u_k² + u_k u_{k+1} + u_{k+1}²), not Drake's trapezoid rule on knot values;
* bounds hold between knots too: after each solve the collocation trajectory (Drake's cubic
  Hermite interpolant, as ``ReconstructStateTrajectory`` gives it) is sampled every ≤ 1 ms, and
  wherever a bound is exceeded a constraint on the interpolant at that instant of the interval
  is added (linear in the knot values on the LOES), then the program is solved again.

A plan whose input meets and leaves its bound is planned again on a finer mesh about the
corners of the input (``_refined_steps``): a first-order hold can only turn at a knot.
"""

import dataclasses
import functools
import logging
import math
import time
from typing import Callable, Optional

import numpy as np
import scipy.optimize
import scipy.sparse
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.planning import DirectCollocation
from pydrake.trajectories import PiecewisePolynomial
from pydrake.solvers import (ClarabelSolver, GetProgramType, IpoptSolver, NloptSolver,
                             OsqpSolver, SnoptSolver, SolutionResult, SolverOptions)

from quadload_drake.errors import Infeasible, InputError
from quadload_drake.planning.pendulum import (from_loes_state, pendulum_for, simulate_pendulum,
                                              to_loes_state)
from quadload_drake.planning.setpoints import COLUMNS as SETPOINT_COLUMNS
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.verify import GRID_STEP, bound_violation, simulate_loes
from quadload_drake.tables import table_csv
from quadload_drake.world import PLANNING_MODELS

__all__ = ["plan_swing", "sweep_tf", "SwingPlan", "SOLVERS", "available_solvers", "MODELS",
           "foh_square_integral", "foh_square_form"]

SOLVERS = {"clarabel": ClarabelSolver, "osqp": OsqpSolver,
           "snopt": SnoptSolver, "ipopt": IpoptSolver, "nlopt": NloptSolver}
CONVEX_SOLVERS = ("clarabel", "osqp")
MODELS = PLANNING_MODELS

PHASE_STEP = 0.3    # rad: ω_n·h per knot interval; Hermite–Simpson then lands within ~2e-4 of x_F
CUT_TOLERANCE = 1e-6  # m, m/s, m/s²: bound excess of the trajectory that triggers a cut
NLP_ROUNDS = 4      # the same on Eq 7 (NLP or SCP): there the interpolant's peaks drift between
                    # rounds and the cuts need not settle (seen: 30 rounds, 160 s with SNOPT on a
                    # 47° swing, when the simulated violation was 6e-6 after the first few);
                    # the verification's simulated violation is what the plan reports
NEAR_ACTIVE = 1e-3  # m, m/s, m/s²: how close to a bound a local maximum is cut along with it
MAX_ROUNDS = 30     # solves per t_F (the first one and its refinements)
FREE_TF_GRID = 5    # t_F values tried before the bounded Brent search of a free t_F
KINK_TOLERANCE = 1e-6  # m/s² (m, m/s): an input (a state) this close to its bound is on it
MESH_SPLIT = 4      # a saturated input's mesh: the intervals about its corners split in four
CACHE_SIZE = 16     # transcriptions kept (one per model, LOES, cable, knot count and program)
# Sequential convex programming on Eq 7 (the pendulum with a convex solver):
SCP_PENALTY = 100.0     # μ of the ℓ1 merit ∫u² + μ‖defects‖₁ (above any collocation multiplier)
SCP_RADIUS = 0.5        # initial trust region on every knot value (m, m/s, rad, rad/s, m/s²)
SCP_RADIUS_MIN, SCP_RADIUS_MAX = 1e-8, 4.0
SCP_ACCEPT = 0.1        # a step is kept if the true merit falls by ≥ 10 % of the predicted fall,
SCP_MEMORY = 4          # from the largest of the last merits kept (non-monotone: curved defects
                        # and cuts otherwise reject the full steps near the optimum)
SCP_TOL = 1e-5          # converged: the predicted fall of the merit, relative, and
SCP_DEFECT_TOL = 1e-6   # the largest collocation defect (rad/s, rad/s², as Drake's)
SCP_ITERATIONS = 60
SCP_CUT_SLACK = 64      # cuts whose linearisation may be broken, at the merit's price
# The bounded components of the trajectory from (y_Q, ẏ_Q, y_e, ẏ_e, u): those five and the
# load's position y_P = y_Q + y_e (SwingSpec.load_range).
COMPONENTS = np.vstack([np.eye(5), [1.0, 0.0, 1.0, 0.0, 0.0]])
INPUT = 4  # the component that is u
_INFEASIBLE = (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)


@functools.cache
def available_solvers():
    """Names (keys of SOLVERS) of the solvers this Drake build can run (a tuple)."""
    names = []
    for name, cls in SOLVERS.items():
        solver = cls()
        if solver.available() and solver.enabled():
            names.append(name)
    return tuple(names)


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
    """What the transcription needs of a model: its system, ẋ = f(x, u) and ∂f/∂(x, u) on
    columns, the map to LOES coordinates (y_Q, ẏ_Q, y_e, ẏ_e) and back, and [A B] if f is
    linear (else None)."""
    name: str
    system: object
    derivatives: Callable
    jacobian: Callable
    to_loes: Callable
    from_loes: Callable
    AB: Optional[np.ndarray]
    length: float


def _make_model(loes, model, length):
    if model == "loes":
        A, b = loes.A, loes.B[:, 0]
        return _Model("loes", loes.linear_system(),
                      lambda x, u: A @ x + np.multiply.outer(b, u),
                      lambda x, u: np.broadcast_to(np.hstack([A, loes.B]), (np.size(u), 4, 5)),
                      lambda x: x, lambda x: x, np.hstack([A, loes.B]), length)
    system = pendulum_for(loes, length)
    L = system.length
    return _Model("pendulum", system, system.derivatives, system.jacobian,
                  lambda x: to_loes_state(x, L), lambda x: from_loes_state(x, L), None, L)


def _hermite_basis(s):
    """Cubic Hermite weights of (x_k, h·ẋ_k, x_{k+1}, h·ẋ_{k+1}) at s = τ/h (rows: s)."""
    s = np.atleast_1d(s)
    return np.column_stack([2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s,
                            -2 * s**3 + 3 * s**2, s**3 - s**2])


def _hermite_simpson(model, h, Xk, Uk, jacobian=False):
    """Drake's DirectCollocationConstraint of every interval at once: the defect
    −1.5 (x_k − x_{k+1})/h − (ẋ_k + ẋ_{k+1})/4 − f(x_c, u_c) at the Hermite–Simpson midpoint
    x_c = (x_k + x_{k+1})/2 + h (ẋ_k − ẋ_{k+1})/8, u_c = (u_k + u_{k+1})/2, as a (4, N−1) array;
    with ``jacobian`` also ∂/∂(x_k, u_k, x_{k+1}, u_{k+1}), (N−1, 4, 10), from the model's ∂f."""
    F = model.derivatives(Xk, Uk)
    x0, x1, f0, f1 = Xk[:, :-1], Xk[:, 1:], F[:, :-1], F[:, 1:]
    xc, uc = 0.5 * (x0 + x1) + h / 8 * (f0 - f1), 0.5 * (Uk[:-1] + Uk[1:])
    d = -1.5 * (x0 - x1) / h - 0.25 * (f0 + f1) - model.derivatives(xc, uc)
    if not jacobian:
        return d
    G = model.jacobian(Xk, Uk)
    Gc = model.jacobian(xc, uc)
    E, hh = np.eye(4, 5), h[:, None, None]
    du_c = np.r_[0.0, 0.0, 0.0, 0.0, 0.5]
    ends = []
    for G_end, sign in ((G[:-1], -1.0), (G[1:], 1.0)):
        dxc = 0.5 * E - sign * hh / 8 * G_end
        ends.append(sign * 1.5 / hh * E - 0.25 * G_end - Gc[:, :, :4] @ dxc
                    - Gc[:, :, 4:] * du_c)
    return d, np.concatenate(ends, axis=2)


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
    return np.concatenate([np.full(MESH_SPLIT, h / MESH_SPLIT) if j in near else [h]
                           for j in range(n)])


def _time_step_bounds(dc, knots):
    """The binding of DirectCollocation's own h_min ≤ h_k ≤ h_max, found by its variables (the
    time steps), not by its place among the program's bounding boxes."""
    steps = {dc.time_step(k)[0].get_id() for k in range(knots - 1)}
    found = [b for b in dc.prog().bounding_box_constraints()
             if {v.get_id() for v in b.variables()} == steps]
    if len(found) != 1:
        raise RuntimeError(f"DirectCollocation has {len(found)} bounds on its time steps, not one")
    return found[0]


def foh_square_integral(h, u):
    """The exact ∫u² dt of the first-order hold through knot values ``u`` with steps ``h``:
    Σ h_k/3 (u_k² + u_k u_{k+1} + u_{k+1}²)."""
    u = np.asarray(u)
    return float(np.sum(h / 3 * (u[:-1] ** 2 + u[:-1] * u[1:] + u[1:] ** 2)))


def foh_square_form(h):
    """The same integral as a quadratic form: the matrix H with ∫u² dt = uᵀ H u."""
    h = np.asarray(h, float)
    return np.diag(np.r_[h, 0.0] + np.r_[0.0, h]) / 3 + np.diag(h / 6, 1) + np.diag(h / 6, -1)


class _Transcription:
    """DirectCollocation of Eq 21–22 for one model and knot count, built once and reused: each
    plan sets its numbers (``set_problem``: boundary states and bounds; ``set_mesh``: the time
    steps, the exact FOH cost, the collocation rows, the cuts).

    ``kind`` is the program solved on the same transcription: "qp" (a convex solver on the
    LOES: every collocation constraint as the exact linear equality it is), "scp" (a convex
    solver on the pendulum: the constraints linearised about the last iterate, inside a
    trust region) or "nlp" (Drake's DirectCollocationConstraints as they are).
    A bound is a "cut" (k, s, i): component i of (y_Q, ẏ_Q, y_e, ẏ_e, u, y_P) (``COMPONENTS``) at t_k + s·h_k on the
    collocation trajectory (cubic Hermite state, first-order-hold input). On the LOES every
    bound, at knots too, is added lazily where the previous solution broke it (an active set:
    the final program's optimum is feasible for all of them, hence optimal for all); on the
    pendulum the knot bounds linear in its state are a bounding box from the start.
    """

    def __init__(self, model, knots, kind):
        self.model, self.knots, self.kind = model, knots, kind
        system = model.system
        self.dc = DirectCollocation(system, system.CreateDefaultContext(), knots, 0.1, 0.1)
        prog = self.prog = self.dc.prog()
        self._h_box = _time_step_bounds(self.dc, knots)  # DirectCollocation's h_min ≤ h ≤ h_max
        self.X = np.column_stack([self.dc.state(k) for k in range(knots)])
        self.U = np.array([self.dc.input(k)[0] for k in range(knots)])
        self._xu = np.concatenate([self.X.T.ravel(), self.U])  # x_0, x_1, ..., u_0, u_1, ...
        self._x0_box = prog.AddBoundingBoxConstraint(np.zeros(4), np.zeros(4),
                                                     self.dc.initial_state())
        self._xf_box = prog.AddBoundingBoxConstraint(np.zeros(4), np.zeros(4),
                                                     self.dc.final_state())
        inf = np.full(len(self._xu), np.inf)
        self._knot_box = (None if kind == "qp" else
                          prog.AddBoundingBoxConstraint(-inf, inf, self._xu))
        self._cost = prog.AddQuadraticCost(np.eye(knots), np.zeros(knots), self.U, is_convex=True)
        self._dynamics = None
        if kind != "nlp":
            for binding in list(prog.generic_constraints()):
                prog.RemoveConstraint(binding)
            m, columns = 4 * (knots - 1), np.array([self._columns(k) for k in range(knots - 1)])
            rows = np.repeat(np.arange(m).reshape(-1, 4, 1), 10, axis=2).ravel()
            cols = np.repeat(columns[:, None, :], 4, axis=1).ravel()
            pattern = scipy.sparse.csc_matrix((np.arange(1.0, rows.size + 1), (rows, cols)),
                                              shape=(m, len(self._xu)))
            self._pattern = (pattern.data.astype(int) - 1, pattern.indices, pattern.indptr,
                             pattern.shape)  # the rows' entries in CSC order, and its structure
            self._dynamics = prog.AddLinearEqualityConstraint(
                scipy.sparse.csc_matrix((m, len(self._xu))), np.zeros(m), self._xu)
        if kind == "scp":  # elastic cuts: s⁺, s⁻ ≥ 0 per row, priced as the merit prices them
            self._slack = prog.NewContinuousVariables(2 * SCP_CUT_SLACK, "cut_slack")
            self._slack_box = prog.AddBoundingBoxConstraint(0.0, 0.0, self._slack)
            prog.AddLinearCost(np.full(2 * SCP_CUT_SLACK, SCP_PENALTY), 0.0, self._slack)
        self.cuts, self._cut_bindings, self._cut_linear = [], [], None
        self.h = self.spec = None
        self._xu_index = prog.FindDecisionVariableIndices(self._xu)
        if kind == "scp":
            self._slack_index = prog.FindDecisionVariableIndices(self._slack)
        self._h_index = prog.FindDecisionVariableIndices(self._h_box.variables())

    def set_problem(self, spec):
        """The spec's boundary states (Eq 25–26) and bounds (Eq 27–28); no cuts."""
        self.spec, model, n = spec, self.model, self.knots
        x0, xf = model.from_loes(np.array(spec.x0)), model.from_loes(np.array(spec.xf))
        self._x0_box.evaluator().set_bounds(x0, x0)
        self._xf_box.evaluator().set_bounds(xf, xf)
        self.lo = np.r_[spec.x_min, spec.u_min, spec.load_range[0]]
        self.hi = np.r_[spec.x_max, spec.u_max, spec.load_range[1]]
        if self._knot_box is not None:
            lo, hi = self._knot_bounds()
            self.box = (np.r_[np.tile(lo, n), np.full(n, spec.u_min)],
                        np.r_[np.tile(hi, n), np.full(n, spec.u_max)])
            self._knot_box.evaluator().set_bounds(*self.box)
        self._clear_cuts()

    def _knot_bounds(self):
        """Bounds of the state at the knots: the spec's, as far as the model's state says them."""
        lo, hi = np.array(self.spec.x_min, float), np.array(self.spec.x_max, float)
        if self.model.AB is not None:
            return lo, hi
        L = self.model.length
        theta = np.arcsin(np.clip([lo[2] / L, hi[2] / L], -1, 1))  # y_e = L sin θ
        return (np.array([lo[0], lo[1], theta[0], -np.inf]),
                np.array([hi[0], hi[1], theta[1], np.inf]))

    def set_mesh(self, steps):
        """Fix the time steps (one, or one per interval): the exact FOH cost, the collocation
        rows on the LOES (left as they are if the steps are), and the cuts again (at the same
        fractions of their intervals)."""
        n = self.knots
        h = np.broadcast_to(np.asarray(steps, float), (n - 1,)).copy()
        cuts = self.cuts
        self._clear_cuts()
        if self.h is not None and np.array_equal(h, self.h):  # the numbers are in place
            self.add_cuts(cuts)
            return
        self.h = h
        self._h_box.evaluator().set_bounds(h, h)
        self._cost.evaluator().UpdateCoefficients(2 * foh_square_form(h), np.zeros(n))
        if self.kind == "qp":  # exact: the LOES's defects are linear and vanish at zero
            self.linearise(np.zeros(len(self._xu)))
        self.add_cuts(cuts)

    @property
    def tf(self):
        return float(np.sum(self.h))

    def knot_values(self, result):
        """z: the knot values of a result, in the (x, u) ordering."""
        return result.get_x_val()[self._xu_index]

    def guess(self, z):
        """All decision variables: the knot values z and the time steps."""
        guess = np.zeros(self.prog.num_vars())
        guess[self._xu_index], guess[self._h_index] = z, self.h
        return guess

    def trajectories(self, z):
        """The collocation trajectory through the knot values z, as Drake's
        ``ReconstructStateTrajectory`` and ``ReconstructInputTrajectory`` give it: the cubic
        Hermite state through (x_k, f(x_k, u_k)) and the first-order-hold input."""
        Xk, Uk = self.split(z)
        times = np.r_[0.0, np.cumsum(self.h)]
        return (PiecewisePolynomial.CubicHermite(times, Xk, self.model.derivatives(Xk, Uk)),
                PiecewisePolynomial.FirstOrderHold(times, Uk[None]))

    def split(self, z):
        """Knot values (X 4 × N, U N) of z in the (x, u) ordering."""
        n = self.knots
        return z[:4 * n].reshape(n, 4).T, z[4 * n:]

    def linearise(self, z):
        """The collocation rows linearised at z: D z' = D z − d(z)."""
        Xk, Uk = self.split(z)
        d, D = _hermite_simpson(self.model, self.h, Xk, Uk, jacobian=True)
        order, indices, indptr, shape = self._pattern
        A = scipy.sparse.csc_matrix((D.ravel()[order], indices, indptr), shape=shape)
        rhs = A @ z - d.T.ravel()
        self._dynamics.evaluator().UpdateCoefficients(A, rhs)
        if self.kind == "scp" and self.cuts:
            self._linearise_cuts(z)

    def defects(self, z):
        """Drake's collocation defects at z (4 × N−1)."""
        return _hermite_simpson(self.model, self.h, *self.split(z))

    def cost(self, Uk):
        """The exact ∫u² of the first-order-hold input through the knot values Uk."""
        return foh_square_integral(self.h, Uk)

    def _columns(self, k):
        """Columns in the (x, u) ordering of (x_k, u_k, x_{k+1}, u_{k+1})."""
        n = 4 * self.knots
        return np.r_[4 * k:4 * k + 4, n + k, 4 * k + 4:4 * k + 8, n + k + 1]

    def interpolant(self, Xk, Uk, s):
        """The ``COMPONENTS`` of the collocation trajectory at fractions s of each interval.

        Xk (4 × N) and Uk (N) are knot values; returns (6, N−1, len(s)).
        """
        F = self.model.derivatives(Xk, Uk)
        P = np.stack([Xk[:, :-1], self.h * F[:, :-1], Xk[:, 1:], self.h * F[:, 1:]], axis=-1)
        states = P @ _hermite_basis(s).T
        states = self.model.to_loes(states.reshape(4, -1)).reshape(states.shape)
        u = Uk[:-1, None] * (1 - s) + Uk[1:, None] * s
        return np.einsum("ci,i...->c...", COMPONENTS, np.concatenate([states, u[None]]))

    def _cut_value(self, z, k, s, i):
        """Cut (k, s, i) from z = (x_k, u_k, x_{k+1}, u_{k+1}), float or AutoDiffXd."""
        if i == INPUT:
            return np.array([(1 - s) * z[4] + s * z[9]])
        w, h = _hermite_basis(s)[0], self.h[k]
        x = (w[0] * z[0:4] + w[1] * h * self.model.derivatives(z[0:4], z[4])
             + w[2] * z[5:9] + w[3] * h * self.model.derivatives(z[5:9], z[9]))
        return np.array([COMPONENTS[i, :4] @ self.model.to_loes(x)])

    def _cut_rows(self, cuts):
        """Rows over (x_k, u_k, x_{k+1}, u_{k+1}) of linear-model cuts (Hermite weights × [A B])."""
        k, s, i = (np.array(v) for v in zip(*cuts))
        w = _hermite_basis(s)
        eye = COMPONENTS[i]                         # (c, 5) picks the component
        ab = (COMPONENTS[:, :4] @ self.model.AB)[i] * self.h[k][:, None]  # h × its rate
        state = np.hstack([w[:, :1] * eye + w[:, 1:2] * ab, w[:, 2:3] * eye + w[:, 3:4] * ab])
        foh = np.hstack([(1 - s)[:, None] * eye, s[:, None] * eye])
        return np.where((i == INPUT)[:, None], foh, state)

    def _cut_matrix(self, rows, cuts):
        cols = np.array([self._columns(k) for k, _, _ in cuts])
        return scipy.sparse.csc_matrix(
            (rows.ravel(), (np.repeat(np.arange(len(cuts)), 10), cols.ravel())),
            shape=(len(cuts), len(self._xu)))

    def _linearise_cuts(self, z):
        """The pendulum's cuts linearised at z, in one linear constraint (SCP), elastic: the
        first SCP_CUT_SLACK rows may be broken at the merit's price μ per unit."""
        values, rows = [], []
        for k, s, i in self.cuts:
            y = self._cut_value(InitializeAutoDiff(z[self._columns(k)]), k, s, i)
            values.append(ExtractValue(y)[0, 0])
            rows.append(ExtractGradient(y)[0])
        A = self._cut_matrix(np.array(rows), self.cuts)
        shift = A @ z - np.array(values)
        i_s = [i for _, _, i in self.cuts]
        c, pool = len(self.cuts), SCP_CUT_SLACK
        elastic = np.arange(min(c, pool))  # rows with slack: row − s⁺ + s⁻ within the bounds
        S = scipy.sparse.csc_matrix((np.r_[-np.ones(elastic.size), np.ones(elastic.size)],
                                     (np.r_[elastic, elastic], np.r_[elastic, pool + elastic])),
                                    shape=(c, 2 * pool))
        A = scipy.sparse.hstack([A, S], format="csc")
        upper = np.zeros(2 * pool)
        upper[elastic], upper[pool + elastic] = np.inf, np.inf
        self._slack_box.evaluator().set_bounds(np.zeros(2 * pool), upper)
        if self._cut_linear is None:
            self._cut_linear = self.prog.AddLinearConstraint(
                A, self.lo[i_s] + shift, self.hi[i_s] + shift, np.r_[self._xu, self._slack])
        else:
            self._cut_linear.evaluator().UpdateCoefficients(A, self.lo[i_s] + shift,
                                                            self.hi[i_s] + shift)

    def _clear_cuts(self):
        for binding in self._cut_bindings + ([self._cut_linear] if self._cut_linear else []):
            self.prog.RemoveConstraint(binding)
        self.cuts, self._cut_bindings, self._cut_linear = [], [], None
        if self.kind == "scp":
            self._slack_box.evaluator().set_bounds(np.zeros(2 * SCP_CUT_SLACK),
                                                   np.zeros(2 * SCP_CUT_SLACK))

    def add_cuts(self, cuts):
        """Bound the trajectory at each cut: a linear row each on the LOES, linearised rows for
        the SCP (at the next ``linearise``), else a generic constraint."""
        if not cuts:
            return
        self.cuts += cuts
        if self.model.AB is not None:
            i_s = [i for _, _, i in cuts]
            self._cut_bindings.append(self.prog.AddLinearConstraint(
                self._cut_matrix(self._cut_rows(cuts), cuts), self.lo[i_s], self.hi[i_s],
                self._xu))
            return
        if self.kind == "scp":
            if self._cut_linear is not None:  # the number of rows changes: a new constraint
                self.prog.RemoveConstraint(self._cut_linear)
                self._cut_linear = None
            return
        for k, s, i in cuts:
            self._cut_bindings.append(self.prog.AddConstraint(
                lambda z, k=k, s=s, i=i: self._cut_value(z, k, s, i), self.lo[i:i + 1],
                self.hi[i:i + 1], self._xu[self._columns(k)],
                description=f"bound_{i}_interval_{k}"))

    def new_cuts(self, Xk, Uk):
        """Cuts for the trajectory through the knot values (Xk, Uk) sampled every ≤ 1 ms: none
        if no bound is broken by more than CUT_TOLERANCE, else every local maximum of the excess
        over a bound that comes within NEAR_ACTIVE of it (so that one round usually settles a
        bound arc)."""
        m = max(1, math.ceil(np.max(self.h) / GRID_STEP))
        values = self.interpolant(Xk, Uk, np.arange(m + 1) / m)[..., :-1]  # (6, N−1, m)
        last = COMPONENTS @ np.r_[self.model.to_loes(Xk[:, -1]), Uk[-1]]
        values = np.concatenate([values.reshape(len(COMPONENTS), -1), last[:, None]], 1)
        excess = np.maximum(values - self.hi[:, None], self.lo[:, None] - values)
        if excess.max() <= CUT_TOLERANCE:
            return []
        padded = np.pad(excess, ((0, 0), (1, 1)), constant_values=-np.inf)
        peak = ((excess >= padded[:, :-2]) & (excess > padded[:, 2:])
                & (excess > -NEAR_ACTIVE))
        i_s, j_s = np.nonzero(peak)
        k_s = np.minimum(j_s // m, self.knots - 2)
        return [(int(k), float(j / m - k), int(i)) for i, j, k in zip(i_s, j_s, k_s)]

    def corners(self, z):
        """Where the optimal input has a kink the first-order hold can only turn at a knot:
        the middle of each interval where it meets or leaves an input bound (Eq 28), and each
        cut that holds a state bound there (Eq 27: where the state touches its bound the
        costate jumps); empty if no input bound is met and left."""
        Uk, t = self.split(z)[1], np.r_[0.0, np.cumsum(self.h)]
        corners = []
        for bound in (self.spec.u_min, self.spec.u_max):
            on = np.abs(Uk - bound) <= KINK_TOLERANCE
            corners += [0.5 * (t[k] + t[k + 1]) for k in np.flatnonzero(on[:-1] != on[1:])]
        if not corners:
            return []
        for k, s, i in self.cuts:
            value = self._cut_value(z[self._columns(k)], k, s, i)[0]
            if i != INPUT and min(abs(value - self.lo[i]), abs(value - self.hi[i])) <= KINK_TOLERANCE:
                corners.append(float(t[k] + s * self.h[k]))
        return corners

    def _solve_once(self, solver, options, guess):
        start = time.perf_counter()
        for option in options:
            result = solver.Solve(self.prog, guess, option)
            if result.is_success():
                break
        return result, time.perf_counter() - start

    def solve(self, solver, options, guess=None):
        """Solve, add cuts where bounds break, solve again until none do.

        Returns (result, solve time, SCP iterations or None, outcome: see ``_scp``). ``options``: solver
        options to try in turn while a round fails; ``guess``: all decision variables (the SCP
        starts from its knot values).
        """
        if self.kind == "scp":
            return self._scp(solver, options, guess)
        solve_time = 0.0
        for _ in range(MAX_ROUNDS if self.kind == "qp" else NLP_ROUNDS):
            result, t = self._solve_once(solver, options, guess)
            solve_time += t
            if not result.is_success():
                break
            cuts = self.new_cuts(*self.split(self.knot_values(result)))
            if not cuts:
                break
            self.add_cuts(cuts)
            guess = result.GetSolution()
        return result, solve_time, None, "converged"

    def _merit(self, z):
        """∫u² + μ (‖defects‖₁ + the cuts' excess over their bounds)."""
        excess = 0.0
        for k, s, i in self.cuts:
            value = self._cut_value(z[self._columns(k)], k, s, i)[0]
            excess += max(0.0, value - self.hi[i], self.lo[i] - value)
        return (self.cost(self.split(z)[1])
                + SCP_PENALTY * (np.abs(self.defects(z)).sum() + excess))

    def _scp(self, solver, options, guess):
        """Sequential convex programming on Eq 7: linearise the collocation defects (and the
        cuts) about the iterate z, solve the QP inside the trust region |Δz|∞ ≤ r (one box with
        the knot bounds), keep the step if the true merit (``_merit``) falls below the largest
        of the last SCP_MEMORY kept by at least SCP_ACCEPT of the QP's predicted fall (then
        widen r where the step reached it), else shrink r; a QP infeasible in its region is
        tried again in a wider one. Converged when the QP predicts a change of the merit under
        SCP_TOL of it (kept or not: nothing left to gain) and every defect is under
        SCP_DEFECT_TOL; then cut where bounds break between knots and go on (NLP_ROUNDS
        rounds in all, as the NLP).

        The outcome: "converged"; "stalled" (the region shrinks to nothing with defects left,
        or no region up to SCP_RADIUS_MAX holds a linearised swing: none near the iterate);
        "iterations" (SCP_ITERATIONS were not enough); "failed" (a QP failed otherwise).
        """
        lo, hi = self.box
        z = np.clip(guess[self._xu_index], lo, hi)
        radius, merit, solve_time, accepted, result = SCP_RADIUS, self._merit(z), 0.0, None, None
        recent, rounds = [merit], 0
        self.linearise(z)
        for iteration in range(1, SCP_ITERATIONS + 1):
            self._knot_box.evaluator().set_bounds(np.maximum(lo, z - radius),
                                                  np.minimum(hi, z + radius))
            result, t = self._solve_once(solver, options, None)
            solve_time += t
            if not result.is_success():
                if result.get_solution_result() not in _INFEASIBLE:
                    return accepted or result, solve_time, iteration, "failed"
                if radius >= SCP_RADIUS_MAX:
                    return accepted or result, solve_time, iteration, "stalled"
                radius = min(4 * radius, SCP_RADIUS_MAX)
                continue
            z_new = self.knot_values(result)
            predicted = merit - (self.cost(self.split(z_new)[1])
                                 + SCP_PENALTY * result.get_x_val()[self._slack_index].sum())
            merit_new, step = self._merit(z_new), np.max(np.abs(z_new - z))
            kept = max(recent) - merit_new >= SCP_ACCEPT * predicted
            if kept:
                if step >= 0.9 * radius:
                    radius = min(2 * radius, SCP_RADIUS_MAX)
                z, merit, accepted = z_new, merit_new, result
                recent = (recent + [merit])[-SCP_MEMORY:]
            else:
                radius = 0.5 * min(radius, step)
            if abs(predicted) <= SCP_TOL * merit or radius < SCP_RADIUS_MIN:
                if accepted is None or np.max(np.abs(self.defects(z))) > SCP_DEFECT_TOL:
                    return accepted or result, solve_time, iteration, "stalled"
                rounds += 1
                cuts = [] if rounds >= NLP_ROUNDS else self.new_cuts(*self.split(z))
                if not cuts:
                    return accepted, solve_time, iteration, "converged"
                self.add_cuts(cuts)
                radius, merit = SCP_RADIUS, self._merit(z)
                recent = [merit]
            if kept or self.cuts and self._cut_linear is None:
                self.linearise(z)
        return accepted or result, solve_time, iteration, "iterations"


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
    ``method`` is how ``solver`` was used: "QP" (one convex program and its cuts), "SCP"
    (sequential convex programming, ``iterations`` QPs, ``converged`` or not) or "NLP".
    ``terminal_error`` (x(t_F) − x_F, LOES coordinates) and ``max_bound_violation`` come from
    simulating the planning model on a 1 ms grid (the LOES exactly, Eq 7 by RK5);
    ``pendulum_miss`` is x(t_F) − x_F for the same input through Eq 7 (simulated when first
    asked for on a LOES plan).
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
    method: str = "QP"
    iterations: int = None
    converged: bool = True
    terminal_error: np.ndarray = None
    max_bound_violation: float = None

    @functools.cached_property
    def eq7_response(self):
        """(t, X): the plan's input through Eq 7 (``simulate_pendulum``); None if x0 is beyond
        the cable."""
        try:
            return simulate_pendulum(self.loes, self.input_trajectory, self.spec.x0,
                                     self.pendulum_length)
        except InputError:
            return None

    @property
    def pendulum_miss(self):
        response = self.eq7_response
        return None if response is None else response[1][:, -1] - np.array(self.spec.xf)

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
        return table_csv(dict(zip(SETPOINT_COLUMNS, self.setpoints(rate_hz).T)), digits=9)

    def summary(self) -> dict:
        """JSON-ready numbers of the plan."""
        def floats(v):
            return None if v is None else [float(a) for a in v]
        return {
            "success": True, "model": self.model, "solver": self.solver, "method": self.method,
            "scp_iterations": self.iterations, "converged": self.converged,
            "status": self.status, "program_type": self.program_type, "y0": float(self.spec.x0[0]), "tf": self.tf,
            "knots": self.knots, "cost": self.cost, "objective": self.objective,
            "solve_time_s": self.solve_time_s, "build_time_s": self.build_time_s,
            "refinement_cuts": self.cuts,
            "terminal_error": None if self.terminal_error is None
            else float(np.max(np.abs(self.terminal_error))),
            "terminal_error_vector": floats(self.terminal_error),
            "max_bound_violation": self.max_bound_violation,
            "pendulum_length": self.pendulum_length,
            "pendulum_miss": floats(self.pendulum_miss) if self.terminal_error is not None
            else None,
            "tf_sweep": [[float(t), float(j)] for t, j in self.tf_sweep],
        }


def _knots(loes, tf):
    return max(11, math.ceil(tf * loes.wn / PHASE_STEP) + 1)


def _infeasible(spec, tf, solver_name, result):
    return Infeasible(
        f"infeasible: no swing from x0={list(spec.x0)} to x_F={list(spec.xf)} in t_F={tf:g} s "
        f"within the bounds (|u| in [{spec.u_min:g}, {spec.u_max:g}]); "
        f"{solver_name} reports {_status(result)}")


_TRANSCRIPTIONS = {}


def _transcription(loes, model, length, knots, solver):
    """The transcription of (model, LOES, cable, knot count) for ``solver``, built once."""
    kind = ("qp" if model == "loes" else "scp") if solver in CONVEX_SOLVERS else "nlp"
    key = (model, loes, length if model == "pendulum" else None, knots, kind)
    trans = _TRANSCRIPTIONS.get(key)
    if trans is None:
        if len(_TRANSCRIPTIONS) >= CACHE_SIZE:
            _TRANSCRIPTIONS.pop(next(iter(_TRANSCRIPTIONS)))
        trans = _TRANSCRIPTIONS[key] = _Transcription(_make_model(loes, model, length), knots,
                                                      kind)
    return trans


def sweep_tf(loes, spec, tfs, solver="clarabel", knots=None):
    """Optimal ∫u² (inf where infeasible) on the LOES at each t_F of ``tfs`` (one transcription)."""
    spec.validate()
    solver = solver.lower()
    solver_obj, options = _solver(solver)
    knots = knots or _knots(loes, max(tfs))
    trans = _transcription(loes, "loes", None, knots, solver)
    trans.set_problem(spec)
    costs = []
    for tf in tfs:
        trans.set_mesh(tf / (knots - 1))
        result = trans.solve(solver_obj, options)[0]
        costs.append(result.get_optimal_cost() if result.is_success() else math.inf)
    return np.array(costs)


def plan_swing(loes, spec: SwingSpec, model="loes", solver=None, knots=None, verify=True
               ) -> SwingPlan:
    """Plan the minimum-∫ÿ_Q² swing-up (Eq 21–22) from x0 to x_F (Eq 25–29) on ``loes``.

    model: "loes" (Eq 9) or "pendulum" (Eq 7, started from the LOES plan);
    solver: default "clarabel" (the LOES: one convex QP; the pendulum: sequential convex
    programming); "osqp" the same; "snopt", "ipopt", "nlopt" the NLP of the same transcription;
    knots: default one per 0.3 rad of ω_n t (the LOES's swing phase);
    verify: simulate the result (terminal error, bound violation).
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
    solver = (solver or "clarabel").lower()
    solver_obj, options = _solver(solver)
    if model == "pendulum" and spec.free_tf:
        raise InputError("a free t_F is searched on the LOES; give the pendulum model one t_F")
    knots = knots or _knots(loes, spec.tf_max)
    build_start = time.perf_counter()
    warm = None
    if model == "pendulum":
        warm = plan_swing(loes, spec, knots=knots, verify=False)
    trans = _transcription(loes, model, spec.cable_length, knots, solver)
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
            guess = knot_guess(source.loes_state,
                               lambda t: source.input_trajectory.vector_values(t)[0])
        result, t_solve, scp_iterations, outcome = trans.solve(solver_obj, options, guess)
        if scp_iterations is not None:
            iterations += scp_iterations
        solve_time += t_solve
        build_time += time.perf_counter() - start - t_solve
        value = (trans.cost(trans.split(trans.knot_values(result))[1]) + spec.time_cost * tf
                 if result.is_success() and outcome != "stalled" else math.inf)
        if steps is None:
            sweep.append((tf, value))
        return value, result

    def plan_of(result, status=""):
        z = trans.knot_values(result)
        cost, tf = trans.cost(trans.split(z)[1]), trans.tf
        state, u = trans.trajectories(z)
        return SwingPlan(
            loes=loes, spec=spec.with_tf(tf), model=model, tf=tf, knots=trans.knots,
            solver=result.get_solver_id().name(), status=status,
            program_type=GetProgramType(trans.prog).name.lstrip("k"), cost=cost,
            objective=cost + spec.time_cost * tf, solve_time_s=solve_time,
            build_time_s=build_time, state_trajectory=state, input_trajectory=u,
            pendulum_length=trans.model.length if model == "pendulum"
            else (spec.cable_length or loes.pendulum_length),
            cuts=len(trans.cuts), tf_sweep=sweep,
            method="NLP" if trans.kind == "nlp" else trans.kind.upper(),
            iterations=iterations if trans.kind == "scp" else None,
            converged=outcome == "converged")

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
        trans = _transcription(loes, model, spec.cable_length, len(steps) + 1, solver)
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
            found = scipy.optimize.minimize_scalar(lambda tf: evaluate(tf)[0], bounds=(lo, hi),
                                                   method="bounded", options={"xatol": 5e-3})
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
            f"{np.max(np.abs(trans.defects(trans.knot_values(best)))):.2g}")
    status = _status(best)
    if trans.kind == "scp":
        status += (f"; SCP converged in {iterations} iterations" if outcome == "converged" else
                   f"; SCP NOT converged after {iterations} iterations (largest defect "
                   f"{np.max(np.abs(trans.defects(trans.knot_values(best)))):.2g})")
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
