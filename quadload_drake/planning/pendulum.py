"""The nonlinear planar pendulum of paper Eq 7 (z_Q fixed), matched to a LOES.

State (y_Q, ẏ_Q, θ, θ̇), input u = ÿ_Q, load offset y_e = L sin θ (y_e = y_P − y_Q, y forward):

    L θ̈ = −ω_n² L sin θ − 2ζω_n L θ̇ + K u cos θ.

With K = −1, ω_n² = g/L and ζ = 0 this is Eq 7 exactly (in θ instead of y_e, which avoids its
singularity at |y_e| = L); its linearisation at hover is the LOES of Eq 9 for any L, so the
difference between the two is the large-swing nonlinearity alone. By default L = L_eff = g/ω_n².

The one home of Eq 7: ``swing_acceleration`` (θ̈, the planner's and the slack phase's) and
``load_acceleration_for`` (the same pendulum in y_e, the re-solve's), each with its Jacobian.

Design notes: docs/planning.md#how-a-plan-is-made.
"""

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import MakeVectorContinuousVariable, Variable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import SymbolicVectorSystem, TrajectorySource
from pydrake.systems.scalar_conversion import TemplateSystem

from quadload_drake.common.errors import Infeasible, InputError

__all__ = [
    "Pendulum",
    "Pendulum_",
    "pendulum_for",
    "simulate_pendulum",
    "swing_acceleration",
    "load_acceleration_for",
    "load_acceleration_jacobian",
    "to_loes_state",
    "from_loes_state",
]


def swing_acceleration(theta, theta_dot, u, length, wn, zeta, K, sin=np.sin, cos=np.cos):
    """θ̈ of Eq 7 matched to a LOES: (−ω_n² L sin θ − 2ζω_n L θ̇ + K u cos θ) / L, for float,
    AutoDiffXd or symbolic arguments (``sin``, ``cos``: the scalar type's)."""
    return -(wn**2) * sin(theta) - 2 * zeta * wn * theta_dot + K / length * cos(theta) * u


def load_acceleration_for(length, wn, zeta, K, sqrt=np.sqrt):
    """ÿ_e(y_e, ẏ_e, u) of the same pendulum in y_e = L sin θ (ẏ_e = L cos θ θ̇, ÿ_e =
    L cos θ θ̈ − L sin θ θ̇²), as a function of those three:

        ÿ_e = −ω_n² y_e cos θ − 2ζω_n ẏ_e + K u cos²θ − y_e ẏ_e² / (L² cos²θ),
        cos θ = √(1 − y_e²/L²),

    for float, array or AutoDiffXd arguments (``sqrt``: the scalar type's); NaN (numpy) or
    ValueError/ZeroDivisionError (``math.sqrt``) where |y_e| ≥ L, beyond the cable."""
    wn2, damp, L2 = wn**2, 2 * zeta * wn, length**2

    def load_acceleration(y_e, y_e_dot, u):
        q = 1.0 - y_e * y_e / L2  # cos²θ
        return (
            -wn2 * y_e * sqrt(q) - damp * y_e_dot + K * u * q - y_e * y_e_dot * y_e_dot / (L2 * q)
        )

    return load_acceleration


def load_acceleration_jacobian(y_e, y_e_dot, u, length, wn, zeta, K):
    """(∂ÿ_e/∂y_e, ∂ÿ_e/∂ẏ_e, ∂ÿ_e/∂u) of ``load_acceleration_for``'s ÿ_e (floats or arrays)."""
    L2 = length**2
    q = 1.0 - y_e * y_e / L2
    r = np.sqrt(q)
    return (
        (
            -(wn**2) * (r - y_e * y_e / (L2 * r))
            - 2 * K * u * y_e / L2
            - y_e_dot * y_e_dot * (q + 2 * y_e * y_e / L2) / (L2 * q * q)
        ),
        -(2 * zeta * wn) - 2 * y_e * y_e_dot / (L2 * q),
        K * q,
    )


def to_loes_state(x, length):
    """(y_Q, ẏ_Q, θ, θ̇) → (y_Q, ẏ_Q, y_e, ẏ_e); works on columns of a 4×n array too."""
    x = np.array(x)  # (a copy, filled in place: cheaper than stacking four new rows)
    x[2], x[3] = length * np.sin(x[2]), length * np.cos(x[2]) * x[3]
    return x


def from_loes_state(x, length):
    """(y_Q, ẏ_Q, y_e, ẏ_e) → (y_Q, ẏ_Q, θ, θ̇); :class:`Infeasible` if |y_e| ≥ L (beyond the
    cable)."""
    ratio = np.asarray(x[2], dtype=float) / length
    if np.any(np.abs(ratio) >= 1):
        raise Infeasible(
            f"infeasible: a load offset y_e = {np.max(np.abs(x[2])):.3g} m is beyond "
            f"the pendulum's reach L = {length:.3g} m (Eq 7)"
        )
    theta = np.arcsin(ratio)
    return np.array([x[0], x[1], theta, x[3] / (length * np.cos(theta))])


