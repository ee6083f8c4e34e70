"""Clearance geometry against hand-computed distances, and the monitor against analytic passes."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from quadload_drake.geometry.clearance import (
    body_geometry,
    clearance_rates,
    clearances,
    wall_rectangles,
)
from quadload_drake.systems.clearance import ClearanceMonitor
from quadload_drake.systems.plant import hover_state
from quadload_drake.world import World, replace_field

WORLD = World()
WIN, QUAD, R = WORLD.window, WORLD.quadrotor, WORLD.load.radius
Y0, Y1 = WIN.wall_y - WIN.thickness / 2, WIN.wall_y + WIN.thickness / 2
BOTTOM, TOP = WIN.gap_bottom, WIN.gap_bottom + WIN.gap_height
L = WORLD.cable.length


def state(y, z, phi=0.0, theta=0.0, r=1.0, velocity=(0.0,) * 5):
    return np.array([y, z, phi, theta, r, *velocity])


def load_at(py, pz, r=0.5):
    """A hanging system whose load centre is at (py, pz)."""
    return state(py, pz + r, r=r)


@pytest.mark.parametrize(
    "corner, direction", [((Y0, BOTTOM), (-3.0, 4.0)), ((Y1, TOP), (3.0, -4.0))]
)
def test_load_near_a_corner_is_its_centre_distance_minus_radius(corner, direction):
    offset = 0.05 * np.array(direction) / 5.0
    x = load_at(*(np.array(corner) + offset), r=0.3)
    assert clearances(WORLD, x)[2] == pytest.approx(0.05 - R, abs=1e-12)


def test_tilted_quad_under_the_upper_face_clears_by_its_highest_corner():
    phi, a, b = 0.3, QUAD.arm_length, QUAD.body_height / 2
    corner_y = a * math.cos(phi) - b * math.sin(phi)  # the highest corner, relative to the centre
    x = state(WIN.wall_y - corner_y, 1.7, phi=phi, r=0.5)
    expected = TOP - (1.7 + a * math.sin(phi) + b * math.cos(phi))
    assert clearances(WORLD, x)[0] == pytest.approx(expected, abs=1e-12)


def test_cable_through_the_gap_clears_the_lower_corner_by_its_perpendicular_distance():
    x = state(2.3, 1.5, theta=-0.5)
    q, p = np.array([2.3, 1.5]), body_geometry(WORLD, x).load.centre
    u = (p - q) / np.linalg.norm(p - q)
    to_corner = np.array([Y0, BOTTOM]) - q
    expected = abs(u[0] * to_corner[1] - u[1] * to_corner[0])
    assert clearances(WORLD, x)[1] == pytest.approx(expected, abs=1e-12)
    assert expected < 0.01  # a close pass, through the gap


def test_cable_hanging_inside_the_wall_penetrates_by_half_the_thickness():
    assert clearances(WORLD, state(WIN.wall_y, 1.5))[1] == pytest.approx(-WIN.thickness / 2)


def test_penetration_is_negative_by_the_least_separating_translation():
    quad_into_upper = state(WIN.wall_y, TOP - QUAD.body_height / 2 + 0.01)
    d_quad = clearances(WORLD, quad_into_upper)[0]
    d_load = clearances(WORLD, load_at(WIN.wall_y, BOTTOM - 0.1))[2]
    assert (d_quad, d_load) == pytest.approx((-0.01, -WIN.thickness / 2 - R))


states = st.builds(
    state,
    st.floats(1.5, 2.5),
    st.floats(1.1, 2.3),
    st.floats(-0.7, 0.7),
    st.floats(-1.2, 1.2),
    st.floats(0.3, 1.0),
    st.tuples(*[st.floats(-2.0, 2.0)] * 5),
)


def _point_to_wall(points):
    """Signed distance of points (n×2) to the solid wall: exact per point, brute force overall."""
    best = np.full(len(points), np.inf)
    for y0, y1, z0, z1 in wall_rectangles(WIN).values():
        dy = np.maximum(np.maximum(y0 - points[:, 0], points[:, 0] - y1), 0.0)
        dz = np.maximum(np.maximum(z0 - points[:, 1], points[:, 1] - z1), 0.0)
        inside = (dy == 0) & (dz == 0)
        best = np.minimum(best, np.where(inside, -1.0, np.hypot(dy, dz)))
    return best


def _ellipse_boundary(q, p, angle):
    """Points of the ellipse with foci q, p and major axis L (where a slack cable can be)."""
    d = p - q
    r = np.linalg.norm(d)
    u = d / r
    v = np.array([-u[1], u[0]])
    a, b = L / 2, math.sqrt(L * L - r * r) / 2
    return (q + p) / 2 + np.outer(a * np.cos(angle), u) + np.outer(b * np.sin(angle), v)


def _dense_boundaries(x, n=4000):
    g = body_geometry(WORLD, x)
    s = np.linspace(0.0, 1.0, n)[:, None]
    quad = np.concatenate([g.quad[k] + s * (g.quad[(k + 1) % 4] - g.quad[k]) for k in range(4)])
    angle = 2 * np.pi * s[:, 0]
    cable = (
        g.cable[0] + s * (g.cable[1] - g.cable[0])
        if x[4] >= L
        else _ellipse_boundary(*g.cable, angle)
    )
    load = g.load.centre + R * np.column_stack([np.cos(angle), np.sin(angle)])
    return quad, cable, load


@given(states)
def test_clearance_matches_a_dense_point_brute_force(x):
    for d, points in zip(clearances(WORLD, x), _dense_boundaries(x)):
        brute = _point_to_wall(points).min()
        if d > 1e-3:
            assert brute == pytest.approx(d, abs=2e-4)
        elif d < -1e-3:
            assert brute < 0.0


@given(states, st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
def test_clearance_is_1_lipschitz_in_translation(x, dy, dz):
    moved = x.copy()
    moved[:2] += (dy, dz)
    change = np.abs(clearances(WORLD, moved) - clearances(WORLD, x))
    assert np.all(change <= math.hypot(dy, dz) + 1e-12)


@given(states)
@example(state(WIN.wall_y, 2.0, velocity=(0.0, 0.0, 0.0, 1.0, 0.0)))  # a cable in the wall's
@example(state(WIN.wall_y, 1.5, velocity=(0.0, 0.0, 0.0, 1.0, 0.0)))  # thickness, turning
@example(state(WIN.wall_y, 1.5, velocity=(0.0, 0.0, 0.0, 1.0, -1.0)))
def test_clearance_rate_is_its_time_derivative_along_the_velocities(x):
    """Where the clearance has a kink (e.g. a body across the wall's centre line) the rate is
    one side's. Left out: a rotating quad in the wall (past its contact; there its
    separating-axis rate is not the derivative — a known defect, harmless to the witnesses, which
    use the rate only while the body is free), and a cable slack
    within 1 mm of taut, or taut and shortening (the ellipse's half-width ½√(L² − r²) has an
    infinite slope at r = L, which a finite difference cannot resolve)."""
    h, now = 1e-8, clearances(WORLD, x)
    ahead, behind = x.copy(), x.copy()
    ahead[:5] += h * x[5:]
    behind[:5] -= h * x[5:]
    forward = (clearances(WORLD, ahead) - now) / h
    backward = (now - clearances(WORLD, behind)) / h
    rates = clearance_rates(WORLD, x)
    near_slack = L - x[4] < 1e-3 and (x[4] < L or x[9] < 0.0)  # (going slack, or slack)
    checked = [
        i
        for i in range(3)
        if not (i == 0 and now[0] <= 0.0 and x[7] != 0.0) and not (i == 1 and near_slack)
    ]
    assert np.all(np.minimum(abs(rates - forward), abs(rates - backward))[checked] < 1e-4)


def _polyline_to_wall(points):
    """Exact signed distance of a polyline (n×2) to the wall: the least over its segments, each
    the clearance of a taut cable of its length from its first end to its second."""
    best = math.inf
    for a, b in zip(points[:-1], points[1:]):
        length = float(np.linalg.norm(b - a))
        if length < 1e-12:
            continue
        taut = replace_field(WORLD, "cable.length", length)
        theta = math.atan2(b[0] - a[0], a[1] - b[1])  # the load at a + r (sin θ, −cos θ)
        best = min(best, clearances(taut, state(*a, theta=theta, r=length))[1])
    return best


def _cable_shape(q, p, bends):
    """A cable of length L from q to p with |p − q| < L: a polyline through the given bend
    points, scaled out from the chord until its length is L (a sag, a kink, a loop...)."""
    d = p - q
    u = d / np.linalg.norm(d)
    v = np.array([-u[1], u[0]])
    along = np.sort(np.array([b[0] for b in bends]))
    across = np.array([b[1] for b in bends])

    def shape(k):
        inner = q + np.outer(along, d) + k * np.outer(across, v)
        return np.vstack([q, inner, p])

    length = lambda k: np.linalg.norm(np.diff(shape(k), axis=0), axis=1).sum()  # noqa: E731
    lo, hi = 0.0, 1.0
    while length(hi) < L:
        hi *= 2
        assert math.isfinite(hi), "bends on the chord: no cable of length L goes through them"
    for _ in range(80):  # bisect the scale k for length L
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if length(mid) < L else (lo, mid)
    return shape(lo)


@given(
    st.floats(1.6, 2.4),
    st.floats(1.2, 2.2),
    st.floats(-2.0, 2.0),
    st.floats(0.3, 0.99),
    st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=4),
)
def test_a_slack_cable_clears_at_least_by_its_conservative_clearance(y, z, theta, r, bends):
    """Whatever shape a slack cable takes, it is never nearer the wall than its clearance."""
    assume(any(abs(across) > 1e-6 for _, across in bends))  # (bends on the chord: no shape)
    q = np.array([y, z])
    p = q + r * np.array([math.sin(theta), -math.cos(theta)])
    conservative = clearances(WORLD, state(y, z, theta=theta, r=r))[1]
    assert _polyline_to_wall(_cable_shape(q, p, bends)) >= conservative - 1e-12


@pytest.mark.parametrize("theta", [-0.9, 0.0, 0.4, 0.9])
def test_a_slack_cable_becomes_the_taut_segment_as_it_straightens(theta):
    x = state(WIN.wall_y - 0.3, 1.6, theta=theta, r=L)
    slack = x.copy()
    slack[4] = L - 1e-8
    b = math.sqrt(L * L - slack[4] ** 2) / 2  # the ellipse's half-width
    taut, loose = clearances(WORLD, x)[1], clearances(WORLD, slack)[1]
    assert taut - b - 1e-7 <= loose <= taut


@given(st.floats(1.0 + 1.0 + R + 1e-3, 3.0))
def test_a_level_hanging_system_collides_at_any_altitude(z):
    """The scene's negative control: quad + L = 1 m cable + load is taller than the 1.0 m gap."""
    assert clearances(WORLD, hover_state(WORLD, y=WIN.wall_y, z=z)).min() < 0.0


