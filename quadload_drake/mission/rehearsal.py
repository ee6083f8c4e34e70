"""The rehearsal before take-off: the window pass flown first on the lab's own model of its vehicle.

``rehearse`` builds the very flight about to be flown (the same plan, tracker, mode switcher,
estimator and stop) on a simulated vehicle of the lab's beliefs (``scenario.lab``), noise-free
and without gust, and reads the least clearance per edge of the gap; nothing of the truth is
read. It flies once per stage-III dive (``DIVES``, then ``SLACK_DIVES`` after a planned slack
phase where the lab allows one), the flights shared until stage III
(``window_flight.fly_window_dives``), skips a dive that brings the load within
GROUND_CLEARANCE_M of the ground, keeps the gentlest dive that clears by ``enough`` (else the
best) and flies it again at the altitude that balances the two edges' clearances (the flight is
translation-invariant in altitude; the move at most ``mission.balancing_shift_max_m``). That
flight is the one the verdict reads (``verdict.preflight``). Design notes:
docs/method.md#the-rehearsal.
"""

import dataclasses
import math

import numpy as np

from quadload_drake.flights.trackers import ReplanTracker, tracker_named
from quadload_drake.flights.window_flight import event_periods, fly_window_dives
from quadload_drake.geometry.clearance import BODIES
from quadload_drake.geometry.passage import balancing_shift
from quadload_drake.systems.plant import load_position
from quadload_drake.world import Scenario, replace_field, whole_multiple

__all__ = [
    "Rehearsal",
    "rehearsal_world",
    "rehearse",
    "DIVES",
    "GROUND_CLEARANCE_M",
    "REHEARSED_AFTER_TF_S",
    "REHEARSAL_HOVER_S",
    "rehearsal_hover",
    "SLACK_DIVES",
]

REHEARSED_AFTER_TF_S = 2.0  # s: flown this long after t_F (stage III and the stop's start)
REHEARSAL_HOVER_S = 0.2  # s: stage I of a rehearsal (ten command periods at 50 Hz)
BLIND_SHIFT_M = 0.05  # m: the move when only one edge was ever near
DIVES = (0.0, 0.25, 0.5)  # m: stage-III dives a narrow gap may use, gentlest first (the
# quad sinks about a quarter of one by its crossing: the z loop's lag)
GROUND_CLEARANCE_M = 0.1  # m: a dive keeps the load this far above the ground
SLACK_DIVES = (0.25, 0.5)  # m: the dives tried with a slack phase, after the taut ones


@dataclasses.dataclass(frozen=True)
class Rehearsal:
    """A rehearsed pass at ``z_cruise`` with a stage-III ``dive_m`` (after a planned slack phase:
    ``slack``): the least clearance (m) and
    its body, the least per edge of the gap (m; inf when no body came nearer that edge than the
    other), contacts, the load's lowest point above the ground (m) and the number of rehearsal
    flights it took."""

    z_cruise: float
    dive_m: float
    least_clearance_m: float
    body: str
    by_edge_m: dict
    contacts: int
    lowest_load_m: float
    flights: int
    slack: bool = False
    replanner: object = dataclasses.field(default=None, repr=False, compare=False)  # for reuse

    def summary(self) -> dict:
        return {
            field.name: getattr(self, field.name)
            for field in dataclasses.fields(self)
            if field.name != "replanner"
        }


def rehearsal_world(lab):
    """The lab's beliefs as a world to fly: noise-free markers, no gust."""
    return replace_field(
        replace_field(lab, "motion_capture.noise_std", 0.0), "gust.peak_speed", 0.0
    )


def rehearsal_hover(lab):
    """The rehearsal's stage I (s): REHEARSAL_HOVER_S where cutting the mission's hover to it
    moves every event by whole periods (so the flight is the same, shifted), else the mission's."""
    cut = lab.mission.start - REHEARSAL_HOVER_S
    if cut >= 0.0 and all(whole_multiple(cut, period) for period in event_periods(lab)):
        return REHEARSAL_HOVER_S
    return lab.mission.start


