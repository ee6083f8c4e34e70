"""The outer PD of Eq 18–20: its law, and the closed-loop step its gains imply."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from quadload_drake.flights.vehicle import add_vehicle, connect_reference, simulate
from quadload_drake.systems.position_pd import PositionPD
from quadload_drake.world import Load, MotionCapture, World


def test_law_is_eq_18_to_20():
    world = World()
    pd = PositionPD(world)
    k, g, m = world.gains, world.gravity, world.total_mass
    estimate = [0.1, 1.4, 0.0, 0.0, 0.3, -0.2, 0.0, 0.0]
    reference = [0.5, 1.0, 2.0, 1.5]
    ydd, zdd = pd.desired_acceleration(estimate, reference)
    assert ydd == pytest.approx(2.0 + k.kp_y * 0.4 + k.kd_y * 0.7)
    assert zdd == pytest.approx(k.kp_z * 0.1 + k.kd_z * 0.2)
    F, phi = pd.command(ydd, zdd)
    assert F == pytest.approx(m * (g + zdd)) and phi == pytest.approx(-ydd / g)


def step_response(world, step=0.2, duration=6.0):
    builder = DiagramBuilder()
    handles = add_vehicle(builder, world)
    target = builder.AddSystem(ConstantVectorSource([step, 0.0, 0.0]))
    handles = connect_reference(builder, handles, target.get_output_port(), world.hover.z)
    record = simulate(builder.Build(), handles, duration)
    return record.t, record.state[:, 0]


def settling_time(t, y, band=0.02):
    """First time after which a unit step response stays within ``band``."""
    outside = np.flatnonzero(np.abs(y - 1.0) > band)
    return t[outside[-1] + 1]


def delayed_second_order(kp, kd, delay, t):
    """Unit step of ÿ(t) = K_p(1 − y(t − τ)) − K_d ẏ(t − τ): Eq 18 through a loop delay τ
    (semi-implicit Euler, 1 ms)."""
    h, lag = 1e-3, int(round(delay / 1e-3))
    n = int(round(t[-1] / h)) + 1
    y, v = np.zeros(n), np.zeros(n)
    for i in range(n - 1):
        j = max(i - lag, 0)
        v[i + 1] = v[i] + h * (kp * (1.0 - y[j]) - kd * v[j])
        y[i + 1] = y[i] + h * v[i + 1]
    return np.interp(t, np.arange(n) * h, y)


def test_step_responds_as_the_gains_imply_through_the_loop_delay():
    """Light load, no noise: the step of y follows Eq 18's second order (ω = √K_p, ζ = K_d/2ω)
    delayed by the loop's documented lags — half a command period, the link delay, the onboard
    loop's 2ζ_a/ω_a, the rotor lag and the capture latency (0.14 s here). Peak time within 15 %,
    overshoot within 3 points, 2 % settling time within 20 %. (Without the delay the ideal
    second order would peak at 1.47 s with 4.6 % overshoot: the lag matters.)"""
    world = World(load=Load(mass=0.005), motion_capture=MotionCapture(noise_std=0.0))
    t, y = step_response(world)
    y = y / 0.2
    a = world.attitude_loop
    delay = (
        0.5 / world.command_link.rate_hz
        + world.command_link.delay_s
        + 2 * a.damping_ratio / a.natural_frequency
        + a.motor_time_constant
        + world.motion_capture.latency_s
    )
    model = delayed_second_order(world.gains.kp_y, world.gains.kd_y, delay, t)
    assert t[np.argmax(y)] == pytest.approx(t[np.argmax(model)], rel=0.15)
    assert y.max() - 1.0 == pytest.approx(model.max() - 1.0, abs=0.03)
    assert settling_time(t, y) == pytest.approx(settling_time(t, model), rel=0.2)
    assert abs(y[-1] - 1.0) < 0.02
