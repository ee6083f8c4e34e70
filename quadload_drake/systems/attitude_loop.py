"""The Hummingbird's onboard attitude loop: roll PD at its own rate, rotor mixing, saturation, lag.

Takes the outer loop's (F_des, φ_des) (paper Eq 20's output) and the IMU's (φ, φ̇); produces the
thrust and roll torque the rotors actually deliver. At each period h:
    τ_cmd = J (ω_a² (sat(φ_des) − φ) − 2 ζ_a ω_a φ̇)        (onboard PD, φ_des limited to tilt_max)
    rotors (+ layout): f_1,2 = F/4 ± τ/(2 l), f_3,4 = F/4, each clipped to [0, f_max]
    (F, τ) ← a (F, τ) + (1 − a)(Σf, l (f_1 − f_2)),  a = exp(−h/τ_m)   (first-order motor lag)
The output is the lagged (F, τ), held between updates (no direct feed-through).

Design notes: docs/method.md#the-flight-diagram.
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["HummingbirdAttitudeLoop"]


class HummingbirdAttitudeLoop(LeafSystem):
    """Discrete onboard roll loop; ports ``command`` (F_des, φ_des), ``attitude`` (φ, φ̇) in,
    ``thrust_torque`` (F, τ) out."""

    def __init__(self, world):
        super().__init__()
        q, loop = world.quadrotor, world.attitude_loop
        self.period = 1.0 / loop.rate_hz
        self._J, self._arm, self._f_max, self._tilt = (
            q.roll_inertia,
            q.arm_length,
            q.rotor_thrust_max,
            q.tilt_max,
        )
        self._kp = q.roll_inertia * loop.natural_frequency**2
        self._kd = q.roll_inertia * 2.0 * loop.damping_ratio * loop.natural_frequency
        self._lag = math.exp(-self.period / loop.motor_time_constant)
        self._command = self.DeclareVectorInputPort("command", 2)
        self._attitude = self.DeclareVectorInputPort("attitude", 2)
        hover = np.array([world.total_mass * world.gravity, 0.0])
        state = self.DeclareDiscreteState(BasicVector(hover))
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        self.DeclareStateOutputPort("thrust_torque", state)

    def rotor_limited(self, F, tau):
        """(F, τ) after mixing onto four rotors and clipping each to [0, f_max]."""
        half = tau / (2.0 * self._arm)
        quarter, f_max = F / 4.0, self._f_max
        f1 = min(max(quarter + half, 0.0), f_max)
        f2 = min(max(quarter - half, 0.0), f_max)
        f34 = min(max(quarter, 0.0), f_max)
        return f1 + f2 + 2.0 * f34, self._arm * (f1 - f2)

    def _update(self, context, discrete_state):
        F_des, phi_des = self._command.Eval(context).tolist()  # (floats: numpy's scalars cost)
        phi, phid = self._attitude.Eval(context).tolist()
        phi_des = min(max(phi_des, -self._tilt), self._tilt)
        F, tau = self.rotor_limited(F_des, self._kp * (phi_des - phi) - self._kd * phid)
        # (Drake fills discrete_state with the current state: it is updated in place.)
        x = discrete_state.get_mutable_vector().get_mutable_value()
        F_now, tau_now = x.tolist()
        lag = self._lag
        x[:] = lag * F_now + (1.0 - lag) * F, lag * tau_now + (1.0 - lag) * tau
