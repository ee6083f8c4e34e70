"""The outer PD of Eq 18–20: its law, and the closed-loop step its gains imply."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from quadload_drake.flights import add_vehicle, connect_reference, simulate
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
    connect_reference(builder, handles, target.get_output_port(), world.hover.z)
    record = simulate(builder.Build(), handles, duration)
    return record.t, record.state[:, 0]


def test_step_settles_as_the_gains_imply():
    """Light load, no noise: y follows ÿ = K_p(y_r − y) − K_d ẏ (ω = √K_p, ζ = K_d/2ω), slowed
    only by the loop's ~0.1 s of lag (link, capture, onboard loop): overshoot within 6 points
    above the ideal, 2 % settling time within 30 %."""
    world = World(load=Load(mass=0.005), motion_capture=MotionCapture(noise_std=0.0))
    t, y = step_response(world)
    wn = np.sqrt(world.gains.kp_y)
    zeta = world.gains.kd_y / (2 * wn)
    ideal_overshoot = np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2))
    ideal_settling = 4.0 / (zeta * wn)
    overshoot = (y.max() - 0.2) / 0.2
    outside = np.flatnonzero(np.abs(y - 0.2) > 0.02 * 0.2)
    settling = t[outside[-1] + 1]
    assert ideal_overshoot <= overshoot <= ideal_overshoot + 0.06
    assert settling == pytest.approx(ideal_settling, rel=0.3)
    assert abs(y[-1] - 0.2) < 1e-3
