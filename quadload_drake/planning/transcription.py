"""Drake's DirectCollocation of Eq 21–22 for one model and knot count, built once and reused.

A plan writes its numbers into the transcription (boundary states, bounds, time steps, the exact
first-order-hold cost); on the LOES every collocation constraint is the exact linear equality it
is (a QP), on Eq 7 the defects are linearised about the iterate (sequential convex programming),
or Drake's generic constraints are kept for an NLP solver. Bounds between knots are "cuts" on
Drake's cubic Hermite interpolant (see ``collocation.py``).

Design notes: docs/planning.md#how-a-plan-is-made.
"""

import dataclasses
import functools
import math
import time
import types
from collections.abc import Callable

import numpy as np
import scipy.sparse
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.planning import DirectCollocation
from pydrake.solvers import SolutionResult

from quadload_drake.planning import active_set, condensed_scp
from quadload_drake.planning.condensed_scp import SCP_CUT_SLACK, SCP_PENALTY
from quadload_drake.planning.pendulum import from_loes_state, pendulum_for, to_loes_state
from quadload_drake.planning.solvers import CONVEX_SOLVERS, INFEASIBLE_RESULTS
from quadload_drake.planning.verify import GRID_STEP

__all__ = ["Transcription", "transcription", "make_model", "foh_square_integral", "foh_square_form"]

CUT_TOLERANCE = 1e-6  # m, m/s, m/s²: bound excess of the trajectory that triggers a cut
NLP_ROUNDS = 4  # the same on Eq 7 (NLP or SCP): there the interpolant's peaks drift between
# rounds and the cuts need not settle (docs/results/2026-12-20-docstrings.md);
# the verification's simulated violation is what the plan reports
NEAR_ACTIVE = 1e-3  # m, m/s, m/s²: how close to a bound a local maximum is cut along with it
MAX_ROUNDS = 30  # solves per t_F (the first one and its refinements)
HULL_MARGIN = 1e-9  # m, m/s, m/s²: round-off allowed between a cubic's samples and its hull
KINK_TOLERANCE = 1e-6  # m/s² (m, m/s): an input (a state) this close to its bound is on it
CACHE_SIZE = 16  # transcriptions kept (one per model, LOES, cable, knot count and program)
# Sequential convex programming on Eq 7 (the pendulum with a convex solver):
SCP_RADIUS = 0.5  # initial trust region on every knot value (m, m/s, rad, rad/s, m/s²)
SCP_RADIUS_MIN, SCP_RADIUS_MAX = 1e-8, 4.0
SCP_ACCEPT = 0.1  # a step is kept if the true merit falls by ≥ 10 % of the predicted fall,
SCP_MEMORY = 4  # from the largest of the last merits kept (non-monotone: curved defects
# and cuts otherwise reject the full steps near the optimum)
SCP_TOL = 1e-5  # converged: the predicted fall of the merit, relative, and
SCP_DEFECT_TOL = 1e-6  # the largest collocation defect (rad/s, rad/s², as Drake's)
SCP_ITERATIONS = 60
# The bounded components of the trajectory from (y_Q, ẏ_Q, y_e, ẏ_e, u): those five and the
# load's position y_P = y_Q + y_e (SwingSpec.load_range).
COMPONENTS = np.vstack([np.eye(5), [1.0, 0.0, 1.0, 0.0, 0.0]])
INPUT = 4  # the component that is u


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
    AB: np.ndarray | None
    length: float


def make_model(loes, model, length):
    if model == "loes":
        A, b = loes.A, loes.B[:, 0]
        return _Model(
            "loes",
            loes.linear_system(),
            lambda x, u: A @ x + np.multiply.outer(b, u),
            lambda x, u: np.broadcast_to(np.hstack([A, loes.B]), (np.size(u), 4, 5)),
            lambda x: x,
            lambda x: x,
            np.hstack([A, loes.B]),
            length,
        )
    system = pendulum_for(loes, length)
    L = system.length
    return _Model(
        "pendulum",
        system,
        system.derivatives,
        system.jacobian,
        lambda x: to_loes_state(x, L),
        lambda x: from_loes_state(x, L),
        None,
        L,
    )


def _hermite_basis(s):
    """Cubic Hermite weights of (x_k, h·ẋ_k, x_{k+1}, h·ẋ_{k+1}) at s = τ/h (rows: s)."""
    s = np.atleast_1d(s)
    return np.column_stack(
        [2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2]
    )


