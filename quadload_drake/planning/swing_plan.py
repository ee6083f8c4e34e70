"""A planned swing-up (``SwingPlan``): its Drake trajectories, its cost and its checks, read as a
:class:`~quadload_drake.planning.setpoints.Plan` (set-points, predicted y_e, LOES state).

Design notes: docs/planning.md#how-a-plan-is-made.
"""

import dataclasses
import functools
import math

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from quadload_drake.common.errors import InputError
from quadload_drake.common.tables import table_csv
from quadload_drake.planning.pendulum import simulate_pendulum, to_loes_state
from quadload_drake.planning.setpoints import COLUMNS as SETPOINT_COLUMNS
from quadload_drake.planning.spec import SwingSpec

__all__ = ["SwingPlan", "knot_trajectories"]


def knot_trajectories(times, states, derivatives, inputs):
    """The collocation trajectory through its knots, as Drake's ``ReconstructStateTrajectory``
    and ``ReconstructInputTrajectory`` give it: the cubic Hermite state through (x_k, ẋ_k) and
    the first-order-hold input (the same numbers give the same trajectories, bit for bit)."""
    times, inputs = np.asarray(times, float), np.asarray(inputs, float)
    return (
        PiecewisePolynomial.CubicHermite(
            times, np.asarray(states, float), np.asarray(derivatives, float)
        ),
        PiecewisePolynomial.FirstOrderHold(times, inputs[None]),
    )


@dataclasses.dataclass
class SwingPlan:
    """A planned swing-up (a :class:`~quadload_drake.planning.setpoints.Plan`): Drake
    trajectories, the true cost and checks against physics.

    ``state_trajectory`` is in the model's state ((y_Q, ẏ_Q, y_e, ẏ_e) for the LOES,
    (y_Q, ẏ_Q, θ, θ̇) for the pendulum); ``input_trajectory`` is ÿ_Q, first-order hold.
    ``method`` is how ``solver`` was used: "QP" (one convex program and its cuts), "SCP"
    (sequential convex programming, ``iterations`` QPs, ``converged`` or not) or "NLP".
    ``terminal_error`` (x(t_F) − x_F, LOES coordinates) and ``max_bound_violation`` come from
    simulating the planning model on a 1 ms grid (the LOES exactly, Eq 7 by RK5);
    ``pendulum_miss`` is x(t_F) − x_F for the same input through Eq 7 (simulated when first
    asked for on a LOES plan). ``knot_points`` are the trajectories' knots (times, states,
    state derivatives, inputs: ``knot_trajectories``), what a mission file keeps.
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
    knot_points: tuple = dataclasses.field(default=None, repr=False)

    @functools.cached_property
    def eq7_response(self):
        """(t, X): the plan's input through Eq 7 (``simulate_pendulum``); None if x0 is beyond
        the cable."""
        try:
            return simulate_pendulum(
                self.loes, self.input_trajectory, self.spec.x0, self.pendulum_length
            )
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
        """(t clamped, LOES state rows). One time (a number, as a flight's systems ask) takes
        the trajectory's own ``value``: the same numbers, without numpy's per-call cost."""
        if np.ndim(t) == 0:
            t = min(max(float(t), 0.0), self.tf)
            x = self.state_trajectory.value(t)
        else:
            t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.tf)
            x = self.state_trajectory.vector_values(t)
        if self.model == "pendulum":
            x = to_loes_state(x, self.pendulum_length)
        return t, x

    def reference(self, t):
        """(y_r, ẏ_r, ÿ_r) at t (clamped to [0, t_F]): the quadrotor setpoints of Eq 18."""
        t, x = self._loes_state(t)
        u = (
            self.input_trajectory.value(t)
            if np.ndim(t) == 0
            else self.input_trajectory.vector_values(t)
        )
        return x[0], x[1], u[0]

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

    def setpoints_csv(self, rate_hz=50.0, z_r=None) -> str:
        """The 50 Hz setpoint stream a lab sends its controller, as CSV; with ``z_r`` (m, the
        cruise altitude) a column ``z_r`` after ``ydd_r``."""
        columns = dict(zip(SETPOINT_COLUMNS, self.setpoints(rate_hz).T))
        if z_r is not None:
            columns = {
                **dict(list(columns.items())[:4]),
                "z_r": np.full(len(columns["t"]), z_r),
                "y_e_pred": columns["y_e_pred"],
            }
        return table_csv(columns, digits=9)

    def summary(self) -> dict:
        """JSON-ready numbers of the plan."""

        def floats(v):
            return None if v is None else [float(a) for a in v]

        return {
            "success": True,
            "model": self.model,
            "solver": self.solver,
            "method": self.method,
            "scp_iterations": self.iterations,
            "converged": self.converged,
            "status": self.status,
            "program_type": self.program_type,
            "y0": float(self.spec.x0[0]),
            "tf": self.tf,
            "knots": self.knots,
            "cost": self.cost,
            "objective": self.objective,
            "solve_time_s": self.solve_time_s,
            "build_time_s": self.build_time_s,
            "refinement_cuts": self.cuts,
            "terminal_error": None
            if self.terminal_error is None
            else float(np.max(np.abs(self.terminal_error))),
            "terminal_error_vector": floats(self.terminal_error),
            "max_bound_violation": self.max_bound_violation,
            "pendulum_length": self.pendulum_length,
            "pendulum_miss": floats(self.pendulum_miss)
            if self.terminal_error is not None
            else None,
            "tf_sweep": [[float(t), float(j)] for t, j in self.tf_sweep],
        }
