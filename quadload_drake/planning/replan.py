"""Shrinking-horizon re-solve of the swing-up for a tracker at the command rate (50 Hz).

At each command period h, from the state ξ_k predicted for the grid point s_k = D + k·h
(D = ``lead_s``, the nominal link delay), ``SwingReplanner`` finds the zero-order-hold commands
c_k … c_{N−1} that reach the same x_F at the same t_F with the least command energy Σ Δ_i c_i²,
within |c_i| ≤ u_max and the state bounds at the grid points (paper Eq 22, 26–28). The model is
the augmented state ξ = (y_Q, ẏ_Q, y_e, ẏ_e, a), a = ÿ_Q, with a first-order actuation lag
ȧ = (c − a)/τ_a and the Eq 7 pendulum in y_e matched to the LOES (K, ω_n, ζ) (``model="loes"``:
Eq 9). Each interval's flow map is linearised (RK4 of the model and its variational equations),
the QP is condensed in the commands and its bounds are kept as lazy active sets; the nominal,
a true trajectory of the model, comes from sequential convex programming started from the plan.

The derivation, the grid and the QP: docs/planning.md#the-re-solve-in-flight.
"""

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from pydrake.solvers import MathematicalProgram, MathematicalProgramResult

from quadload_drake.common.errors import InputError
from quadload_drake.planning.pendulum import load_acceleration_for, load_acceleration_jacobian
from quadload_drake.planning.solvers import (
    SOLVERS,
    clarabel_options,
    drake_notes_muted,
    osqp_options,
    solution_status,
)

__all__ = ["SwingReplanner", "ReplanResult", "REPLAN_MODELS", "REPLAN_SOLVERS"]

REPLAN_MODELS = ("pendulum", "loes")
REPLAN_SOLVERS = ("clarabel", "osqp")
MAX_CUTS = 48  # rows in the pool of state-bound cuts
MAX_ROUNDS = 12  # solves per call (the first and its bound refinements)
BOUND_TOLERANCE = 1e-6  # m, m/s: excess over a state bound that adds a cut
SLACK_DROP = 1e-2  # m, m/s: a cut this far inside its bound at the optimum leaves the pool
SLACK_DROP_U = 0.1  # a command below (1 − this)·u_max at the optimum leaves the box
SCP_ITERATIONS = 8  # linearisations of the nominal (sequential convex programming)
SCP_TOLERANCE = 1e-7  # m/s²: change of the nominal commands that ends them
_SUBSTEP_PHASE = 0.02  # rad of ω_n per RK4 substep (and at most τ_a/5 per substep)


@dataclasses.dataclass
class ReplanResult:
    """One re-solve at tick k.

    success: the solver found the optimum and every grid bound holds (else keep the previous plan);
    commands: c_k … c_{N−1} (m/s²), commands[0] is the one to send;
    states: predicted ξ = (y_Q, ẏ_Q, y_e, ẏ_e, a) at s_k … s_N (rows), by the linearised model;
    times: s_k … s_N (s, from the start of the swing-up);
    cost: Σ Δ_i c_i² over the remaining intervals (m²/s³);
    solve_time_s: wall time of the whole call (updates, every round, read-back);
    status: the solver's word ("Solved", "PrimalInfeasible", …) and the rounds and cuts used.
    """

    success: bool
    commands: np.ndarray
    states: np.ndarray
    times: np.ndarray
    cost: float
    solve_time_s: float
    status: str
    rounds: int = 0
    cuts: int = 0


def _float(value, name):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"replanner '{name}' must be a number, got {value!r}") from None
    if math.isnan(value):
        raise InputError(f"replanner '{name}' must be a number, got nan")
    return value


def _vector(value, n, name, finite=True):
    try:
        v = np.array(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"replanner '{name}' must be {n} numbers, got {value!r}") from None
    total = float(v.sum())  # (one reduction tells the common case: finite numbers)
    if v.size == n and (math.isfinite(total) or not (finite or math.isnan(total))):
        return v
    if v.size != n or np.any(np.isnan(v)) or (finite and not np.all(np.isfinite(v))):
        raise InputError(
            f"replanner '{name}' must be {n} {'finite ' if finite else ''}numbers, "
            f"got {np.array2string(v, separator=', ')}"
        )
    return v


