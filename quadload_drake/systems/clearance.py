"""The Drake monitor of the clearance of the quad, the cable and the load to the window's wall.

The clearances and their time rates are the exact signed distances of ``geometry.clearance``
(the quad's box, the cable's segment or slack ellipse, the load's circle); the monitor watches
them between the integrator's steps with witness functions and folds them into a
``ClearanceRecord``.

Design notes: docs/method.md#clearance.
"""

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    ValueProducer,
    WitnessFunctionDirection,
)

from quadload_drake.geometry.clearance import BODIES, ClearanceRecord, ClearanceScene

__all__ = ["ClearanceMonitor"]

_WATCH = 0.3  # m: the witnesses run only while some body is this close (no body moves
# 0.3 m in one step; far from the wall the per-step fold suffices).


class ClearanceMonitor(LeafSystem):
    """Clearance of the quad, cable and load to the wall, checked continuously in time.

    Input ``state`` (the plant's 10-vector); output ``clearance`` (quad, cable, load) in m.
    Per body two witness functions: "contact" (clearance turns non-positive) and "closest
    approach" (its exact time rate turns non-negative, a local minimum), plus a per-step update
    (the ends of monotone stretches and state jumps). Each folds the current clearances into the
    abstract state, so ``report`` gives the exact minima and every contact, also between samples.
    The witnesses are functions of the plant's continuous state, isolated by the integrator: set
    ``context.SetAccuracy(...)`` on the simulator's context. Drake then isolates to 1e-2·accuracy s
    (error control; without an accuracy it raises) or 1e-2·accuracy·max step (fixed step, e.g. the
    world's runge_kutta2; without an accuracy, silently not at all: events at the step's end —
    ``ApplySimulatorConfig`` does not set it). A graze shorter than one integrator step is caught
    at its closest approach and reported with that time.
    """

    def __init__(self, world):
        super().__init__()
        self._scene = ClearanceScene(world)
        self._state = self.DeclareVectorInputPort("state", 10)
        self._evaluation = self.DeclareCacheEntry(
            "clearances and their rates",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_evaluation),
            {self._state.ticket()},
        )
        self._record = self.DeclareAbstractState(AbstractValue.Make(ClearanceRecord()))
        self.DeclareVectorOutputPort(
            "clearance", len(BODIES), self._calc_clearance, {self._state.ticket()}
        )
        self.DeclarePerStepUnrestrictedUpdateEvent(self._fold)
        fold = UnrestrictedUpdateEvent(lambda context, event, state: self._fold(context, state))
        self._witnesses = []
        for i, body in enumerate(BODIES):
            self._witnesses += [
                self.MakeWitnessFunction(
                    f"{body} contact",
                    WitnessFunctionDirection.kPositiveThenNonPositive,
                    lambda context, i=i: self._evaluation.Eval(context)[i].clearance,
                    fold,
                ),
                self.MakeWitnessFunction(
                    f"{body} closest approach",
                    WitnessFunctionDirection.kNegativeThenNonNegative,
                    lambda context, i=i: self._evaluation.Eval(context)[i].rate,
                    fold,
                ),
            ]

    def _calc_evaluation(self, context, value):
        value.set_value(self._scene.evaluate(self._state.Eval(context)))

    def _calc_clearance(self, context, output):
        output.SetFromVector([body.clearance for body in self._evaluation.Eval(context)])

    def DoGetWitnessFunctions(self, context):
        near = min(body.clearance for body in self._evaluation.Eval(context)) < _WATCH
        return self._witnesses if near else []

    def _fold(self, context, state):
        value = state.get_mutable_abstract_state(self._record)
        record = value.get_value()
        new = record.folded(context.get_time(), self._evaluation.Eval(context))
        if new is record:
            return EventStatus.DidNothing()
        value.set_value(new)
        return EventStatus.Succeeded()

    def report(self, context):
        """The monitor's findings up to the context's time (``context`` is this system's), as
        ``ClearanceRecord.report`` gives them."""
        record = context.get_abstract_state(self._record).get_value()
        return record.folded(context.get_time(), self._evaluation.Eval(context)).report()