def _flights(lab, plan, loes, z, stages, tracker, replanner):
    """The rehearsal flights at ``z``, one per (dive, slack) of ``stages``, lazily
    (``fly_window_dives``)."""
    hover = rehearsal_hover(lab)
    lab = replace_field(lab, "mission.start", hover)
    return zip(
        stages,
        fly_window_dives(
            Scenario(rehearsal_world(lab), lab),
            plan,
            loes,
            z_cruise=z,
            stages=stages,
            tracker=tracker,
            duration=hover + plan.tf + REHEARSED_AFTER_TF_S,
            replanner=replanner,
        ),
    )


def _rehearsal(lab, record, z, stage, flights, replanner):
    report = record.clearance
    least = report["min_clearance_m"]
    body = min(BODIES, key=least.get)
    x = record.state
    lowest = float(np.min(load_position(x)[1])) - lab.load.radius
    dive, slack = stage
    return Rehearsal(
        float(z),
        float(dive),
        float(least[body]),
        body,
        dict(report["min_clearance_by_edge_m"]),
        len(report["contacts"]),
        lowest,
        flights,
        bool(slack),
        replanner,
    )


def _balanced(rehearsal, cap):
    """The altitude shift δ (m, ``balancing_shift`` capped at ``cap``) and the least clearance
    it is expected to give (translation invariance)."""
    lower, upper = rehearsal.by_edge_m["lower"], rehearsal.by_edge_m["upper"]
    shift = min(max(balancing_shift(lower, upper, BLIND_SHIFT_M), -cap), cap)
    if math.isinf(lower) or math.isinf(upper):
        return shift, rehearsal.least_clearance_m
    return shift, min(lower + shift, upper - shift)


def rehearse(
    lab,
    plan,
    loes,
    *,
    z_cruise,
    tracker=None,
    balance=True,
    dives=(0.0,),
    enough=math.inf,
    required=-math.inf,
    slack_dives=(),
):
    """Rehearse flying ``plan`` at ``z_cruise`` with ``tracker`` (default the mission's) on the
    lab's model, once per dive of ``dives`` and then, when the lab allows a slack phase, once per
    dive of ``slack_dives`` after one; keep the gentlest whose (with ``balance``, balanced)
    clearance reaches ``enough``, else the best, and with ``balance`` fly it again at its
    balanced altitude (module docstring) — unless even that cannot reach ``required``: a
    translation by δ changes the least clearance by at most |δ|. Returns the :class:`Rehearsal`
    of the last flight; it holds the ``replan`` tracker it built, for the flight itself to
    reuse."""
    tracker = tracker or lab.mission.tracker
    replanner = ReplanTracker(lab, plan, loes) if tracker_named(tracker).replans else None
    stages = [(dive, False) for dive in dives]
    if lab.mission.slack_phase_s > 0.0:
        stages += [(dive, True) for dive in slack_dives]
    best = None
    for count, (stage, record) in enumerate(
        _flights(lab, plan, loes, z_cruise, stages, tracker, replanner), start=1
    ):
        flown = _rehearsal(lab, record, z_cruise, stage, count, replanner)
        shift, expected = (
            _balanced(flown, lab.mission.balancing_shift_max_m)
            if balance
            else (0.0, flown.least_clearance_m)
        )
        grounded = flown.lowest_load_m + shift < GROUND_CLEARANCE_M  # (z + δ lifts the load by δ)
        if best is None or (not grounded and expected > best[2]):
            best = (flown, shift, -math.inf if grounded else expected)
        if not grounded and expected >= enough:
            break
    flown, shift, _ = best
    if abs(shift) < 1e-3 or flown.least_clearance_m + abs(shift) < required:
        return dataclasses.replace(flown, flights=count)
    z = z_cruise + shift
    ((stage, record),) = _flights(
        lab, plan, loes, z, [(flown.dive_m, flown.slack)], tracker, replanner
    )
    return _rehearsal(lab, record, z, stage, count + 1, replanner)