def _rk4(f, y, dt, steps):
    """``steps`` classic RK4 steps of y' = f(y) for y a list of parts (floats or arrays), part j
    stepped by dt[j] (a number, or an array broadcast against it); returns the list."""
    half, sixth = [h / 2 for h in dt], [h / 6 for h in dt]
    for _ in range(steps):
        k1 = f(y)
        k2 = f([a + h * b for a, h, b in zip(y, half, k1)])
        k3 = f([a + h * b for a, h, b in zip(y, half, k2)])
        k4 = f([a + h * b for a, h, b in zip(y, dt, k3)])
        y = [
            a + h * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, h, b1, b2, b3, b4 in zip(y, sixth, k1, k2, k3, k4)
        ]
    return y


class _Dynamics:
    """ξ̇ = f(ξ, c) of the augmented model and its Jacobian ∂f/∂ξ, on rows of ξ (shape (..., 5)):
    the load row is Eq 7 in y_e (``pendulum.load_acceleration_for``) or Eq 9."""

    def __init__(self, loes, length, lag, model):
        self.wn2, self.damp, self.K = loes.wn**2, 2 * loes.zeta * loes.wn, loes.K
        self.lag, self.pendulum = lag, model == "pendulum"
        self.eq7 = (length, loes.wn, loes.zeta, loes.K)
        self._floats = tuple(float(v) for v in (self.wn2, self.damp, self.K, lag))
        self._load = load_acceleration_for(*self.eq7)
        self._float_load = load_acceleration_for(*(float(v) for v in self.eq7), sqrt=math.sqrt)

    def rates(self, v_q, y, v, a, c):
        """ξ̇ from ξ's components (arrays): (ẏ_Q, ÿ_Q, ẏ_e, ÿ_e, ȧ)."""
        if self.pendulum:
            ydd = self._load(y, v, a)
        else:
            ydd = -self.wn2 * y - self.damp * v + self.K * a
        return v_q, a, v, ydd, (c - a) / self.lag

    def float_rates(self, v_q, y, v, a, c):
        """``rates`` on Python floats (math, not numpy's scalars: the same numbers; NaN beyond
        the cable)."""
        wn2, damp, K, lag = self._floats
        if not self.pendulum:
            ydd = -wn2 * y - damp * v + K * a
        else:
            try:
                ydd = self._float_load(y, v, a)
            except (ValueError, ZeroDivisionError):  # |y_e| ≥ L
                ydd = math.nan
        return v_q, a, v, ydd, (c - a) / lag

    def f(self, x, c):
        return np.stack(self.rates(x[..., 1], x[..., 2], x[..., 3], x[..., 4], c), axis=-1)

    def jacobian(self, x):
        y, v, a = x[..., 2], x[..., 3], x[..., 4]
        J = np.zeros(x.shape + (5,))
        J[..., 0, 1] = 1.0
        J[..., 1, 4] = 1.0
        J[..., 2, 3] = 1.0
        J[..., 4, 4] = -1.0 / self.lag
        if self.pendulum:
            J[..., 3, 2], J[..., 3, 3], J[..., 3, 4] = load_acceleration_jacobian(
                y, v, a, *self.eq7
            )
        else:
            J[..., 3, 2] = -self.wn2
            J[..., 3, 3] = -self.damp
            J[..., 3, 4] = self.K
        return J


