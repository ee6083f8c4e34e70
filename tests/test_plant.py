"""The hybrid plant against physics: energy, momentum, linearisation, slack flight."""

import itertools
import math

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Integrator, Linearize, Sine

from quadload_drake.systems.plant import SLACK, TAUT, PlanarQuadrotorLoad, hover_state
from quadload_drake.world import Load, Quadrotor, World

G = 9.81


def frictionless_world(**load_drag):
    return World(
        quadrotor=Quadrotor(linear_drag=0.0), load=Load(drag_coefficient=load_drag.get("cd", 0.0))
    )


def plant_with_power(world, thrust, torque_amplitude, wobble=0.1):
    """Plant driven by thrust + a sinusoidal thrust/torque, with ∫(actuator power) alongside."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", PlanarQuadrotorLoad(world))
    hover = builder.AddSystem(ConstantVectorSource([thrust, 0.0]))
    wobble = builder.AddSystem(Sine([wobble * thrust, torque_amplitude], [2.0, 3.0], [0.0, 0.5], 2))
    adder = builder.AddSystem(Adder(2, 2))
    work = builder.AddNamedSystem("work", Integrator(1))
    builder.Connect(hover.get_output_port(), adder.get_input_port(0))
    builder.Connect(wobble.get_output_port(0), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.get_input_port())
    builder.Connect(plant.GetOutputPort("actuator_power"), work.get_input_port())
    return builder.Build(), plant, work


def run_recording(
    diagram, plant, x0, duration, accuracy=1e-8, mode=TAUT, extra=None, max_step=0.01
):
    """Simulate, recording (t, plant state, mode, extra system state) after every step."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta3", accuracy=accuracy, max_step_size=max_step
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    context.SetAccuracy(accuracy)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant_context.SetContinuousState(x0)
    plant_context.SetDiscreteState([mode])
    rows = []

    def monitor(root):
        pc = plant.GetMyContextFromRoot(root)
        w = (
            extra.GetMyContextFromRoot(root).get_continuous_state_vector().GetAtIndex(0)
            if extra
            else 0.0
        )
        rows.append(
            (
                root.get_time(),
                pc.get_continuous_state_vector().CopyToVector(),
                plant.mode(pc),
                plant.tension(pc),
                w,
            )
        )
        return None

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    t = np.array([r[0] for r in rows])
    return (
        t,
        np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows]),
        np.array([r[3] for r in rows]),
        np.array([r[4] for r in rows]),
    )


def swinging_state(world, theta=0.4):
    x = hover_state(world)
    x[3] = theta
    return x


def test_energy_changes_by_exactly_the_actuator_work_without_drag():
    world = frictionless_world()
    diagram, plant, work = plant_with_power(world, world.total_mass * G, 2e-3)
    t, x, mode, _, w = run_recording(diagram, plant, swinging_state(world), 10.0, extra=work)
    assert np.all(mode == TAUT)
    energy = np.array([plant.energy(xi) for xi in x])
    balance = energy - energy[0] - w
    assert np.ptp(x[:, 3]) > 0.5 and np.max(np.abs(w)) > 0.1  # a real swing, real work done
    assert np.max(np.abs(balance)) <= 1e-6 * np.max(np.abs(energy))


def test_drag_only_removes_energy():
    world = World(quadrotor=Quadrotor(linear_drag=0.05))
    diagram, plant, work = plant_with_power(world, world.total_mass * G, 2e-3)
    t, x, mode, _, w = run_recording(diagram, plant, swinging_state(world), 10.0, extra=work)
    loss = np.array([plant.energy(xi) for xi in x]) - plant.energy(x[0]) - w
    assert np.all(np.diff(loss) <= 1e-9)
    assert loss[-1] < -1e-3


def test_linearisation_at_hover_matches_the_small_angle_model():
    """Analytic small-angle model at hover (F₀ = (M+m)g, T₀ = mg, θ = φ = 0, quad drag c):
        ÿ = (−F₀ φ + m g θ − c ẏ)/M,     z̈ = (δF − c ż)/(M+m),     φ̈ = δτ/J,
        L θ̈ = (F₀ φ − F₀ θ + c ẏ)/M,     r and ṙ constant (taut cable);
    from M q̈ = F b − Mg e_z − c q̇ + T e_r, T = μ(a0·e_r + Lθ̇²), L θ̈ = a0·e_θ (plant docstring)."""
    world = World()
    plant = PlanarQuadrotorLoad(world, taut_only=True)
    context = plant.CreateDefaultContext()
    M, m, J, L, c = (
        world.quadrotor.mass,
        world.load.mass,
        world.quadrotor.roll_inertia,
        world.cable.length,
        world.quadrotor.linear_drag,
    )
    F0 = (M + m) * G
    plant.get_input_port().FixValue(context, [F0, 0.0])
    linear = Linearize(plant, context, equilibrium_check_tolerance=1e-9)
    A = np.zeros((10, 10))
    A[:5, 5:] = np.eye(5)
    A[5, 2], A[5, 3], A[5, 5] = -F0 / M, m * G / M, -c / M
    A[6, 6] = -c / (M + m)
    A[8, 2], A[8, 3], A[8, 5] = F0 / (M * L), -F0 / (M * L), c / (M * L)
    B = np.zeros((10, 2))
    B[6, 0], B[7, 1] = 1.0 / (M + m), 1.0 / J
    np.testing.assert_allclose(linear.A(), A, atol=1e-6)
    np.testing.assert_allclose(linear.B(), B, atol=1e-6)


