"""Logs generated exactly by a known LOES (Eq 9 simulated in Drake): the ground truth of the tests
and benchmarks.

The quadrotor flies a tapered chirp (Eq 23 with a cosine taper, so that it starts and stops at
rest): y_Q = y₀ + A·w(τ)·sin(½λτ²). Its acceleration drives the LOES ``LinearSystem``; the log is
sampled at the mocap rate, and ends ``settle`` seconds after the chirp with the load still
swinging. Gaussian noise (std ``noise``, m) is added to every position from an explicit seed.
"""

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from quadload_drake.identification.loes import Loes
from quadload_drake.identification.logs import FlightLog
from quadload_drake.systems.chirp import chirp
from quadload_drake.world import GRAVITY

__all__ = ["tapered_chirp", "synthetic_log"]

KNOT = 5e-3  # s: first-order-hold knots of ÿ_Q and the integrator's fixed step (steps end on
# knots, so RK3 meets a linear input per step: relative error ~ (ω·KNOT)⁴ ≈ 1e-7)


def tapered_chirp(t, amplitude, f_max, t_max, taper):
    """(y, ẏ, ÿ) of w(t)·A·sin(½λt²), the chirp of Eq 23 (``systems.chirp.chirp``) tapered by w,
    a cosine ramp of ``taper`` s at both ends."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, t_max)
    a = np.pi / taper
    edge = np.minimum(t, t_max - t)  # distance to the nearer end
    ramp = edge < taper
    w = np.where(ramp, 0.5 - 0.5 * np.cos(a * edge), 1.0)
    sign = np.where(t < t_max - t, 1.0, -1.0)  # d(edge)/dt
    dw = np.where(ramp, 0.5 * a * np.sin(a * edge) * sign, 0.0)
    ddw = np.where(ramp, 0.5 * a * a * np.cos(a * edge), 0.0)
    y, yd, ydd = chirp(t, amplitude, f_max, t_max)
    return w * y, dw * y + w * yd, ddw * y + 2 * dw * yd + w * ydd


def synthetic_log(
    loes: Loes,
    *,
    noise=0.001,
    seed=0,
    rate_hz=100.0,
    amplitude=-0.05,
    f_max=1.0,
    chirp=20.0,
    start=2.0,
    settle=3.0,
    taper=1.0,
    y0=0.0,
    z0=1.0,
) -> FlightLog:
    """A log of the LOES ``loes`` on a tapered chirp ÿ_Q: hover ``start`` s, chirp ``chirp`` s to
    ``f_max`` Hz, ``settle`` s more; sampled at ``rate_hz`` with ``noise`` m of position noise."""
    duration = start + chirp + settle
    knots = np.arange(0.0, duration + KNOT, KNOT)
    accel = tapered_chirp(knots - start, amplitude, f_max, chirp, taper)[2]
    accel[(knots < start) | (knots > start + chirp)] = 0.0
    builder = DiagramBuilder()
    source = builder.AddNamedSystem(
        "ydd_Q", TrajectorySource(PiecewisePolynomial.FirstOrderHold(knots, accel[None, :]))
    )
    plant = builder.AddSystem(loes.linear_system())
    builder.Connect(source.get_output_port(), plant.get_input_port())
    logger = LogVectorOutput(plant.get_output_port(), builder, 1.0 / rate_hz)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta3", max_step_size=KNOT, use_error_control=False
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    plant.GetMyMutableContextFromRoot(context).SetContinuousState([y0, 0.0, 0.0, 0.0])
    simulator.AdvanceTo(duration)
    log = logger.FindLog(context)
    t, x = log.sample_times(), log.data()
    y_e = x[2]  # Eq 9's third state, also with a zero b1 (see Loes.B)
    rng = np.random.default_rng(seed)
    y_Q = x[0] + noise * rng.standard_normal(t.size)
    z_Q = z0 + noise * rng.standard_normal(t.size)
    y_P = x[0] + y_e + noise * rng.standard_normal(t.size)
    z_P = z0 - GRAVITY / loes.wn**2 + noise * rng.standard_normal(t.size)
    y_r = y0 + tapered_chirp(t - start, amplitude, f_max, chirp, taper)[0]
    return FlightLog.from_arrays(t, y_Q, z_Q, y_P, z_P, y_r=y_r)