class SwingReplanner:
    """Shrinking-horizon minimum-command-energy re-solve of a swing-up plan (module docstring).

    SwingReplanner(plan, loes, length, lag_s, period=0.02, lead_s=0.0, u_max=inf,
                   x_min=None, x_max=None, xf=None, model="pendulum", solver="clarabel")

    plan: has ``tf``, ``reference(t)`` → (y_r, ẏ_r, ÿ_r), ``loes_state(t)`` → 4×n (a SwingPlan);
    loes: K, wn, zeta (b1 must be 0); length: L of Eq 7 (m; for model="loes" only checked > 0);
    lag_s: τ_a > 0 (s); period: h (s); lead_s: D ≥ 0, D < t_F (s);
    u_max: |c| ≤ u_max (m/s², may be inf); x_min, x_max: bounds on (y_Q, ẏ_Q, y_e, ẏ_e) at the
    grid points (±inf allowed; None: unbounded); xf: x_F (default the plan's state at t_F);
    model: "pendulum" (Eq 7) or "loes" (Eq 9); solver: "clarabel" or "osqp".
    Bad arguments raise InputError. Memory ~ 280·(N+1)² bytes (N = 250: 18 MB).
    """

    def __init__(
        self,
        plan,
        loes,
        length,
        lag_s,
        period=0.02,
        lead_s=0.0,
        u_max=math.inf,
        x_min=None,
        x_max=None,
        xf=None,
        model="pendulum",
        solver="clarabel",
    ):
        start = time.perf_counter()
        if model not in REPLAN_MODELS:
            raise InputError(
                f"unknown replanner model '{model}' (known: {', '.join(REPLAN_MODELS)})"
            )
        solver = str(solver).lower()
        if solver not in REPLAN_SOLVERS:
            raise InputError(
                f"unknown replanner solver '{solver}' (known: {', '.join(REPLAN_SOLVERS)})"
            )
        for attribute in ("tf", "reference", "loes_state"):
            if not hasattr(plan, attribute):
                raise InputError(f"the replanner's plan has no '{attribute}' (give a SwingPlan)")
        if not (loes.wn > 0 and loes.zeta >= 0 and loes.K != 0):
            raise InputError(
                f"the replanner needs a LOES with wn > 0, zeta >= 0, K != 0, got {loes}"
            )
        if loes.b1 != 0:
            raise InputError(
                f"the replanner's model has no numerator zero; the LOES has b1 = {loes.b1}"
            )
        self.tf = _float(plan.tf, "plan.tf")
        self.length = _float(length, "length")
        self.lag = _float(lag_s, "lag_s")
        self.period = _float(period, "period")
        self.lead = _float(lead_s, "lead_s")
        self.u_max = _float(u_max, "u_max")
        if not (math.isfinite(self.tf) and self.tf > 0):
            raise InputError(f"the replanner's plan has t_F = {self.tf}; it must be positive")
        if not (math.isfinite(self.length) and self.length > 0):
            raise InputError(f"replanner 'length' must be positive, got {self.length}")
        if not (math.isfinite(self.lag) and self.lag > 0):
            raise InputError(f"replanner 'lag_s' (τ_a) must be positive, got {self.lag}")
        if not (math.isfinite(self.period) and self.period > 0):
            raise InputError(f"replanner 'period' must be positive, got {self.period}")
        if not (math.isfinite(self.lead) and 0 <= self.lead < self.tf):
            raise InputError(
                f"replanner 'lead_s' = {self.lead} must be in [0, t_F = {self.tf:g}) s"
            )
        if not self.u_max > 0:
            raise InputError(f"replanner 'u_max' must be positive, got {self.u_max}")
        self.x_min = (
            np.full(4, -np.inf) if x_min is None else _vector(x_min, 4, "x_min", finite=False)
        )
        self.x_max = (
            np.full(4, np.inf) if x_max is None else _vector(x_max, 4, "x_max", finite=False)
        )
        if not np.all(self.x_min <= self.x_max):
            raise InputError(
                f"replanner 'x_min' {self.x_min.tolist()} must not exceed "
                f"'x_max' {self.x_max.tolist()}"
            )
        plan_end = np.asarray(plan.loes_state(self.tf), float).reshape(4)
        self.xf = plan_end if xf is None else _vector(xf, 4, "xf")
        self.model = model
        self.solver_name = solver
        self._dyn = _Dynamics(loes, self.length, self.lag, model)

        # grid s_0 … s_N
        n = max(1, math.ceil((self.tf - self.lead) / self.period - 1e-9))
        s = self.lead + self.period * np.arange(n + 1)
        s[-1] = self.tf
        self.num_ticks, self.grid = n, s
        self.durations = np.diff(s)
        if model == "pendulum":
            reach = np.max(np.abs(np.asarray(plan.loes_state(s), float)[2]))
            if max(reach, abs(self.xf[2])) >= self.length:
                raise InputError(
                    f"the plan's load offset {max(reach, abs(self.xf[2])):.3g} m is "
                    f"beyond the cable length L = {self.length:.3g} m (Eq 7)"
                )

        # the plan's reference points ξ̄_i and its commands (the lag inverted over each interval)
        ydd = np.asarray(plan.reference(s)[2], float)
        plan_states = np.column_stack([np.asarray(plan.loes_state(s), float).T, ydd])
        decay = np.exp(-self.durations / self.lag)
        self.plan_commands = (ydd[1:] - decay * ydd[:-1]) / (1.0 - decay)
        self.plan_states = plan_states
        self._build_program()
        self._nominal(plan_states)
        self.build_time_s = time.perf_counter() - start

    def _build_program(self):
        """The QP over c_0 … c_{N−1}, built once; its numbers are set by each solve."""
        n = self.num_ticks
        prog = self.prog = MathematicalProgram()
        self._c = prog.NewContinuousVariables(n, "c")
        weight = self._weight = self.durations / self.period  # Σ Δ_i c_i² scaled by 1/h
        self._kkt = None  # (the same minimiser)
        prog.AddQuadraticCost(np.diag(2 * weight), np.zeros(n), self._c, is_convex=True)
        self._terminal = prog.AddLinearEqualityConstraint(np.zeros((4, n)), np.zeros(4), self._c)
        self._box = prog.AddBoundingBoxConstraint(np.full(n, -np.inf), np.full(n, np.inf), self._c)
        self._cut_binding = prog.AddLinearConstraint(
            np.zeros((MAX_CUTS, n)), np.full(MAX_CUTS, -np.inf), np.full(MAX_CUTS, np.inf), self._c
        )
        self._cuts = []  # (j, component) of the pool's rows, in row order
        self._limited = np.zeros(n, bool)  # commands whose bound |c_i| ≤ u_max is in the box
        self._box_set = None
        self._solver = SOLVERS[self.solver_name]()
        self._options = (
            clarabel_options(equilibrate=True)
            if self.solver_name == "clarabel"
            else osqp_options(1e-7, 4000, polish=True)
        )
        self._result = MathematicalProgramResult()

    def _nominal(self, plan_states):
        """The nominal: the re-solve's own optimum from ξ̄_0, by sequential convex programming.

        Start: each interval linearised at the plan's point (ξ̄_i, plan command). Then, until the
        commands settle, the QP from ξ̄_0 = (plan.loes_state(D), ÿ_r(D)) is solved, its commands
        are propagated through the nonlinear model (single shooting, so the nominal is a true
        trajectory of the model) and the flow maps are linearised again about that trajectory.
        If a QP fails, the last linearisation that solved (or the plan's) is kept and
        ``nominal_status`` says why.
        """
        self._iterate_nominal(plan_states)  # (solving from tick 0 alone: two columns of maps)
        if self._Psi.shape[1] <= self.num_ticks:  # the last iterate's maps, every column
            self._condense(self.num_ticks + 1)

    def _iterate_nominal(self, plan_states):
        """``_nominal``'s iterations, linearising for a solve from tick 0 (two columns: a one-row
        product would take numpy's matrix-vector path, whose round-off differs)."""
        self._linearise(plan_states, self.plan_commands, columns=2)
        self.nominal_states, self.nominal_commands = plan_states, self.plan_commands
        self.nominal_status = "plan (not re-solved)"
        x0 = plan_states[0]
        for iteration in range(1, SCP_ITERATIONS + 1):
            result = self.solve(0, x0)
            if not result.success:  # the nominal (and linearisation) of the last iterate stays
                self.nominal_status = (
                    f"plan's lag-inverted commands (the nominal re-solve failed: {result.status})"
                    if iteration == 1
                    else f"re-solved, unconverged ({iteration - 1} "
                    f"iterations; then {result.status})"
                )
                return
            commands = result.commands
            states = np.empty_like(plan_states)
            states[0] = x0
            m = self._substeps(self.period)
            for i, (c, duration) in enumerate(zip(commands, self.durations)):
                states[i + 1] = self._propagate(states[i], c, duration, m)
            change = float(np.max(np.abs(commands - self.nominal_commands)))
            self.nominal_states, self.nominal_commands = states, commands.copy()
            self._linearise(states, commands, columns=2)
            self.nominal_status = f"re-solved ({iteration} iterations, last change {change:.2g})"
            if change < SCP_TOLERANCE:
                return

    def _linearise(self, ref_states, ref_commands, columns):
        """Per-interval flow maps at (ξ̄_i, c̄_i): ξ_{i+1} = Φ_i ξ_i + Γ_i c_i + d_i, and the
        condensed maps G(j,i) = Ψ(j,i+1) Γ_i, stored (N+1, 5, N), and (``_condense``) Ψ(j,k),
        f(j,k) for j ≥ k, k < ``columns``."""
        n = self.num_ticks
        xi_end, Phi, Gam = self._flow(ref_states[:-1], ref_commands, self.durations)
        d = xi_end - np.einsum("nij,nj->ni", Phi, ref_states[:-1]) - Gam * ref_commands[:, None]
        self.Phi, self.Gamma, self.offsets = Phi, Gam, d
        G = np.zeros((n + 1, 5, n))
        for j in range(n):
            G[j + 1, :, :j] = Phi[j] @ G[j, :, :j]
            G[j + 1, :, j] = Gam[j]
        self._G = G
        self._condense(columns)

    def _condense(self, columns):
        """Ψ(j,k) (N+1, columns, 5, 5) and f(j,k) (N+1, columns, 5) for k < ``columns`` from the
        flow maps: a solve from tick k needs column k (the nominal's iterates column 0 alone)."""
        n, Phi, d = self.num_ticks, self.Phi, self.offsets
        rows = np.zeros((n + 1, 5, 5 * columns))  # Ψ(j,k) in rows[j, :, 5k:5k+5]: one product
        Fd = np.zeros((n + 1, columns, 5))  # a step (the same numbers as one per k)
        eye = np.eye(5)
        rows[0, :, :5] = eye
        for j in range(n):
            k = min(j + 1, columns)
            rows[j + 1, :, : 5 * k] = Phi[j] @ rows[j, :, : 5 * k]
            if j + 1 < columns:
                rows[j + 1, :, 5 * k : 5 * k + 5] = eye
            Fd[j + 1, :k] = Fd[j, :k] @ Phi[j].T + d[j]
        self._Psi = rows.reshape(n + 1, 5, columns, 5).transpose(0, 2, 1, 3)
        self._Fd = Fd

    # ----------------------------------------------------------------------------- the model
    def _substeps(self, duration):
        dt = min(_SUBSTEP_PHASE / math.sqrt(self._dyn.wn2), self.lag / 5.0)
        return max(2, math.ceil(duration / dt - 1e-9))

    def _flow(self, x0, c, durations):
        """RK4 of ξ and of its variational equations over each interval (rows independent):
        (ξ at the end, Φ = ∂ξ_end/∂ξ_0, Γ = ∂ξ_end/∂c); the same substep count for all rows."""
        m = self._substeps(float(np.max(durations)))
        dt = (durations / m)[:, None]
        dyn = self._dyn
        b = np.zeros(5)
        b[4] = 1.0 / self.lag
        x = x0.copy()
        Phi = np.broadcast_to(np.eye(5), (len(x0), 5, 5)).copy()
        Gam = np.zeros((len(x0), 5))

        def rates(y):
            x, Phi, Gam = y
            J = dyn.jacobian(x)
            return dyn.f(x, c), J @ Phi, np.einsum("nij,nj->ni", J, Gam) + b

        return tuple(_rk4(rates, [x, Phi, Gam], [dt, dt[..., None], dt], m))

    def predict(self, xi, s0, s1, commands: Sequence[float] | Callable[[float], float]):
        """Propagate the nonlinear augmented model from time s0 to s1 ≥ s0 (s, swing-up time).

        xi: ξ(s0) = (y_Q, ẏ_Q, y_e, ẏ_e, a); commands: either a sequence indexed by tick
        (commands[k] acts on [s_k, s_k + h), s_k = D + k·h, for any k ≥ 0 the sequence covers;
        times before s_0 = D have no tick: InputError) or a callable t → c, evaluated at the
        start of each piece of [s0, s1] cut at the grid times D + k·h and held over it.
        Returns ξ(s1), by fixed-step RK4 (the linearisation's substep), split at the grid.
        """
        x = _vector(xi, 5, "xi")
        s0, s1 = _float(s0, "s0"), _float(s1, "s1")
        if not (math.isfinite(s0) and math.isfinite(s1) and s1 >= s0):
            raise InputError(f"predict needs finite s0 <= s1, got s0 = {s0}, s1 = {s1}")
        if self.model == "pendulum" and abs(x[2]) >= self.length:
            raise InputError(
                f"predict: y_e = {x[2]:.3g} m is beyond the cable length "
                f"L = {self.length:.3g} m (Eq 7)"
            )
        table = None if callable(commands) else np.asarray(commands, float).ravel()
        h, D = self.period, self.lead
        t = s0
        while t < s1 - 1e-12:
            k = math.floor((t - D) / h + 1e-9)
            end = min(s1, D + (k + 1) * h)
            if table is None:
                c = float(commands(t))
            else:
                if not 0 <= k < table.size:
                    raise InputError(
                        f"predict: no command for tick {k} (t = {t:.4g} s); the "
                        f"schedule covers ticks 0 to {table.size - 1}"
                    )
                c = table[k]
            x = self._propagate(x, c, end - t)
            t = end
        return x

    def _propagate(self, x, c, duration, m=None):
        """ξ after ``duration`` s under the command c, by m classic RK4 steps (on floats: one
        state, where numpy's per-call cost would be most of it)."""
        m = self._substeps(duration) if m is None else m
        rates = self._dyn.float_rates
        c = float(c)

        def f(s):
            return rates(s[1], s[2], s[3], s[4], c)

        return np.array(_rk4(f, [float(v) for v in x], [duration / m] * 5, m))

    def derivatives(self, xi, c):
        """ξ̇ = f(ξ, c) of the nonlinear augmented model (module docstring), ξ rows (..., 5)."""
        return self._dyn.f(np.asarray(xi, float), c)

    def nominal_command(self, k):
        """c̄_k, the nominal command of tick k (a tracker's fall-back; see ``_nominal``)."""
        return float(self.nominal_commands[self._tick(k)])

    def nominal_state(self, k):
        """ξ̄_k, the nominal's state at grid point k in 0 … N (k = 0: the plan's state at D
        with a = ÿ_r(D))."""
        if not (isinstance(k, (int, np.integer)) and 0 <= k <= self.num_ticks):
            raise InputError(f"grid point {k!r} out of range 0 to {self.num_ticks}")
        return self.nominal_states[k].copy()

    def _tick(self, k):
        if not (isinstance(k, (int, np.integer)) and 0 <= k < self.num_ticks):
            raise InputError(f"tick {k!r} out of range 0 to {self.num_ticks - 1}")
        return int(k)

    # ----------------------------------------------------------------------------- the QP
    def _affine(self, k, xi):
        """Free response f_j = Ψ(j,k) ξ_k + f(j,k) for j = k … N (rows), and G(j, k:)."""
        free = (self._Psi[k:, k].reshape(-1, 5) @ xi).reshape(-1, 5) + self._Fd[k:, k]
        return free, self._G[k:, :, k:]

    def _set_cuts(self, k, free, G):
        """Write the pool's rows for the cuts in self._cuts, re-expressed at tick k."""
        n = self.num_ticks
        A = np.zeros((MAX_CUTS, n))
        lo, hi = np.full(MAX_CUTS, -np.inf), np.full(MAX_CUTS, np.inf)
        if self._cuts:
            j, i = np.array(self._cuts).T
            rows = len(self._cuts)
            A[:rows, k:] = G[j - k, i]
            lo[:rows] = self.x_min[i] - free[j - k, i]
            hi[:rows] = self.x_max[i] - free[j - k, i]
        self._cut_binding.evaluator().UpdateCoefficients(A, lo, hi)

    def _new_cuts(self, k, states):
        """(j, i) of the peaks (local maxima over the grid) of the excess over bound i at
        points k < j < N where it is > BOUND_TOLERANCE; [] if no bound is broken. One row per
        broken arc and round: the optimum usually touches a bound at a few points only."""
        x = states[1:-1, :4]  # grid points k+1 … N−1
        excess = np.maximum(x - self.x_max, self.x_min - x)
        if not excess.size or excess.max() <= BOUND_TOLERANCE:
            return []
        padded = np.pad(excess, ((1, 1), (0, 0)), constant_values=-np.inf)
        peak = (excess > BOUND_TOLERANCE) & (excess >= padded[:-2]) & (excess > padded[2:])
        have = set(self._cuts)
        rows, components = np.nonzero(peak)
        return [cut for cut in zip((k + 1 + rows).tolist(), components.tolist()) if cut not in have]

    def _response(self, k, commands):
        """Σ_{k≤i<j} G(j,i) c_i for j = k … N (rows): one matrix-vector product, G(j, a, i)
        read as the matrix of rows (j, a)."""
        n = self.num_ticks
        return (self._G.reshape(-1, n)[5 * k :, k:] @ commands).reshape(-1, 5)

    def _set_terminal(self):
        """The terminal rows of this call (``solve``) in the program, once it goes to the solver."""
        k, rows, target = self._terminal_rows
        A = np.zeros((4, self.num_ticks))
        A[:, k:] = rows
        self._terminal.evaluator().UpdateCoefficients(A, target)

    def _closed_form(self, k, target):
        """min Σ_{i≥k} w_i c_i² subject to the terminal rows A_k c = ``target`` alone (no bound
        active): c = W⁻¹A_kᵀ λ with (A_k W⁻¹ A_kᵀ) λ = target, the 4×4 matrices of every k
        summed once per linearisation (backwards over the columns a_i of G(N, ·)). Returns
        (c, Σ_i G(j,i) c_i for j = k … N) or None where that matrix is singular; the response
        is H_k λ with H_k = Σ_{i≥k} G(·,i) ⊗ W⁻¹a_i, kept from the last call's k (a flight's
        ticks come in order: one column less each)."""
        kkt = self._kkt
        if kkt is None or kkt["G"] is not self._G:
            columns = self._G[-1, :4].T  # a_i, rows i = 0 … N−1
            scaled = columns / self._weight[:, None]
            outer = np.einsum("ia,ib->iab", scaled, columns)
            gram = np.cumsum(outer[::-1], axis=0)[::-1]
            try:  # (the last few ticks have fewer than four commands left: singular)
                inverse = np.linalg.inv(gram[:-4])
            except np.linalg.LinAlgError:
                inverse = None
            kkt = self._kkt = {
                "G": self._G,
                "scaled": scaled,
                "k": None,
                "H": None,
                "gram": gram,
                "inverse": inverse,
            }
        if kkt["inverse"] is not None and k < len(kkt["inverse"]):
            multipliers = kkt["inverse"][k] @ target
        else:
            try:
                multipliers = np.linalg.solve(kkt["gram"][k], target)
            except np.linalg.LinAlgError:  # fewer than four independent rows: the solver's
                return None  # word
        scaled, G = kkt["scaled"], self._G.reshape(-1, self.num_ticks)
        if kkt["k"] is None or k < kkt["k"]:
            kkt["H"] = G[:, k:] @ scaled[k:]
        elif k > kkt["k"]:
            kkt["H"] -= G[:, kkt["k"] : k] @ scaled[kkt["k"] : k]
        kkt["k"] = k
        return scaled[k:] @ multipliers, (kkt["H"][5 * k :] @ multipliers).reshape(-1, 5)

    def _set_box(self):
        """|c_i| ≤ u_max on the commands in the box's active set, ±inf (not passed) elsewhere."""
        if self._box_set is not None and np.array_equal(self._box_set, self._limited):
            return
        hi = np.where(self._limited, self.u_max, np.inf)
        self._box.evaluator().set_bounds(-hi, hi)
        self._box_set = self._limited.copy()

    def _drop_slack_cuts(self, k, states):
        """Forget the pool's cuts with a slack over SLACK_DROP at the optimum (inactive there,
        so the optimum is unchanged; they come back if they are broken again)."""
        if not self._cuts:
            return
        j, i = np.array(self._cuts).T
        x = states[j - k, i]
        slack = np.minimum(x - self.x_min[i], self.x_max[i] - x)
        self._cuts = [cut for cut, s in zip(self._cuts, slack) if s <= SLACK_DROP]

    def solve(self, k, xi) -> ReplanResult:
        """Re-solve from ξ_k = xi (5-vector at s_k) for c_k … c_{N−1}; never raises for an
        infeasible or failed solve (success=False and the solver's status instead).
        Bad arguments (k outside 0 … N−1, xi not 5 finite numbers) raise InputError."""
        start = time.perf_counter()
        k = self._tick(k)
        xi = _vector(xi, 5, "xi")
        n = self.num_ticks
        free, G = self._affine(k, xi)
        target = self.xf - free[-1, :4]
        self._terminal_rows = (k, G[-1, :4], target)  # set when Clarabel runs
        self._cuts = [cut for cut in self._cuts if cut[0] > k]
        self._limited[:k] = False
        status, success, rounds = "not solved", False, 0
        commands, states = np.full(n - k, np.nan), np.full((n - k + 1, 5), np.nan)
        muted, solver_ran = contextlib.ExitStack(), False  # Drake's notes muted once it runs
        try:
            for rounds in range(1, MAX_ROUNDS + 1):
                closed = (
                    self._closed_form(k, target)
                    if rounds == 1 and not self._cuts and not self._limited[k:].any()
                    else None
                )
                if closed is not None:
                    (commands, response), status = closed, "Solved (closed form)"
                else:
                    if not solver_ran:
                        muted.enter_context(drake_notes_muted())
                        solver_ran = True
                        self._set_terminal()
                    self._set_cuts(k, free, G)
                    self._set_box()
                    result = self._result
                    for options in self._options:
                        self._solver.Solve(self.prog, None, options, result)
                        if result.is_success():
                            break
                    status = solution_status(result)
                    if not result.is_success():
                        break
                    commands = result.GetSolution(self._c)[k:]
                    response = self._response(k, commands)
                states = free + response
                new = self._new_cuts(k, states)
                over = np.abs(commands) > self.u_max + BOUND_TOLERANCE
                if not new and not np.any(over):
                    success = True
                    self._drop_slack_cuts(k, states)
                    self._limited[k:] &= np.abs(commands) >= (1 - SLACK_DROP_U) * self.u_max
                    break
                self._limited[k:] |= over
                if len(self._cuts) + len(new) > MAX_CUTS:  # keep the newest
                    self._cuts = (self._cuts + new)[-MAX_CUTS:]
                else:
                    self._cuts += new
            else:
                excess = np.max(
                    np.maximum(states[1:-1, :4] - self.x_max, self.x_min - states[1:-1, :4]),
                    initial=0.0,
                )
                status = (
                    f"{status}; a state bound is still broken by {excess:.3g} after "
                    f"{MAX_ROUNDS} rounds"
                )
        except RuntimeError as e:  # a solver refusing the numbers: report, do not raise
            status = f"solver error: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
            success = False
        finally:
            muted.close()
        cost = float(np.sum(self.durations[k:] * commands**2))
        return ReplanResult(
            success=success,
            commands=commands,
            states=states,
            times=self.grid[k:].copy(),
            cost=cost,
            solve_time_s=time.perf_counter() - start,
            status=f"{status} ({rounds} round{'s' if rounds != 1 else ''}, {len(self._cuts)} cuts)",
            rounds=rounds,
            cuts=len(self._cuts),
        )
