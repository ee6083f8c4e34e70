"""Stage III's planned slack phase (the paper's projectile phase): its plan holds the cable's reach,
exists only where the thrust can lean past the cable, and is flown slack by the hybrid plant."""

import dataclasses
import math

import numpy as np
import pytest

from quadload_drake.flights.trackers import actuation_latency
from quadload_drake.flights.window_flight import fly_window
from quadload_drake.geometry.clearance import wall_faces
from quadload_drake.identification.loes import Loes
from quadload_drake.mission.rehearsal import rehearse
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.slack import SLACK_ACCEL_SHARE, SLACK_MARGIN_M, plan_slack_phase
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.planning.terminal import swing_bound
from quadload_drake.systems.plant import PlantState
from quadload_drake.world import World, replace_field

NOMINAL_LOES = Loes(K=-0.976, wn=3.11, zeta=0.006)  # as identified on the hummingbird world
SLACK_WORLD = replace_field(
    World(), "mission.slack_phase_s", 0.1
)  # (the slack recipe of docs/method.md)


def apex_estimate(theta_deg, speed=2.1, y=1.0, z=1.5, length=1.0):
    """The 8-vector estimate of quad and load moving together at ``speed``, the cable taut at
    ``theta_deg`` and at rest (the swing's apex)."""
    theta = math.radians(theta_deg)
    return np.array(
        [y, z, y + length * math.sin(theta), z - length * math.cos(theta), speed, 0.0, speed, 0.0]
    )


def test_the_slack_plan_keeps_the_quad_inside_the_cable_reach_between_knots():
    """Over its slack window the planned offset d and the ballistic drop h keep the quad
    SLACK_MARGIN_M inside the cable's reach, on a grid ten times finer than the knots, and the
    acceleration within the tilt limit (from the apex, no latency)."""
    world, g = SLACK_WORLD, SLACK_WORLD.gravity
    phase = plan_slack_phase(world, apex_estimate(62.0), latency=0.0)
    assert phase is not None and phase.tf - phase.onset == pytest.approx(0.1)
    theta = math.radians(62.0)
    for tau in np.linspace(phase.onset, phase.tf, 101):
        d, _ = phase.offset(tau)
        h = math.cos(theta) + 0.5 * g * tau * tau
        assert math.hypot(d, h) <= 1.0 - SLACK_MARGIN_M + 1e-4
    assert (
        np.max(np.abs(phase.accel))
        <= SLACK_ACCEL_SHARE * g * math.tan(world.quadrotor.tilt_max) + 1e-7
    )


def test_the_offset_integrates_the_planned_acceleration():
    """d̈ = −a: the tabulated rate ḋ after the latency (here 40 ms, from the apex) falls by each
    commanded acceleration times its period."""
    latency = 0.04
    phase = plan_slack_phase(SLACK_WORLD, apex_estimate(65.0), latency)
    assert phase is not None
    tau = latency + np.arange(len(phase.accel) + 1) * phase.period
    rates = np.array([phase.offset(t)[1] for t in tau])
    np.testing.assert_allclose(np.diff(rates), -phase.accel * phase.period, atol=1e-9)


def test_no_slack_phase_where_the_thrust_cannot_lean_past_the_cable():
    """At Eq 27's 44° swing a slack cable needs a lean past 46°, beyond the 40° tilt limit: no
    plan; at a narrow window's 62° one there is."""
    assert plan_slack_phase(SLACK_WORLD, apex_estimate(44.4), latency=0.0) is None
    assert plan_slack_phase(SLACK_WORLD, apex_estimate(62.0), latency=0.0) is not None


@pytest.fixture(scope="module")
def narrow_plan():
    """The 0.7 m gap (the lab knows the world exactly; a slack phase allowed, the balancing
    uncapped) and the mission's swing-up there."""
    world = replace_field(SLACK_WORLD, "window.gap_height", 0.7)
    bound, front = swing_bound(1.0), wall_faces(world.window)[0] - world.quadrotor.arm_length
    spec = dataclasses.replace(
        SwingSpec(),
        x0=[world.hover.y, 0.0, 0.0, 0.0],
        xf=[1.0937, 2.5, 0.9063, 0.0],
        tf_min=5.0,
        tf_max=5.0,
        x_min=[world.hover.y - 2.0, -4.0, -bound, -4.0],
        x_max=[front, 4.0, bound, 4.0],
    )
    return world, plan_swing(NOMINAL_LOES, spec, model="pendulum")


