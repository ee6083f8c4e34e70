"""The rehearsal before take-off: the window pass flown first on the lab's own model of its vehicle.

What the lab believes (``scenario.lab``: its measured cable and wall, its weighed masses, the
datasheet's onboard loop and delays, its gains) is a world; the rehearsal builds the very flight
about to be flown — the same plan, tracker, mode switcher, estimator and stop — on a simulated
vehicle of those beliefs, with the sensors noise-free and no gust (the lab's nominal), and reads
the clearance monitor's least clearance per edge of the gap. Nothing of the truth is read.

The rehearsed flight is translation-invariant in altitude (nothing in it depends on z but the
wall), so a rehearsal at z tells the clearances at z + δ: the upper edge's minus δ, the lower
edge's plus δ. ``rehearse`` flies once at the search's altitude, moves to the altitude that
equalises the two (by at most MAX_SHIFT_M), and flies again there: that flight is the one the
verdict reads (``verdict.preflight``), against the pass margin plus
``mission.clearance_allowance_m`` (what the lab's model cannot know).
"""

import dataclasses
import math

from quadload_drake.systems.clearance import BODIES
from quadload_drake.window_flight import ReplanTracker, fly_window
from quadload_drake.world import Scenario, replace_field

__all__ = ["Rehearsal", "rehearsal_world", "rehearse", "REHEARSED_AFTER_TF_S", "MAX_SHIFT_M"]

REHEARSED_AFTER_TF_S = 2.0  # s: flown this long after t_F (stage III and the stop's start)
MAX_SHIFT_M = 0.1           # m: the balancing moves the altitude by at most this
BLIND_SHIFT_M = 0.05        # m: the move when only one edge was ever near


@dataclasses.dataclass(frozen=True)
class Rehearsal:
    """A rehearsed pass at ``z_cruise``: the least clearance (m) and its body, the least per
    edge of the gap (m; inf when no body came nearer that edge than the other), contacts, and
    the number of rehearsal flights it took."""
    z_cruise: float
    least_clearance_m: float
    body: str
    by_edge_m: dict
    contacts: int
    flights: int
    replanner: object = dataclasses.field(default=None, repr=False, compare=False)  # for reuse

    def summary(self) -> dict:
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(self)
                if field.name != "replanner"}


def rehearsal_world(lab):
    """The lab's beliefs as a world to fly: noise-free markers, no gust."""
    return replace_field(replace_field(lab, "motion_capture.noise_std", 0.0), "gust.peak_speed", 0.0)


def _fly(lab, plan, loes, z, tracker, flights, replanner):
    record = fly_window(Scenario(rehearsal_world(lab), lab), plan, loes, z, tracker,
                        duration=lab.mission.start + plan.tf + REHEARSED_AFTER_TF_S,
                        replanner=replanner)
    report = record.clearance
    least = report["min_clearance_m"]
    body = min(BODIES, key=least.get)
    return Rehearsal(float(z), float(least[body]), body, dict(report["min_clearance_by_edge_m"]),
                     len(report["contacts"]), flights, replanner)


def _balanced(rehearsal):
    """The altitude shift δ (m) that equalises the upper and lower edges' clearances."""
    lower, upper = rehearsal.by_edge_m["lower"], rehearsal.by_edge_m["upper"]
    if math.isinf(lower) and math.isinf(upper):
        return 0.0
    if math.isinf(lower) or math.isinf(upper):
        return BLIND_SHIFT_M if math.isinf(upper) else -BLIND_SHIFT_M
    return min(max(0.5 * (upper - lower), -MAX_SHIFT_M), MAX_SHIFT_M)


def rehearse(lab, plan, loes, z_cruise, tracker=None, balance=True):
    """Rehearse flying ``plan`` at ``z_cruise`` with ``tracker`` (default the mission's) on the
    lab's model; with ``balance``, at the altitude that equalises the gap's two edges (module
    docstring). Returns the :class:`Rehearsal` of the last flight; it holds the ``replan``
    tracker it built, for the flight itself to reuse."""
    tracker = tracker or lab.mission.tracker
    replanner = ReplanTracker(lab, plan, loes) if tracker == "replan" else None
    first = _fly(lab, plan, loes, z_cruise, tracker, 1, replanner)
    shift = _balanced(first) if balance else 0.0
    if abs(shift) < 1e-3:
        return first
    return _fly(lab, plan, loes, z_cruise + shift, tracker, 2, replanner)
