"""The outer position loop of paper Eq 18–20, running on the desktop at the command rate.

    ÿ_des = ÿ_r + K_p,y (y_r − y_Q) + K_d,y (ẏ_r − ẏ_Q)          (Eq 18)
    z̈_des =       K_p,z (z_r − z_Q) + K_d,z (0 − ż_Q)            (Eq 19, planar: no x)
    F_des = m (g + z̈_des),   φ_des = −ÿ_des / g                  (Eq 20, ψ_r = 0, K_p,φ = 1)
with m the total mass of quad and load (the vehicle lifts both). The quad's position and velocity
come from the motion-capture estimate, as in the paper. The command is held between updates.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["PositionPD"]


class PositionPD(LeafSystem):
    """Ports: ``estimate`` (y_Q, z_Q, y_P, z_P and their rates, 8), ``reference``
    (y_r, ẏ_r, ÿ_r, z_r) in; ``command`` (F_des, φ_des) out, updated at the link rate."""

    def __init__(self, world):
        super().__init__()
        self.period = 1.0 / world.command_link.rate_hz
        self._gains = world.gains
        self._m, self._g = world.total_mass, world.gravity
        self._estimate = self.DeclareVectorInputPort("estimate", 8)
        self._reference = self.DeclareVectorInputPort("reference", 4)
        state = self.DeclareDiscreteState(BasicVector(self.command(0.0, 0.0)))
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        self.DeclareStateOutputPort("command", state)

    def desired_acceleration(self, estimate, reference):
        """(ÿ_des, z̈_des) of Eq 18–19."""
        y, z, _, _, yd, zd, _, _ = estimate
        y_r, yd_r, ydd_r, z_r = reference
        k = self._gains
        return (ydd_r + k.kp_y * (y_r - y) + k.kd_y * (yd_r - yd),
                k.kp_z * (z_r - z) - k.kd_z * zd)

    def command(self, ydd_des, zdd_des):
        """(F_des, φ_des) of Eq 20."""
        return np.array([self._m * (self._g + zdd_des), -ydd_des / self._g])

    def _update(self, context, discrete_state):
        acc = self.desired_acceleration(self._estimate.Eval(context), self._reference.Eval(context))
        discrete_state.get_mutable_vector().SetFromVector(self.command(*acc))
