"""The chirp excitation of paper Eq 23 as a reference source.

    y_r(t) = y_0 + A sin(½ λ τ²),  τ = t − t_start ∈ [0, t_max],  λ = 2π f_max / t_max
    ẏ_r = A λ τ cos(½ λ τ²),   ÿ_r = A λ cos(½ λ τ²) − A λ² τ² sin(½ λ τ²)
Before the chirp it holds y_0; after it, the last position, both with zero derivatives.
"""

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

__all__ = ["ChirpSource", "chirp", "chirp_reference"]


def chirp(tau, amplitude, f_max, t_max):
    """(A sin(½ λ τ²), its first and second derivatives) of Eq 23 at τ (a float or an array),
    λ = 2π f_max / t_max: the sweep alone, without start point, hold or taper."""
    lam = 2.0 * math.pi * f_max / t_max
    phase = 0.5 * lam * tau * tau
    # (a float takes the math module's sin and cos: numpy's cost a microsecond on a scalar)
    s, c = (
        (math.sin(phase), math.cos(phase))
        if isinstance(phase, float)
        else (np.sin(phase), np.cos(phase))
    )
    return (
        amplitude * s,
        amplitude * lam * tau * c,
        amplitude * lam * c - amplitude * lam * lam * tau * tau * s,
    )


def chirp_reference(t, y0, amplitude, f_max, t_max, t_start=0.0):
    """(y_r, ẏ_r, ÿ_r) of Eq 23 at time t: y_0 before the chirp, the last position after it."""
    tau = min(max(t - t_start, 0.0), t_max)
    y, yd, ydd = chirp(tau, amplitude, f_max, t_max)
    if t - t_start < 0.0 or t - t_start > t_max:
        return y0 + y, 0.0, 0.0
    return y0 + y, yd, ydd


class ChirpSource(LeafSystem):
    """Output ``reference`` = (y_r, ẏ_r, ÿ_r) of Eq 23, a function of time only."""

    def __init__(self, y0, amplitude, f_max, t_max, t_start=0.0):
        super().__init__()
        self._args = (y0, amplitude, f_max, t_max, t_start)
        self.DeclareVectorOutputPort("reference", 3, self._calc, {self.time_ticket()})

    @classmethod
    def from_world(cls, world):
        c = world.chirp
        return cls(world.hover.y, c.amplitude, c.f_max, c.duration, c.start)

    def _calc(self, context, output):
        output.SetFromVector(chirp_reference(context.get_time(), *self._args))