@functools.lru_cache(maxsize=32)
def _sampling(m):
    """The fractions s = j/m (j = 0 … m) of an interval and their Hermite weights (4 × m+1)."""
    s = np.arange(m + 1) / m
    return s, _hermite_basis(s).T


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
        ends.append(sign * 1.5 / hh * E - 0.25 * G_end - Gc[:, :, :4] @ dxc - Gc[:, :, 4:] * du_c)
    return d, np.concatenate(ends, axis=2)


def _time_step_bounds(dc, knots):
    """The binding of DirectCollocation's own h_min ≤ h_k ≤ h_max, found by its variables (the
    time steps), not by its place among the program's bounding boxes."""
    steps = {dc.time_step(k)[0].get_id() for k in range(knots - 1)}
    found = [
        b
        for b in dc.prog().bounding_box_constraints()
        if {v.get_id() for v in b.variables()} == steps
    ]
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


class Transcription:
    """DirectCollocation of Eq 21–22 for one model and knot count, built once and reused: each
    plan sets its numbers (``set_problem``: boundary states and bounds; ``set_mesh``: the time
    steps, the exact FOH cost, the collocation rows, the cuts).

    ``kind`` is the program solved on the same transcription: "qp" (a convex solver on the
    LOES: every collocation constraint as the exact linear equality it is), "scp" (a convex
    solver on the pendulum: the constraints linearised about the last iterate, inside a
    trust region) or "nlp" (Drake's DirectCollocationConstraints as they are).
    A bound is a "cut" (k, s, i): component i of (y_Q, ẏ_Q, y_e, ẏ_e, u, y_P) (``COMPONENTS``)
    at t_k + s·h_k on the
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
        self._x0_box = prog.AddBoundingBoxConstraint(
            np.zeros(4), np.zeros(4), self.dc.initial_state()
        )
        self._xf_box = prog.AddBoundingBoxConstraint(
            np.zeros(4), np.zeros(4), self.dc.final_state()
        )
        inf = np.full(len(self._xu), np.inf)
        self._knot_box = (
            None if kind == "qp" else prog.AddBoundingBoxConstraint(-inf, inf, self._xu)
        )
        self._cost = prog.AddQuadraticCost(np.eye(knots), np.zeros(knots), self.U, is_convex=True)
        self._dynamics = None
        if kind != "nlp":
            for binding in list(prog.generic_constraints()):
                prog.RemoveConstraint(binding)
            m, columns = 4 * (knots - 1), self._columns(np.arange(knots - 1))
            rows = np.repeat(np.arange(m).reshape(-1, 4, 1), 10, axis=2).ravel()
            cols = np.repeat(columns[:, None, :], 4, axis=1).ravel()
            pattern = scipy.sparse.csc_matrix(
                (np.arange(1.0, rows.size + 1), (rows, cols)), shape=(m, len(self._xu))
            )
            self._pattern = (
                pattern.data.astype(int) - 1,
                pattern.indices,
                pattern.indptr,
                pattern.shape,
            )  # the rows' entries in CSC order, and its structure
            self._dynamics = prog.AddLinearEqualityConstraint(
                scipy.sparse.csc_matrix((m, len(self._xu))), np.zeros(m), self._xu
            )
        if kind == "scp":  # elastic cuts: s⁺, s⁻ ≥ 0 per row, priced as the merit prices them
            self._slack = prog.NewContinuousVariables(2 * SCP_CUT_SLACK, "cut_slack")
            self._slack_box = prog.AddBoundingBoxConstraint(0.0, 0.0, self._slack)
            prog.AddLinearCost(np.full(2 * SCP_CUT_SLACK, SCP_PENALTY), 0.0, self._slack)
        self.cuts, self._cut_bindings, self._cut_linear = [], [], None
        self._cuts_pending = []  # linear cuts not yet given to the program
        self._active = []  # the closed form's active cuts: (row, side)
        self.certificate = None  # the closed form's last optimum: (active cuts, KKT residual)
        self._condensed = None
        self.h = self.times = self.spec = None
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
        self.lo = np.array([*spec.x_min, spec.u_min, spec.load_range[0]], float)
        self.hi = np.array([*spec.x_max, spec.u_max, spec.load_range[1]], float)
        if self._knot_box is not None:
            lo, hi = self._knot_bounds()
            self.box = (
                np.r_[np.tile(lo, n), np.full(n, spec.u_min)],
                np.r_[np.tile(hi, n), np.full(n, spec.u_max)],
            )
            self._knot_box.evaluator().set_bounds(*self.box)
        self._clear_cuts()

    def _knot_bounds(self):
        """Bounds of the state at the knots: the spec's, as far as the model's state says them."""
        lo, hi = np.array(self.spec.x_min, float), np.array(self.spec.x_max, float)
        if self.model.AB is not None:
            return lo, hi
        L = self.model.length
        theta = np.arcsin(np.clip([lo[2] / L, hi[2] / L], -1, 1))  # y_e = L sin θ
        return (
            np.array([lo[0], lo[1], theta[0], -np.inf]),
            np.array([hi[0], hi[1], theta[1], np.inf]),
        )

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
        self.h, self._condensed = h, None
        self.times = np.concatenate([[0.0], np.cumsum(h)])  # the knot times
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

    def knots_of(self, z):
        """The knots of the collocation trajectory through the knot values z: (times, states
        X 4 × N, their derivatives f(x_k, u_k), inputs U N), what ``knot_trajectories`` reads."""
        Xk, Uk = self.split(z)
        return self.times.copy(), Xk, self.model.derivatives(Xk, Uk), Uk

    def split(self, z):
        """Knot values (X 4 × N, U N) of z in the (x, u) ordering."""
        n = self.knots
        return z[: 4 * n].reshape(n, 4).T, z[4 * n :]

    def linearise(self, z):
        """The collocation rows linearised at z: D z' = D z − d(z)."""
        Xk, Uk = self.split(z)
        d, D = _hermite_simpson(self.model, self.h, Xk, Uk, jacobian=True)
        order, indices, indptr, shape = self._pattern
        A = scipy.sparse.csc_matrix((D.ravel()[order], indices, indptr), shape=shape)
        rhs = A @ z - d.T.ravel()
        self._dynamics.evaluator().UpdateCoefficients(A, rhs)
        self._dynamics_blocks, self._dynamics_rows = D, (A, rhs)
        if self.kind == "scp" and self.cuts:
            self._linearise_cuts(z)

    def defects(self, z, jacobian=False):
        """Drake's collocation defects at z (4 × N−1), and with ``jacobian`` their Jacobian."""
        return _hermite_simpson(self.model, self.h, *self.split(z), jacobian=jacobian)

    def cost(self, Uk):
        """The exact ∫u² of the first-order-hold input through the knot values Uk."""
        return foh_square_integral(self.h, Uk)

    def _columns(self, k):
        """Columns in the (x, u) ordering of (x_k, u_k, x_{k+1}, u_{k+1}) (k an int, or an
        array of them: a row each)."""
        n = 4 * self.knots
        base = np.array([0, 1, 2, 3, n, 4, 5, 6, 7, n + 1])
        return base + np.multiply.outer(k, [4, 4, 4, 4, 1, 4, 4, 4, 4, 1])

    def interpolant(self, Xk, Uk, m, intervals=slice(None)):
        """The ``COMPONENTS`` of the collocation trajectory at the fractions j/m (j = 0 … m) of
        each interval (or of the ``intervals``, indices).

        Xk (4 × N) and Uk (N) are knot values; returns (6, N−1 or len(intervals), m + 1).
        """
        F = self.model.derivatives(Xk, Uk)
        start, end = np.arange(self.knots - 1)[intervals], np.arange(1, self.knots)[intervals]
        h = self.h[intervals]
        P = np.stack([Xk[:, start], h * F[:, start], Xk[:, end], h * F[:, end]], axis=-1)
        s, weights = _sampling(m)
        states = P @ weights
        states = self.model.to_loes(states.reshape(4, -1)).reshape(states.shape)
        u = Uk[start, None] * (1 - s) + Uk[end, None] * s
        return np.tensordot(COMPONENTS, np.concatenate([states, u[None]]), axes=1)

    def _cut_value(self, z, k, s, i):
        """Cut (k, s, i) from z = (x_k, u_k, x_{k+1}, u_{k+1}), float or AutoDiffXd."""
        if i == INPUT:
            return np.array([(1 - s) * z[4] + s * z[9]])
        w, h = _hermite_basis(s)[0], self.h[k]
        x = (
            w[0] * z[0:4]
            + w[1] * h * self.model.derivatives(z[0:4], z[4])
            + w[2] * z[5:9]
            + w[3] * h * self.model.derivatives(z[5:9], z[9])
        )
        return np.array([COMPONENTS[i, :4] @ self.model.to_loes(x)])

    def _cut_rows(self, cuts):
        """Rows over (x_k, u_k, x_{k+1}, u_{k+1}) of linear-model cuts (Hermite weights × [A B])."""
        k, s, i = (np.array(v) for v in zip(*cuts))
        w = _hermite_basis(s)
        eye = COMPONENTS[i]  # (c, 5) picks the component
        ab = (COMPONENTS[:, :4] @ self.model.AB)[i] * self.h[k][:, None]  # h × its rate
        state = np.hstack([w[:, :1] * eye + w[:, 1:2] * ab, w[:, 2:3] * eye + w[:, 3:4] * ab])
        foh = np.hstack([(1 - s)[:, None] * eye, s[:, None] * eye])
        return np.where((i == INPUT)[:, None], foh, state)

    def _cut_matrix(self, rows, cuts):
        cols = self._columns(np.array([k for k, _, _ in cuts]))
        return scipy.sparse.csc_matrix(
            (rows.ravel(), (np.repeat(np.arange(len(cuts)), 10), cols.ravel())),
            shape=(len(cuts), len(self._xu)),
        )

    def _cut_linearisation(self, z):
        """The cuts' values at z and their gradients over (x_k, u_k, x_{k+1}, u_{k+1})."""
        values, rows = [], []
        for k, s, i in self.cuts:
            y = self._cut_value(InitializeAutoDiff(z[self._columns(k)]), k, s, i)
            values.append(ExtractValue(y)[0, 0])
            rows.append(ExtractGradient(y)[0])
        return np.array(values), np.array(rows)

    def _linearise_cuts(self, z):
        """The pendulum's cuts linearised at z, in one linear constraint (SCP), elastic: the
        first SCP_CUT_SLACK rows may be broken at the merit's price μ per unit."""
        values, rows = self._cut_linearisation(z)
        A = self._cut_matrix(rows, self.cuts)
        shift = A @ z - values
        i_s = [i for _, _, i in self.cuts]
        c, pool = len(self.cuts), SCP_CUT_SLACK
        elastic = np.arange(min(c, pool))  # rows with slack: row − s⁺ + s⁻ within the bounds
        S = scipy.sparse.csc_matrix(
            (
                np.r_[-np.ones(elastic.size), np.ones(elastic.size)],
                (np.r_[elastic, elastic], np.r_[elastic, pool + elastic]),
            ),
            shape=(c, 2 * pool),
        )
        A = scipy.sparse.hstack([A, S], format="csc")
        upper = np.zeros(2 * pool)
        upper[elastic], upper[pool + elastic] = np.inf, np.inf
        self._slack_box.evaluator().set_bounds(np.zeros(2 * pool), upper)
        if self._cut_linear is None:
            self._cut_linear = self.prog.AddLinearConstraint(
                A, self.lo[i_s] + shift, self.hi[i_s] + shift, np.r_[self._xu, self._slack]
            )
        else:
            self._cut_linear.evaluator().UpdateCoefficients(
                A, self.lo[i_s] + shift, self.hi[i_s] + shift
            )

    def _clear_cuts(self):
        for binding in self._cut_bindings + ([self._cut_linear] if self._cut_linear else []):
            self.prog.RemoveConstraint(binding)
        self.cuts, self._cut_bindings, self._cut_linear = [], [], None
        self._cuts_pending, self._active = [], []
        if self.kind == "scp":
            self._slack_box.evaluator().set_bounds(
                np.zeros(2 * SCP_CUT_SLACK), np.zeros(2 * SCP_CUT_SLACK)
            )

    def add_cuts(self, cuts):
        """Bound the trajectory at each cut: a linear row each on the LOES, linearised rows for
        the SCP (at the next ``linearise``), else a generic constraint."""
        if not cuts:
            return
        self.cuts += cuts
        if self.model.AB is not None:  # (given to the program when it is next solved by Drake)
            self._cuts_pending += cuts
            return
        if self.kind == "scp":
            if self._cut_linear is not None:  # the number of rows changes: a new constraint
                self.prog.RemoveConstraint(self._cut_linear)
                self._cut_linear = None
            return
        for k, s, i in cuts:
            self._cut_bindings.append(
                self.prog.AddConstraint(
                    lambda z, k=k, s=s, i=i: self._cut_value(z, k, s, i),
                    self.lo[i : i + 1],
                    self.hi[i : i + 1],
                    self._xu[self._columns(k)],
                    description=f"bound_{i}_interval_{k}",
                )
            )

    def new_cuts(self, Xk, Uk):
        """Cuts for the trajectory through the knot values (Xk, Uk) sampled every ≤ 1 ms: none
        if no bound is broken by more than CUT_TOLERANCE, else every local maximum of the excess
        over a bound that comes within NEAR_ACTIVE of it (so that one round usually settles a
        bound arc), less the cuts the program has already (the same row twice makes the QP
        degenerate: Clarabel then stops short, "AlmostSolved", its input off the bound it is on).
        Only the intervals that can come within NEAR_ACTIVE of a bound and their neighbours are
        sampled, and only if one can break it (``hull_excess``): elsewhere no sample is beyond
        a bound or a peak."""
        m, n = max(1, math.ceil(np.max(self.h) / GRID_STEP)), self.knots - 1
        bound = self.hull_excess(Xk, Uk)
        if not np.any(bound > CUT_TOLERANCE - HULL_MARGIN):
            return []
        hot = bound > -NEAR_ACTIVE - HULL_MARGIN
        near = hot.copy()
        near[1:] |= hot[:-1]
        near[:-1] |= hot[1:]
        near = np.flatnonzero(near)
        values = self.interpolant(Xk, Uk, m, near)
        outside = np.maximum(values - self.hi[:, None, None], self.lo[:, None, None] - values)
        if outside.max() <= CUT_TOLERANCE:
            return []
        excess = np.full((len(COMPONENTS), n, m), -np.inf)
        excess[:, near] = outside[..., :-1]
        last = COMPONENTS @ np.append(self.model.to_loes(Xk[:, -1]), Uk[-1])
        excess = np.concatenate(
            [
                excess.reshape(len(COMPONENTS), -1),
                np.maximum(last - self.hi, self.lo - last)[:, None],
            ],
            1,
        )
        if excess.max() <= CUT_TOLERANCE:
            return []
        padded = np.pad(excess, ((0, 0), (1, 1)), constant_values=-np.inf)
        peak = (excess >= padded[:, :-2]) & (excess > padded[:, 2:]) & (excess > -NEAR_ACTIVE)
        i_s, j_s = np.nonzero(peak)
        k_s = np.minimum(j_s // m, self.knots - 2)
        have = set(self.cuts)  # a cut the solver already holds to its tolerance is not a new one
        cuts = [(int(k), float(j / m - k), int(i)) for i, j, k in zip(i_s, j_s, k_s)]
        return [cut for cut in cuts if cut not in have]

    def hull_excess(self, Xk, Uk):
        """A bound on each interval's excess over the bounds (N−1):
        a cubic lies in the hull of its Bézier points x_k, x_k + h ẋ_k/3, x_{k+1} − h ẋ_{k+1}/3,
        x_{k+1} (the input in its two knots'), so no sample of it is nearer a bound than its hull
        (to round-off, HULL_MARGIN). On Eq 7 the hull is of (y_Q, ẏ_Q, θ, θ̇), and y_e = L sin θ,
        ẏ_e = L cos θ θ̇ are bounded from it by interval arithmetic (inf where |θ| may pass π/2)."""
        F, h = self.model.derivatives(Xk, Uk), self.h
        points = np.stack(
            [Xk[:, :-1], Xk[:, :-1] + h * F[:, :-1] / 3, Xk[:, 1:] - h * F[:, 1:] / 3, Xk[:, 1:]],
            axis=-1,
        )  # (4, N−1, 4)
        u = np.stack([Uk[:-1], Uk[:-1], Uk[1:], Uk[1:]], axis=-1)
        if self.model.AB is None:
            return self._pendulum_hull_excess(points.min(axis=2), points.max(axis=2), u)
        hull = np.tensordot(COMPONENTS, np.concatenate([points, u[None]]), axes=1)
        return np.maximum(
            hull.max(axis=2) - self.hi[:, None], self.lo[:, None] - hull.min(axis=2)
        ).max(axis=0)

    def _pendulum_hull_excess(self, lo, hi, u):
        """``hull_excess`` on Eq 7 from the hull lo ≤ (y_Q, ẏ_Q, θ, θ̇) ≤ hi of each interval."""
        L = self.model.length
        y_e = L * np.sin(lo[2]), L * np.sin(hi[2])  # sin is monotone on [−π/2, π/2]
        cos = np.cos(lo[2]), np.cos(hi[2])
        cos = np.minimum(*cos), np.where((lo[2] <= 0) & (hi[2] >= 0), 1.0, np.maximum(*cos))
        rates = [L * c * w for c in cos for w in (lo[3], hi[3])]
        low = np.stack([lo[0], lo[1], y_e[0], np.min(rates, axis=0), u.min(axis=1), lo[0] + y_e[0]])
        high = np.stack(
            [hi[0], hi[1], y_e[1], np.max(rates, axis=0), u.max(axis=1), hi[0] + y_e[1]]
        )
        excess = np.maximum(high - self.hi[:, None], self.lo[:, None] - low).max(axis=0)
        return np.where(np.maximum(-lo[2], hi[2]) < np.pi / 2, excess, np.inf)

    def corners(self, z):
        """Where the optimal input has a kink the first-order hold can only turn at a knot:
        the middle of each interval where it meets or leaves an input bound (Eq 28), and each
        cut that holds a state bound there (Eq 27: where the state touches its bound the
        costate jumps); empty if no input bound is met and left."""
        Uk, t = self.split(z)[1], self.times
        corners = []
        for bound in (self.spec.u_min, self.spec.u_max):
            on = np.abs(Uk - bound) <= KINK_TOLERANCE
            corners += [0.5 * (t[k] + t[k + 1]) for k in np.flatnonzero(on[:-1] != on[1:])]
        if not corners:
            return []
        for k, s, i in self.cuts:
            value = self._cut_value(z[self._columns(k)], k, s, i)[0]
            if (
                i != INPUT
                and min(abs(value - self.lo[i]), abs(value - self.hi[i])) <= KINK_TOLERANCE
            ):
                corners.append(float(t[k] + s * self.h[k]))
        return corners

    def solve_in(self, region, solver, options):
        """The whole program (elastic cuts and all) by the convex ``solver``, its knots boxed to
        ``region`` (lo, hi): the SCP's step where the active set declines; the result. For an
        "scp" transcription after ``linearise``; the knots stay boxed to ``region``."""
        self._knot_box.evaluator().set_bounds(*region)
        return self._solve_once(solver, options, None)[0]

    def _solve_once(self, solver, options, guess):
        start = time.perf_counter()
        if self._cuts_pending:  # the linear cuts added since the last solve, in one binding
            cuts = self._cuts_pending
            i_s = [i for _, _, i in cuts]
            self._cut_bindings.append(
                self.prog.AddLinearConstraint(
                    self._cut_matrix(self._cut_rows(cuts), cuts),
                    self.lo[i_s],
                    self.hi[i_s],
                    self._xu,
                )
            )
            self._cuts_pending = []
        for option in options:
            result = solver.Solve(self.prog, guess, option)
            if result.is_success():
                break
        return result, time.perf_counter() - start

    def solve(self, solver, options, guess=None, closed_form=False, inputs_on_bounds=False):
        """Solve, add cuts where bounds break, solve again until none do.

        Returns (result, solve time, SCP iterations or None, outcome: see ``_scp``). ``options``:
        solver
        options to try in turn while a round fails; ``guess``: all decision variables (the SCP
        starts from its knot values). The QP's rounds are found first by its closed form
        (``closed_form_rounds``, with ``inputs_on_bounds`` as there), then solved by ``solver``
        on the cuts found (one solve where the closed form's rounds hold: the same program as
        round after round); with ``closed_form`` the closed form's optimum is the result where
        it settles (:class:`ClosedFormResult`).
        """
        if self.kind == "scp":
            return self._scp(solver, options, guess)
        solve_time = 0.0
        if self.kind == "qp":
            start = time.perf_counter()
            z = self.closed_form_rounds(inputs_on_bounds)
            solve_time = time.perf_counter() - start
            if closed_form and z is not None:
                active, residual = self.certificate
                status = f"KKT conditions hold to {residual:.1e}; active cuts: {active}"
                return ClosedFormResult(z, self, status), solve_time, None, "converged"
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

    def _condense(self):
        """(Z0, Zu, Q): the knot values z = Z0 x_0 + Zu u on this mesh, each interval's
        collocation rows D_x x_k + D_u u_k + D_x' x_{k+1} + D_u' u_{k+1} = 0 (the LOES's, linear)
        solved for x_{k+1} in turn, and the cost's form Q (banded)."""
        if self._condensed is None:
            n, D = self.knots, self._dynamics_blocks
            Z0, Zu = np.zeros((5 * n, 4)), np.zeros((5 * n, n))
            Z0[:4], Zu[4 * n :] = np.eye(4), np.eye(n)
            for k in range(n - 1):
                step = -np.linalg.solve(D[k, :, 5:9], np.column_stack([D[k, :, :5], D[k, :, 9]]))
                Z0[4 * k + 4 : 4 * k + 8] = step[:, :4] @ Z0[4 * k : 4 * k + 4]
                Zu[4 * k + 4 : 4 * k + 8] = step[:, :4] @ Zu[4 * k : 4 * k + 4]
                Zu[4 * k + 4 : 4 * k + 8, k] += step[:, 4]
                Zu[4 * k + 4 : 4 * k + 8, k + 1] += step[:, 5]
            h = self.h  # 2 × the FOH cost's tridiagonal form, banded (upper)
            Q = 2 * np.vstack([np.r_[0.0, h / 6], (np.r_[h, 0.0] + np.r_[0.0, h]) / 3])
            self._condensed = Z0, Zu, Q
        return self._condensed

    def closed_form(self, inputs_on_bounds=False):
        """The QP's optimum z on the current cuts, from its KKT conditions on an active set of
        them (``active_set_qp``), certified on the program itself: z holds the program's
        equality rows (the collocation rows, x(0) = x_0, x(t_F) = x_F) to FEASIBILITY
        (``certificate``: the active cuts and the largest KKT residual). None where that does
        not settle (a degenerate or infeasible program) or, unless ``inputs_on_bounds``, where
        an input bound is active (there the input is flat on its bound, its samples tie to
        round-off and where they peak, so which cuts the next round adds, is the solver's
        noise: the solver decides)."""
        Z0, Zu, Q = self._condense()
        n = self.knots
        x0 = np.asarray(self._x0_box.evaluator().lower_bound())
        xf = np.asarray(self._xf_box.evaluator().lower_bound())
        end = slice(4 * (n - 1), 4 * n)
        C, lo, hi = np.zeros((0, n)), np.zeros(0), np.zeros(0)
        if self.cuts:  # each cut's row over its interval's (x_k, u_k, x_{k+1}, u_{k+1})
            rows = self._cut_rows(self.cuts)
            cols = self._columns(np.array([k for k, _, _ in self.cuts]))
            C = np.einsum("cj,cjn->cn", rows, Zu[cols])
            shift = np.einsum("cj,cj->c", rows, (Z0 @ x0)[cols])
            i_s = [i for _, _, i in self.cuts]
            lo, hi = self.lo[i_s] - shift, self.hi[i_s] - shift
        u, active, residual = active_set.active_set_qp(
            Q, Zu[end], xf - Z0[end] @ x0, C, lo, hi, self._active
        )
        if (
            u is None
            or not inputs_on_bounds
            and any(self.cuts[row][2] == INPUT for row, _ in active)
        ):
            return None
        z = Z0 @ x0 + Zu @ u
        A, rhs = self._dynamics_rows
        Xk = self.split(z)[0]
        residual = max(
            residual,
            np.max(np.abs(A @ z - rhs)),
            np.max(np.abs(Xk[:, 0] - x0)),
            np.max(np.abs(Xk[:, -1] - xf)),
        )
        if residual > active_set.FEASIBILITY:
            return None
        self._active, self.certificate = active, (len(active), residual)
        return z

    def closed_form_rounds(self, inputs_on_bounds=False):
        """``closed_form`` and the cuts its optimum calls for, round after round until none
        does (the knot values), or None where a round does not settle (its cuts are kept)."""
        for _ in range(MAX_ROUNDS):
            z = self.closed_form(inputs_on_bounds)
            if z is None:
                return None
            cuts = self.new_cuts(*self.split(z))
            if not cuts:
                return z
            self.add_cuts(cuts)
        return None

    def _merit(self, z):
        """∫u² + μ (‖defects‖₁ + the cuts' excess over their bounds)."""
        excess = 0.0
        for k, s, i in self.cuts:
            value = self._cut_value(z[self._columns(k)], k, s, i)[0]
            excess += max(0.0, value - self.hi[i], self.lo[i] - value)
        return self.cost(self.split(z)[1]) + SCP_PENALTY * (np.abs(self.defects(z)).sum() + excess)

    def _scp(self, solver, options, guess):
        """Sequential convex programming on Eq 7: linearise the collocation defects (and the
        cuts) about the iterate z, solve the QP inside the trust region |Δz|∞ ≤ r (one box with
        the knot bounds; condensed, ``condensed_scp.CondensedQP``, else by ``solver``), keep the
        step if the true merit (``_merit``) falls below the largest of the last SCP_MEMORY kept
        by at least SCP_ACCEPT of the QP's predicted fall (then widen r where the step reached
        it), else shrink r; a QP infeasible in its region is tried again in a wider one.
        Converged when the QP predicts a change of the merit under SCP_TOL of it (kept or not:
        nothing left to gain) and every defect is under SCP_DEFECT_TOL; then cut where bounds
        break between knots and go on (NLP_ROUNDS rounds in all, as the NLP).

        The outcome: "converged"; "stalled" (the region shrinks to nothing with defects left,
        or no region up to SCP_RADIUS_MAX holds a linearised swing: none near the iterate);
        "iterations" (SCP_ITERATIONS were not enough); "failed" (a QP failed otherwise).
        """
        lo, hi = self.box
        z = np.clip(guess[self._xu_index], lo, hi)
        radius, merit, solve_time, accepted, result = SCP_RADIUS, self._merit(z), 0.0, None, None
        recent, rounds = [merit], 0
        qp, active, drake_at_z = None, [], False  # the condensed QP at z; Drake's program too?
        for iteration in range(1, SCP_ITERATIONS + 1):
            start, region = (
                time.perf_counter(),
                (np.maximum(lo, z - radius), np.minimum(hi, z + radius)),
            )
            qp = qp or condensed_scp.CondensedQP(self, z)
            z_qp, found = qp.solve(*region, active)
            if z_qp is not None:
                result = ClosedFormResult(z_qp, self, f"active set: {len(found)} rows")
                active = found
            else:  # the whole program, elastic cuts and all, by the convex solver
                if not drake_at_z:
                    self.linearise(z)
                    drake_at_z = True
                result = self.solve_in(region, solver, options)
            solve_time += time.perf_counter() - start
            if not result.is_success():
                if result.get_solution_result() not in INFEASIBLE_RESULTS:
                    return accepted or result, solve_time, iteration, "failed"
                if radius >= SCP_RADIUS_MAX:
                    return accepted or result, solve_time, iteration, "stalled"
                radius = min(4 * radius, SCP_RADIUS_MAX)
                continue
            z_new = self.knot_values(result)
            predicted = merit - (
                self.cost(self.split(z_new)[1])
                + SCP_PENALTY * result.get_x_val()[self._slack_index].sum()
            )
            merit_new, step = self._merit(z_new), np.max(np.abs(z_new - z))
            kept = max(recent) - merit_new >= SCP_ACCEPT * predicted
            if kept:
                if step >= 0.9 * radius:
                    radius = min(2 * radius, SCP_RADIUS_MAX)
                z, merit, accepted = z_new, merit_new, result
                recent = (recent + [merit])[-SCP_MEMORY:]
            else:
                radius = 0.5 * min(radius, step)
            cuts = []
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
            if kept or cuts:
                qp, drake_at_z = None, False
        return accepted or result, solve_time, iteration, "iterations"


class ClosedFormResult:
    """A QP's optimum from its closed form (``Transcription.closed_form``), read as Drake's
    MathematicalProgramResult is read here; its details' status says how it is certified."""

    class _Id:
        def name(self):
            return "closed form"

    def __init__(self, z, trans, status):
        self._x = trans.guess(z)
        self._details = types.SimpleNamespace(status=status)

    def is_success(self):
        return True

    def get_x_val(self):
        return self._x

    def get_solver_id(self):
        return self._Id()

    def get_solution_result(self):
        return SolutionResult.kSolutionFound

    def get_solver_details(self):
        return self._details


_TRANSCRIPTIONS = {}


def transcription(loes, model, length, knots, solver):
    """The transcription of (model, LOES, cable, knot count) for ``solver``, built once."""
    kind = ("qp" if model == "loes" else "scp") if solver in CONVEX_SOLVERS else "nlp"
    key = (model, loes, length if model == "pendulum" else None, knots, kind)
    trans = _TRANSCRIPTIONS.get(key)
    if trans is None:
        if len(_TRANSCRIPTIONS) >= CACHE_SIZE:
            _TRANSCRIPTIONS.pop(next(iter(_TRANSCRIPTIONS)))
        trans = _TRANSCRIPTIONS[key] = Transcription(make_model(loes, model, length), knots, kind)
    return trans