@TemplateSystem.define("Pendulum_", T_list=(float, AutoDiffXd))
def Pendulum_(T):

    class Impl(LeafSystem_[T]):
        """Eq 7 as a Drake system: input ``y_Q_ddot``, outputs ``state`` and ``loes_state``."""

        def _construct(self, length, wn, zeta, K, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.length, self.wn, self.zeta, self.K = length, wn, zeta, K
            self._u = self.DeclareVectorInputPort("y_Q_ddot", 1)
            state = self.DeclareContinuousState(4)
            self.DeclareStateOutputPort("state", state)
            self.DeclareVectorOutputPort(
                "loes_state",
                4,
                self._calc_loes_state,
                prerequisites_of_calc={self.all_state_ticket()},
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.length, other.wn, other.zeta, other.K, converter=converter)

        def derivatives(self, x, u):
            """ẋ of the state x for the input u (float or AutoDiffXd)."""
            theta_ddot = swing_acceleration(x[2], x[3], u, self.length, self.wn, self.zeta, self.K)
            return np.array([x[1], u, x[3], theta_ddot])

        def jacobian(self, x, u):
            """∂ẋ/∂(x, u) at the columns of x (4 × n) and u (n): an (n, 4, 5) array."""
            x, u = np.asarray(x, float).reshape(4, -1), np.asarray(u, float).ravel()
            J = np.zeros((u.size, 4, 5))
            J[:, 0, 1] = J[:, 1, 4] = J[:, 2, 3] = 1.0
            J[:, 3, 2] = -(self.wn**2) * np.cos(x[2]) - self.K / self.length * np.sin(x[2]) * u
            J[:, 3, 3] = -2 * self.zeta * self.wn
            J[:, 3, 4] = self.K / self.length * np.cos(x[2])
            return J

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self._u.Eval(context)[0]
            derivatives.get_mutable_vector().SetFromVector(self.derivatives(x, u))

        def _calc_loes_state(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetFromVector(to_loes_state(x, self.length))

    return Impl


Pendulum = Pendulum_[None]


def pendulum_for(loes, length=None):
    """The pendulum whose linearisation is ``loes``; L defaults to L_eff = g/ω_n² (Eq 7)."""
    if loes.b1 != 0:
        raise InputError(f"the pendulum of Eq 7 has no numerator zero; the LOES has b1 = {loes.b1}")
    length = loes.pendulum_length if length is None else float(length)
    system = Pendulum(length, loes.wn, loes.zeta, loes.K)
    system.set_name("pendulum")
    return system


def simulate_pendulum(loes, input_trajectory, x0_loes, length=None, max_step=1e-3, accuracy=1e-10):
    """Integrate Eq 7 (``pendulum_for(loes, length)``) under ``input_trajectory`` from the
    LOES-coordinate state ``x0_loes``, with Drake's error-controlled RK5 on the same ẋ as a
    ``SymbolicVectorSystem`` (evaluated in C++).

    Returns (t, X): X the (y_Q, ẏ_Q, y_e, ẏ_e) every ≤ ``max_step`` s over the input's span,
    from the integrator's dense output (the last column is the integrated state at t_F).
    """
    pendulum = pendulum_for(loes, length)
    x, u = MakeVectorContinuousVariable(4, "x"), Variable("u")
    with np.errstate(invalid="ignore"):  # numpy's float check misreads symbolic sin and cos
        dynamics = pendulum.derivatives(x, u)
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(input_trajectory))
    plant = builder.AddSystem(SymbolicVectorSystem(state=x, input=[u], output=x, dynamics=dynamics))
    builder.Connect(source.get_output_port(), plant.get_input_port())
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta5", accuracy=accuracy, use_error_control=True
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant_context.SetContinuousState(from_loes_state(np.asarray(x0_loes, float), pendulum.length))
    t0, tf = input_trajectory.start_time(), input_trajectory.end_time()
    context.SetTime(t0)
    simulator.Initialize()
    integrator = simulator.get_mutable_integrator()
    integrator.StartDenseIntegration()
    simulator.AdvanceTo(tf)
    dense = integrator.StopDenseIntegration()
    t = np.linspace(t0, tf, math.ceil((tf - t0) / max_step - 1e-9) + 1)
    X = dense.vector_values(t[:-1])
    X = np.column_stack([X, plant_context.get_continuous_state_vector().CopyToVector()])
    return t, to_loes_state(X, pendulum.length)
