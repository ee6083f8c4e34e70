"""Motion capture and the desktop's state estimate, from Drake primitives.

The markers' true positions (y_Q, z_Q, y_P, z_P) get Gaussian noise (``RandomSource``, seeded
through the context), are sampled at the capture rate (``ZeroOrderHold``) and arrive after the
capture latency (``DiscreteTimeDelay``). The desktop estimates positions and velocities with a
steady-state Kalman filter of a constant-velocity model per channel (a discrete ``LinearSystem``):
the controller sees only what the cameras see, velocities included (paper §IV).

Design notes: docs/method.md#the-flight-diagram.
"""

import numpy as np
import scipy.linalg
from pydrake.common import RandomDistribution
from pydrake.common.containers import namedview
from pydrake.systems.primitives import (
    Adder,
    DiscreteTimeDelay,
    Gain,
    LinearSystem,
    RandomSource,
    ZeroOrderHold,
)

__all__ = [
    "MARKERS",
    "ESTIMATE_NAMES",
    "Estimate",
    "tracking_filter",
    "add_motion_capture",
    "add_markers",
    "add_estimator",
    "add_delay",
    "DELAY_TICK",
    "estimated_loes_state",
    "hold_delay",
    "start_markers",
    "start_estimate",
]

MARKERS = ("y_Q", "z_Q", "y_P", "z_P")
ESTIMATE_NAMES = MARKERS + ("yd_Q", "zd_Q", "yd_P", "zd_P")
Estimate = namedview("Estimate", ESTIMATE_NAMES)  # the estimator's output by name: Estimate(v).yd_P
DELAY_TICK = 0.005  # s: time quantum of the latency and link delays (the onboard loop period).
ACCELERATION_STD = 8.0  # m/s²: the filter's white-acceleration model, aggressive-manoeuvre scale.


def estimated_loes_state(estimate):
    """The LOES state (y_Q, ẏ_Q, y_e, ẏ_e) of Eq 9 the 8-vector estimate (``ESTIMATE_NAMES``)
    gives."""
    e = Estimate(estimate)
    return np.array([e.y_Q, e.yd_Q, e.y_P - e.y_Q, e.yd_P - e.yd_Q])


def tracking_filter(period, noise_std, channels=4):
    """Steady-state Kalman filter x̂ ← (I − KH) F x̂ + K z for (position, velocity) per channel.

    The state and output are (positions, velocities), the estimate after the latest sample.
    """
    F = np.array([[1.0, period], [0.0, 1.0]])
    G = np.array([[0.5 * period**2], [period]])
    H = np.array([[1.0, 0.0]])
    Q = G @ G.T * ACCELERATION_STD**2
    R = np.array([[max(noise_std, 1e-5) ** 2]])
    P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # prior covariance
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    A1, B1 = (np.eye(2) - K @ H) @ F, K
    # Interleave to the (positions…, velocities…) layout.
    A = np.kron(A1, np.eye(channels))
    B = np.kron(B1, np.eye(channels))
    return LinearSystem(A, B, np.eye(2 * channels), np.zeros((2 * channels, channels)), period)


def add_delay(builder, seconds, size, name):
    """A ``DiscreteTimeDelay`` of ``seconds`` rounded to the tick, or None for no delay."""
    steps = int(round(seconds / DELAY_TICK))
    if steps == 0:
        return None
    return builder.AddNamedSystem(name, DiscreteTimeDelay(DELAY_TICK, steps, size))


def hold_delay(delay, root_context, value):
    """Fill the ``DiscreteTimeDelay`` ``delay`` (None: no delay) with ``value`` at every tick, as
    if it had carried that value for ever (in the diagram's ``root_context``)."""
    if delay is None:
        return
    context = delay.GetMyMutableContextFromRoot(root_context)
    size = context.get_discrete_state_vector().size()
    context.SetDiscreteState(np.tile(value, size // len(value)))


def start_markers(root_context, sampler, latency):
    """Start the cameras as if they had watched the markers at rest where they are now: the
    sampler holds the first capture (noise included) and the latency is full of it. Returns
    that capture."""
    sampler_context = sampler.GetMyMutableContextFromRoot(root_context)
    markers = sampler.get_input_port(0).Eval(sampler_context)
    sampler_context.SetDiscreteState(markers)
    hold_delay(latency, root_context, markers)
    return markers


def start_estimate(root_context, estimator, markers):
    """Start the estimator at rest at the capture ``markers`` (the first frame)."""
    estimator.GetMyMutableContextFromRoot(root_context).SetDiscreteState(
        np.concatenate([markers, np.zeros(len(markers))])
    )


def add_markers(builder, positions_port, world):
    """Wire the cameras after ``positions_port``: noise → sampling → latency, all ``world``'s
    (the truth).

    Returns ``(captured, sampler, latency, frame)``: ``captured`` is the output port of what the
    cameras see (noise included, before sampling), ``latency`` is None without latency, and
    ``frame`` the port of the frames as they reach the desktop.
    """
    mc = world.motion_capture
    period = 1.0 / mc.rate_hz
    source = positions_port
    if mc.noise_std > 0.0:
        noise = builder.AddNamedSystem(
            "marker_noise", RandomSource(RandomDistribution.kGaussian, 4, period)
        )
        scale = builder.AddNamedSystem("noise_std", Gain(mc.noise_std, 4))
        adder = builder.AddNamedSystem("noisy_markers", Adder(2, 4))
        builder.Connect(noise.get_output_port(0), scale.get_input_port(0))
        builder.Connect(positions_port, adder.get_input_port(0))
        builder.Connect(scale.get_output_port(0), adder.get_input_port(1))
        source = adder.get_output_port(0)
    sampler = builder.AddNamedSystem("mocap", ZeroOrderHold(period, 4))
    builder.Connect(source, sampler.get_input_port(0))
    latency = add_delay(builder, mc.latency_s, 4, "mocap_latency")
    frame = sampler.get_output_port(0)
    if latency is not None:
        builder.Connect(frame, latency.get_input_port())
        frame = latency.get_output_port()
    return source, sampler, latency, frame


def add_estimator(builder, frame_port, lab):
    """The desktop's state estimator after ``frame_port`` (None: its input is left to the
    caller), tuned to the capture rate and noise the ``lab`` believes; its output is the
    8-vector estimate. (A ``LinearSystem`` draws from
    the random generator: added after the markers' noise, it leaves their realisation alone.)"""
    believed = lab.motion_capture
    estimator = builder.AddNamedSystem(
        "state_estimate", tracking_filter(1.0 / believed.rate_hz, believed.noise_std)
    )
    if frame_port is not None:
        builder.Connect(frame_port, estimator.get_input_port(0))
    return estimator


def add_motion_capture(builder, positions_port, world, lab=None):
    """The cameras (``add_markers``, ``world``'s) and the estimator after them
    (``add_estimator``, tuned to the ``lab``'s beliefs; default ``world``'s).

    Returns ``(captured, sampler, latency, estimator)`` (as ``add_markers``).
    """
    captured, sampler, latency, frame = add_markers(builder, positions_port, world)
    return captured, sampler, latency, add_estimator(builder, frame, lab or world)
