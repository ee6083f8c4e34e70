"""The vehicle's command input in a flight split between two diagrams (``desktop.fly_split``).

In one diagram the outer PD's new command is read by the link's update at a later instant, and
an update at the PD's own instant still reads the command before it (Drake computes every
update of an instant from the state before them). Here the command arrives from the other
diagram: the hold outputs the command in force, and the next one only after its instant
``since``, so that the vehicle's updates at that instant read the one before, as in one diagram.

Design notes: docs/desktop.md.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["CommandHold"]


class CommandHold(LeafSystem):
    """Output ``command`` (F_des, φ_des): the parameter's ``before`` at times t ≤ ``since``,
    ``after`` at t > ``since`` (parameter: before (2), after (2), since); ``send`` sets it."""

    def __init__(self, command):
        super().__init__()
        self._held = self.DeclareNumericParameter(BasicVector(np.r_[command, command, 0.0]))
        self.DeclareVectorOutputPort(
            "command", 2, self._calc_command, {self.time_ticket(), self.all_parameters_ticket()}
        )

    def send(self, context, command, since):
        """From ``since`` on (after that instant's updates), ``command`` (this system's context)."""
        context.get_mutable_numeric_parameter(0).SetFromVector(
            np.r_[self._in_force(context), command[:2], since]
        )

    def _in_force(self, context):
        """The command acting now: the one sent, once past its instant, else the one before."""
        held = context.get_numeric_parameter(0).get_value()
        return held[2:4] if context.get_time() > held[4] else held[:2]

    def _calc_command(self, context, output):
        output.SetFromVector(self._in_force(context))