@pytest.fixture(scope="module")
def slack_flights(narrow_plan):
    """That swing-up at the mission's altitude and 0.5 m dive, flown taut and with a 0.1 s slack
    phase."""
    world, plan = narrow_plan
    return {
        slack: fly_window(world, plan, NOMINAL_LOES, z_cruise=1.544, dive=0.5, slack=slack)
        for slack in (False, True)
    }


@pytest.mark.slow
def test_a_planned_slack_phase_is_flown_slack(slack_flights):
    """The cable goes slack (a logged cable event) before the planned window, stays slack through
    it, reaches the planned margin in it, and tautens again after it."""
    record = slack_flights[True]
    assert record.slack_window_s is not None
    start, end = record.slack_window_s
    changes = np.flatnonzero(np.diff(record.taut.astype(int))) + 1
    events = [(record.t[i], bool(record.taut[i])) for i in changes]
    assert events[0][1] is False and events[1][1] is True  # slack, then taut again
    assert start - actuation_latency(SLACK_WORLD) <= events[0][0] <= start
    assert events[1][0] > end
    window = (record.t >= start) & (record.t <= end)
    assert not record.taut[window].any()
    assert np.min(PlantState(record.state[window].T).r) <= 1.0 - SLACK_MARGIN_M


@pytest.mark.slow
def test_without_a_slack_phase_the_cable_stays_taut(slack_flights):
    """The same swing-up followed on a taut cable: no slack phase, no cable event."""
    record = slack_flights[False]
    assert record.slack_window_s is None
    assert record.taut.all()


@pytest.mark.slow
def test_the_rehearsal_takes_the_slack_phase_when_it_clears_more(narrow_plan):
    """Asked for more than the taut 0.5 m dive can give, the rehearsal takes it after a slack
    phase: the quad crosses lower, and the balancing climb gives the load's edge half of it."""
    world, plan = narrow_plan
    taut = rehearse(world, plan, NOMINAL_LOES, z_cruise=1.544, dives=(0.5,))
    chosen = rehearse(
        world,
        plan,
        NOMINAL_LOES,
        z_cruise=1.544,
        dives=(0.5,),
        slack_dives=(0.5,),
        enough=taut.least_clearance_m + 0.03,
    )
    assert not taut.slack and chosen.slack
    assert chosen.least_clearance_m >= taut.least_clearance_m + 0.03
    assert chosen.z_cruise > taut.z_cruise + 0.03  # (the climb that trades the quad's margin)


@pytest.mark.slow
def test_the_balancing_climb_goes_as_far_as_its_cap(narrow_plan):
    """Rehearsed 15 cm below its balance, the pass is flown again at the balance with the
    default 1 m cap, and clears as the balanced rehearsal does; with a 10 cm cap it climbs 10 cm."""
    world, plan = narrow_plan
    balanced = rehearse(world, plan, NOMINAL_LOES, z_cruise=1.544, dives=(0.5,))
    start = balanced.z_cruise - 0.15
    low = rehearse(world, plan, NOMINAL_LOES, z_cruise=start, dives=(0.5,))
    assert low.z_cruise == pytest.approx(balanced.z_cruise, abs=0.01)
    assert low.least_clearance_m == pytest.approx(balanced.least_clearance_m, abs=0.01)
    capped = rehearse(
        replace_field(world, "mission.balancing_shift_max_m", 0.1),
        plan,
        NOMINAL_LOES,
        z_cruise=start,
        dives=(0.5,),
    )
    assert capped.z_cruise == pytest.approx(start + 0.1, abs=1e-9)


def test_the_referee_judges_a_slack_cable_as_the_witness_monitor(narrow_plan, slack_flights):
    """Through a slack phase and the cable's jerk as it tautens (the state's only jump, which the
    after-flight referee replays from its per-step log), the clearances judged after the flight
    are the witness-isolated monitor's: within 1e-6 m, their times within 1e-4 s."""
    world, plan = narrow_plan
    witnessed = fly_window(
        world, plan, NOMINAL_LOES, z_cruise=1.544, dive=0.5, slack=True, monitor=True
    )
    flown = slack_flights[True]
    assert not flown.taut.all()
    a, b = witnessed.clearance, flown.clearance
    for key in ("min_clearance_m", "min_clearance_by_edge_m"):
        for name, value in a[key].items():
            assert b[key][name] == pytest.approx(value, abs=1e-6), (key, name)
    for body, t in a["min_clearance_time_s"].items():
        assert b["min_clearance_time_s"][body] == pytest.approx(t, abs=1e-4), body
    assert [(c["body"], c["edge"]) for c in a["contacts"]] == [
        (c["body"], c["edge"]) for c in b["contacts"]
    ]