def test_hover_tension_is_the_load_weight():
    world = World()
    plant = PlanarQuadrotorLoad(world)
    context = plant.CreateDefaultContext()
    plant.get_input_port().FixValue(context, [world.total_mass * G, 0.0])
    assert plant.tension(context) == pytest.approx(world.load.mass * G, rel=1e-12)
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    np.testing.assert_allclose(derivatives.CopyToVector(), 0.0, atol=1e-12)


def test_a_taut_cable_at_rest_slackens_only_when_the_thrust_leans_past_its_perpendicular():
    """At θ̇ = 0 without drag the tension is T = μ (F/M) cos(θ + ψ), ψ the thrust's forward lean
    (φ = −ψ): the cable goes slack only for θ + ψ > 90°, whatever the thrust (what
    ``planning/slack.py`` plans on: at the 44° swing of Eq 27 a lean past 46°)."""
    world = frictionless_world()
    M, m = world.quadrotor.mass, world.load.mass
    plant = PlanarQuadrotorLoad(world)
    context = plant.CreateDefaultContext()
    for theta, lean, thrust in itertools.product(
        (30.0, 44.4, 60.0, 65.0), (0.0, 25.0, 40.0, 50.0), (5.0, 14.0)
    ):
        x = hover_state(world)
        x[3], x[2] = math.radians(theta), -math.radians(lean)
        context.SetContinuousState(x)
        plant.get_input_port().FixValue(context, [thrust, 0.0])
        tension = plant.tension(context)
        assert tension == pytest.approx(
            m * M / (m + M) * thrust / M * math.cos(math.radians(theta + lean)), abs=1e-9
        )
        assert (tension > 0.0) == (theta + lean < 90.0)


@pytest.fixture(scope="module")
def thrown_load():
    """A load swung hard enough to go over the horizontal: it goes slack and re-tautens."""
    world = frictionless_world()
    diagram, plant, work = plant_with_power(world, world.total_mass * G, 0.0, wobble=0.0)
    x0 = hover_state(world)
    x0[8] = np.sqrt(3.5 * G / world.cable.length)  # tangential speed √(3.5 g L) at the bottom
    return world, plant, run_recording(diagram, plant, x0, 1.6, extra=work)


def test_thrown_load_goes_slack_and_retautens(thrown_load):
    _, _, (t, x, mode, tension, _) = thrown_load
    changes = np.flatnonzero(np.diff(mode))
    assert mode[0] == TAUT and len(changes) >= 2
    assert mode[changes[0] + 1] == SLACK and mode[changes[1] + 1] == TAUT
    assert np.all(tension[mode == TAUT] >= -1e-6)


def test_slack_load_flies_a_parabola(thrown_load):
    world, plant, (t, x, mode, _, _) = thrown_load
    slack = np.flatnonzero(mode == SLACK)
    first = slack[0]
    segment = slack[: np.argmax(np.diff(slack) > 1)] if np.any(np.diff(slack) > 1) else slack
    p = np.array([plant.load_position(xi) for xi in x[segment]])
    th, r, yd, zd, thd, rd = (x[first, i] for i in (3, 4, 5, 6, 8, 9))
    v0 = np.array(
        [yd + rd * np.sin(th) + r * thd * np.cos(th), zd - rd * np.cos(th) + r * thd * np.sin(th)]
    )
    dt = t[segment] - t[first]
    expected = p[0] + np.outer(dt, v0) - 0.5 * G * np.outer(dt**2, [0.0, 1.0])
    assert dt[-1] > 0.1
    np.testing.assert_allclose(p, expected, atol=1e-6)


def test_cable_jerk_conserves_momentum_and_never_gains_energy(thrown_load):
    world, plant, (t, x, mode, _, work) = thrown_load
    M, m = world.quadrotor.mass, world.load.mass

    def momentum(xi):
        th, r, yd, zd, thd, rd = (xi[i] for i in (3, 4, 5, 6, 8, 9))
        vp = np.array(
            [
                yd + rd * np.sin(th) + r * thd * np.cos(th),
                zd - rd * np.cos(th) + r * thd * np.sin(th),
            ]
        )
        return M * np.array([yd, zd]) + m * vp

    # Thrust Mg+mg balances gravity and φ stays 0: total momentum is constant, jerk included.
    P = np.array([momentum(xi) for xi in x])
    np.testing.assert_allclose(P - P[0], 0.0, atol=1e-6)
    budget = np.array([plant.energy(xi) for xi in x]) - work  # energy less the thrust's work
    retaut = np.flatnonzero(np.diff(mode) > 0)[0]
    assert np.all(np.diff(budget) <= 1e-9)
    assert budget[retaut + 1] < budget[retaut] - 1e-3  # the inelastic jerk dissipates