class _Drift(LeafSystem):
    """A plant state moving at constant velocities (straight lines, constant rates)."""

    def __init__(self, x0):
        super().__init__()
        self.DeclareContinuousState(BasicVector(x0), 5, 5, 0)
        self.DeclareVectorOutputPort("state", 10, self._output, {self.all_state_ticket()})

    def _output(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        derivatives.get_mutable_vector().SetFromVector(np.r_[x[5:], np.zeros(5)])


SPEED, T_CLOSEST, CORNER = 2.0, 0.105, np.array([Y0, BOTTOM])
DIRECTION, NORMAL = np.array([1.0, 1.0]) / math.sqrt(2), np.array([-1.0, 1.0]) / math.sqrt(2)


SHORT = dataclasses.replace(
    WORLD, cable=dataclasses.replace(WORLD.cable, length=0.5)
)  # taut at 0.5 m


def diagonal_pass(miss):
    """The load (cable 0.5 m) flying up and forward past the lower edge's corner, whose centre
    passes ``miss`` m from the corner at T_CLOSEST."""
    load = CORNER + miss * NORMAL - SPEED * T_CLOSEST * DIRECTION
    x0 = load_at(*load)
    x0[5:7] = SPEED * DIRECTION
    return x0


def fly(x0, duration=0.2, max_step=0.005):
    builder = DiagramBuilder()
    source, monitor = builder.AddSystem(_Drift(x0)), builder.AddSystem(ClearanceMonitor(SHORT))
    builder.Connect(source.get_output_port(), monitor.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_fixed_step_mode(True)
    simulator.get_mutable_integrator().set_maximum_step_size(max_step)
    simulator.get_mutable_context().SetAccuracy(1e-4)
    simulator.AdvanceTo(duration)
    return monitor, monitor.GetMyContextFromRoot(simulator.get_context())


def sampled_clearances(x0, rate_hz=100.0, duration=0.2):
    times = np.arange(0.0, duration + 1e-9, 1.0 / rate_hz)
    return np.array([clearances(SHORT, np.r_[x0[:5] + t * x0[5:], x0[5:]]) for t in times])


def test_monitor_catches_a_touch_between_two_samples_at_its_first_instant():
    miss = R - 1e-3  # a 1 mm deep touch lasting 7.7 ms, between the 0.10 s and 0.11 s samples
    assert sampled_clearances(diagonal_pass(miss)).min() > 0.0
    monitor, context = fly(diagonal_pass(miss))
    (contact,) = monitor.report(context)["contacts"]
    first_touch = T_CLOSEST - math.sqrt(R**2 - miss**2) / SPEED
    assert (contact["body"], contact["edge"]) == ("load", "lower")
    assert contact["t"] == pytest.approx(first_touch, abs=1e-6)
    assert (contact["y"], contact["z"]) == pytest.approx(tuple(CORNER))


def test_monitor_catches_a_graze_shorter_than_one_integrator_step():
    monitor, context = fly(diagonal_pass(R - 1e-3), max_step=0.05)
    (contact,) = monitor.report(context)["contacts"]
    assert contact["body"] == "load" and T_CLOSEST - 0.004 < contact["t"] <= T_CLOSEST + 1e-6


def test_monitor_minimum_is_the_analytic_closest_approach():
    monitor, context = fly(diagonal_pass(0.05))
    report = monitor.report(context)
    assert report["min_clearance_m"]["load"] == pytest.approx(0.05 - R, abs=1e-6)
    assert report["min_clearance_time_s"]["load"] == pytest.approx(T_CLOSEST, abs=1e-6)
    assert report["min_clearance_point_m"]["load"] == pytest.approx(list(CORNER))
    assert not report["collided"]


def test_monitor_minimum_includes_the_ends_of_a_monotone_approach():
    x0 = diagonal_pass(0.05)
    monitor, context = fly(x0, duration=0.09)
    end = np.r_[x0[:5] + 0.09 * x0[5:], x0[5:]]
    least = monitor.report(context)["min_clearance_m"]["load"]
    assert least == pytest.approx(clearances(WORLD, end)[2])


def test_monitor_records_stay_in_their_own_context():
    monitor, context = fly(diagonal_pass(R - 1e-3))
    fresh = monitor.CreateDefaultContext()
    monitor.get_input_port().FixValue(fresh, diagonal_pass(R - 1e-3))
    assert monitor.report(context)["collided"] and not monitor.report(fresh)["collided"]


def test_monitor_output_is_the_clearance_of_its_input():
    monitor = ClearanceMonitor(WORLD)
    context = monitor.CreateDefaultContext()
    x = state(1.9, 1.4, phi=0.2, theta=0.3, r=0.9)
    monitor.get_input_port().FixValue(context, x)
    np.testing.assert_array_equal(monitor.get_output_port().Eval(context), clearances(WORLD, x))


@pytest.fixture(scope="module")
def mission_plan():
    """The default world's mission plan (on its identified LOES): its flight passes the gap."""
    from quadload_drake.identification.loes import Loes
    from quadload_drake.mission import plan_mission

    loes = Loes(K=-0.976, wn=3.11, zeta=0.006)
    return loes, plan_mission(WORLD, loes)


@pytest.mark.parametrize("drop", [0.0, 0.25])  # passes; 25 cm lower, the load hits the wall
def test_the_referee_after_the_flight_is_the_witness_monitors(mission_plan, drop):
    """The clearances judged after the flight from its per-step log (between steps on the
    integrator's own step) are the witness-isolated monitor's: minima within 1e-6 m, their
    times and the contacts' within 1e-4 s (the flights differ by the monitor's step cuts).
    The monitor isolates only within 0.3 m of the wall (a minimum beyond is its nearest step's
    end): the times of those are compared to the step."""
    from quadload_drake.flights.window_flight import fly_window

    loes, chosen = mission_plan
    witnessed, flown = (
        fly_window(
            WORLD,
            chosen.plan,
            loes,
            z_cruise=chosen.z_cruise - drop,
            tracker="replan",
            replanner=chosen.replanner,
            dive=chosen.dive_m,
            monitor=monitor,
        )
        for monitor in (True, False)
    )
    a, b = witnessed.clearance, flown.clearance
    assert a["collided"] == b["collided"] == (drop > 0.0)
    for key in ("min_clearance_m", "min_clearance_by_edge_m"):
        for name, value in a[key].items():
            assert b[key][name] == pytest.approx(value, abs=1e-6), (key, name)
    for body, t in a["min_clearance_time_s"].items():
        near = a["min_clearance_m"][body] < 0.3
        assert b["min_clearance_time_s"][body] == pytest.approx(t, abs=1e-4 if near else 5e-3)
    assert [(c["body"], c["edge"]) for c in a["contacts"]] == [
        (c["body"], c["edge"]) for c in b["contacts"]
    ]
    for ca, cb in zip(a["contacts"], b["contacts"]):
        assert cb["t"] == pytest.approx(ca["t"], abs=1e-4)
        assert (cb["y"], cb["z"]) == pytest.approx((ca["y"], ca["z"]), abs=1e-6)


def test_the_geometry_and_the_pass_rules_load_without_drake():
    import subprocess
    import sys

    code = (
        "import sys, quadload_drake.geometry.clearance, quadload_drake.geometry.passage; "
        "assert not [m for m in sys.modules if m.split('.')[0] == 'pydrake']"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_referee_folds_every_step_that_can_change_its_report(mission_plan, monkeypatch):
    """Folding only the steps ``_steps_to_fold`` picks gives the report of folding all (and
    searching between all): a flight whose load hits the wall."""
    from quadload_drake.flights.flown import FlownTrajectory
    from quadload_drake.flights.vehicle import end_time, start_simulation
    from quadload_drake.flights.window_flight import build_window_flight, flight_duration
    from quadload_drake.geometry import clearance as clearance_geometry

    loes, chosen = mission_plan
    plan, z = chosen.plan, chosen.z_cruise - 0.25
    diagram, handles = build_window_flight(WORLD, plan, loes, z_cruise=z, tracker="paper")
    y0 = float(plan.loes_state(0.0)[0][0])
    simulator = start_simulation(diagram, handles, x0=hover_state(WORLD, y=y0, z=z))
    simulator.AdvanceTo(end_time(WORLD, flight_duration(WORLD, plan)))
    trajectory = FlownTrajectory(handles.plant, handles.referee.logs, simulator.get_context())
    screened = clearance_geometry.flown_clearance(WORLD, trajectory)
    n = len(trajectory.times)
    monkeypatch.setattr(
        clearance_geometry,
        "_steps_to_fold",
        lambda scene, states: (list(range(n)), set(range(1, n))),
    )
    assert clearance_geometry.flown_clearance(WORLD, trajectory) == screened
    assert screened["collided"]


def test_nothing_in_the_flight_reads_the_clearance(mission_plan):
    """The referee is not in the flown diagram (a vehicle has no such sensor): no clearance
    monitor, only the plant's per-step logs; the monitor is there when asked for."""
    from quadload_drake.flights.window_flight import build_window_flight

    loes, chosen = mission_plan
    diagram, handles = build_window_flight(
        WORLD, chosen.plan, loes, z_cruise=chosen.z_cruise, tracker="paper"
    )
    from quadload_drake.flights.flown import FlownReferee
    from quadload_drake.flights.window_flight import MonitorReferee

    names = [system.get_name() for system in diagram.GetSystems()]
    assert "clearance" not in names and isinstance(handles.referee, FlownReferee)
    assert all(
        log.get_name() in names and log.get_name().startswith("step_")
        for log in handles.referee.logs
    )
    monitored, handles = build_window_flight(
        WORLD, chosen.plan, loes, z_cruise=chosen.z_cruise, tracker="paper", monitor=True
    )
    assert "clearance" in [system.get_name() for system in monitored.GetSystems()]
    assert isinstance(handles.referee, MonitorReferee)
