"""The outer position loop of paper Eq 18–20, running on the desktop at the command rate.

    ÿ_des = ÿ_r + K_p,y (y_r − y_Q) + K_d,y (ẏ_r − ẏ_Q)          (Eq 18)
    z̈_des =       K_p,z (z_r − z_Q) + K_d,z (0 − ż_Q)            (Eq 19, planar: no x)
    F_des = m (g + z̈_des),   φ_des = −ÿ_des / g                  (Eq 20, ψ_r = 0, K_p,φ = 1)
with m the total mass of quad and load (the vehicle lifts both; the lab's weighed masses). The
quad's position and velocity come from the motion-capture estimate, as in the paper. The command
is held between updates.

Two extensions, both off by default (then the law is exactly Eq 18–20):
- ``feedback`` input (k_y, k_ẏ, k_e, k_ė, y_e_r, ẏ_e_r): Eq 18 with scheduled gains and the
  load's offset in the feedback, ÿ_des = ÿ_r + k_y(y_r − y) + k_ẏ(ẏ_r − ẏ) + k_e(y_e_r − y_e)
  + k_ė(ẏ_e_r − ẏ_e) — a time-varying LQR on the LOES state when the gains come from one.
- ``cable_feedforward``: the thrust also cancels the cable's pull, estimated from the measured
  load: T̂ = m_P (g cos θ + L θ̇²) along the cable, so F·b = M(a_des + g e_z) − T̂ e_r with the
  quad's own mass M, and (F, φ) follow from that vector exactly instead of Eq 20's small angle.

Design notes: docs/method.md#the-flight-diagram.
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from quadload_drake.systems.motion_capture import Estimate

__all__ = ["PositionPD", "COMMAND_OFFSET_S"]

COMMAND_OFFSET_S = 0.002  # s: the command is computed and sent this long after a capture frame,
# after the mode switcher's decision of the same tick (1 ms after it)


class PositionPD(LeafSystem):
    """Ports: ``estimate`` (y_Q, z_Q, y_P, z_P and their rates, 8), ``reference``
    (y_r, ẏ_r, ÿ_r, z_r), optional ``feedback`` (6, see module) in; ``command`` (F_des, φ_des)
    out, updated at the link rate."""

    def __init__(self, world, cable_feedforward=False):
        super().__init__()
        self.period = 1.0 / world.command_link.rate_hz
        self.cable_feedforward = cable_feedforward
        self._gains = world.gains
        self._m, self._g = world.total_mass, world.gravity
        self._m_quad, self._m_load = world.quadrotor.mass, world.load.mass
        self._estimate = self.DeclareVectorInputPort("estimate", 8)
        self._reference = self.DeclareVectorInputPort("reference", 4)
        self._feedback = self.DeclareVectorInputPort("feedback", 6)
        state = self.DeclareDiscreteState(BasicVector(self.command(0.0, 0.0)))
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, COMMAND_OFFSET_S, self._update)
        self.DeclareStateOutputPort("command", state)

    def desired_acceleration(self, estimate, reference, feedback=None):
        """(ÿ_des, z̈_des) of Eq 18–19 (with the ``feedback`` extension when given)."""
        e = Estimate(estimate)
        y, z, y_p, yd, zd, yd_p = e.y_Q, e.z_Q, e.y_P, e.yd_Q, e.zd_Q, e.yd_P
        y_r, yd_r, ydd_r, z_r = reference
        k = self._gains
        zdd = k.kp_z * (z_r - z) - k.kd_z * zd
        if feedback is None:
            return ydd_r + k.kp_y * (y_r - y) + k.kd_y * (yd_r - yd), zdd
        k_y, k_yd, k_e, k_ed, y_e_r, yd_e_r = feedback
        return (
            ydd_r
            + k_y * (y_r - y)
            + k_yd * (yd_r - yd)
            + k_e * (y_e_r - (y_p - y))
            + k_ed * (yd_e_r - (yd_p - yd)),
            zdd,
        )

    def command(self, ydd_des, zdd_des, estimate=None):
        """(F_des, φ_des): Eq 20, or the exact thrust vector with the cable's pull cancelled."""
        if not self.cable_feedforward:
            return np.array([self._m * (self._g + zdd_des), -ydd_des / self._g])
        f_y, f_z = self._m_quad * ydd_des, self._m_quad * (self._g + zdd_des)
        if estimate is None:  # hover: the cable hangs straight down and carries the load's weight
            f_z += self._m_load * self._g
        else:
            e = Estimate(estimate)
            dy, dz = e.y_P - e.y_Q, e.z_P - e.z_Q
            yd, zd, yd_p, zd_p = e.yd_Q, e.zd_Q, e.yd_P, e.zd_P
            length = math.sqrt(dy * dy + dz * dz)
            e_y, e_z = dy / length, dz / length  # unit vector quad → load
            v_t = (yd_p - yd) * e_z - (zd_p - zd) * e_y  # relative swing speed
            tension = self._m_load * max(self._g * -e_z + v_t * v_t / length, 0.0)
            f_y -= tension * e_y
            f_z -= tension * e_z
        return np.array([math.hypot(f_y, f_z), -math.atan2(f_y, f_z)])

    def _update(self, context, discrete_state):
        estimate = self._estimate.Eval(context)
        feedback = self._feedback.Eval(context) if self._feedback.HasValue(context) else None
        acc = self.desired_acceleration(estimate, self._reference.Eval(context), feedback)
        discrete_state.get_mutable_vector().SetFromVector(self.command(*acc, estimate))
