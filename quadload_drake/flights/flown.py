"""The flown trajectory of a flight's plant between the integrator's steps, from a per-step log.

Three ``VectorLogSink``s publish at every integrator step (Drake's C++ loggers, no Python in the
loop): the plant's state, its input (the onboard loop's held thrust and torque) and its cable
mode. A step's entry is logged at its end, before the updates of that instant, so entry j holds
the state reached at t_j and the input and mode that acted over (t_(j−1), t_j]. The state at
t in that step is the integrator's own single step from the step's start to t: the plant alone,
its input fixed, stepped by a Simulator with the flight's integrator (what a witness function's
isolation would have flown). The start of a step is the previous entry, after the cable's jerk
where the slack cable reached its length there (``PlanarQuadrotorLoad.cable_jerk``, the only
jump of the state).

Design notes: docs/method.md#clearance.
"""

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import TriggerType
from pydrake.systems.primitives import LogVectorOutput

from quadload_drake.flights.vehicle import configure
from quadload_drake.geometry.clearance import flown_clearance
from quadload_drake.systems.plant import SLACK

__all__ = ["add_step_log", "FlownTrajectory", "FlownReferee"]


def add_step_log(builder, plant, thrust_port):
    """Per-step loggers of the plant's state, its input ``thrust_port`` and its cable mode:
    ``(state_log, input_log, mode_log)``."""
    logs = []
    for port, name in (
        (plant.GetOutputPort("state"), "step_state_log"),
        (thrust_port, "step_input_log"),
        (plant.GetOutputPort("cable_mode"), "step_mode_log"),
    ):
        logger = LogVectorOutput(port, builder, {TriggerType.kPerStep})
        logger.set_name(name)
        logs.append(logger)
    return tuple(logs)


class FlownTrajectory:
    """The plant's trajectory between its logged steps (module docstring). ``times`` (n),
    ``states`` (n × 10) are the logged step ends; ``start(j)`` is the state at the start of step
    j (from t_(j−1) to t_j, j ≥ 1) and ``at(j, t)`` the state at t in it."""

    def __init__(self, plant, logs, root_context):
        state, thrust, mode = (log.FindLog(root_context) for log in logs)
        self.times = state.sample_times().copy()
        self.states = state.data().T.copy()
        self._inputs = thrust.data().T
        self._modes = mode.data()[0]
        self._plant = plant
        self._length = plant.world.cable.length
        self._simulator = Simulator(plant)
        configure(self._simulator, plant.world)
        self._context = self._simulator.get_mutable_context()

    def jumped(self, j):
        """Whether the state jumps at entry j: the cable, slack over the step that ended there,
        reached its length (its witness ends a step only there)."""
        return self._modes[j] == SLACK and self.states[j, 4] >= self._length

    def start(self, j):
        x = self.states[j - 1].copy()
        return self._plant.cable_jerk(x) if j > 1 and self.jumped(j - 1) else x

    def at(self, j, t, start=None):
        """The state at time t in step j (t_(j−1) ≤ t ≤ t_j): one integrator step from its start
        (``start``: that state, when the caller has it)."""
        t0 = self.times[j - 1]
        if t <= t0:
            return self.start(j) if start is None else start
        context = self._context
        context.SetTime(t0)
        context.SetContinuousState(self.start(j) if start is None else start)
        context.SetDiscreteState(np.array([self._modes[j]]))
        self._plant.get_input_port().FixValue(context, self._inputs[j])
        self._simulator.Initialize()
        self._simulator.AdvanceTo(t)
        return context.get_continuous_state_vector().CopyToVector()


class FlownReferee:
    """The referee of a flight's clearance after it: the plant's per-step logs in the
    ``builder``'s diagram (``add_step_log``), judged on the ``world``'s wall by
    ``geometry.clearance.flown_clearance``."""

    def __init__(self, builder, world, plant, thrust_port):
        self.world, self.plant = world, plant
        self.logs = add_step_log(builder, plant, thrust_port)

    def report(self, root_context):
        """The clearance report of the flight flown into ``root_context``."""
        return flown_clearance(self.world, FlownTrajectory(self.plant, self.logs, root_context))
