"""ẏ_Q and ÿ_Q from sampled positions by a centred Savitzky–Golay filter (paper §IV-A, Fig 3b–c).

The paper differentiates y_Q twice. A centred polynomial fit of degree 4 over 2M+1 samples gives
the second derivative with a gain error ≈ c·(ωMh)⁴; M is the widest window whose gain error at
f_max is ≤ 0.1 %, so the band of Eq 15 sees ÿ_Q undistorted while the noise above it is smoothed.
Only the samples whose window fits in the log are used ("valid" edges): M samples are dropped at
each end, by the batch estimator and by the online identifier alike, so both see the same samples.

See docs/identification.md#the-estimate.
"""

import functools

import numpy as np
from scipy.signal import savgol_coeffs

__all__ = ["POLYORDER", "GAIN_TOLERANCE", "half_width", "coefficients", "gain_error", "derivative"]

POLYORDER = 4  # exact for quartics; the 2nd-derivative gain error grows as (ωMh)⁴
GAIN_TOLERANCE = 1e-3  # largest relative gain error of ÿ_Q tolerated at f_max
MIN_HALF_WIDTH = 3  # 7 samples: the shortest window a quartic fit allows
MAX_HALF_WIDTH_S = 0.25  # s: longer windows only cost samples at the ends


@functools.lru_cache(maxsize=64)
def coefficients(rate_hz, half_width, deriv):
    """Dot-product weights (2M+1,) of the ``deriv``-th derivative at the window centre."""
    return savgol_coeffs(2 * half_width + 1, POLYORDER, deriv=deriv, delta=1.0 / rate_hz, use="dot")


def gain_error(rate_hz, half_width, f):
    """|H(jω)/(jω)² − 1| of the second-derivative filter at frequency ``f`` (Hz)."""
    w = 2.0 * np.pi * f
    lags = np.arange(-half_width, half_width + 1) / rate_hz
    response = coefficients(rate_hz, half_width, 2) @ np.exp(1j * w * lags)
    return abs(response / -(w * w) - 1.0)


@functools.lru_cache(maxsize=64)
def half_width(rate_hz, f_max):
    """M of the widest window with gain error ≤ :data:`GAIN_TOLERANCE` at ``f_max`` (≥ 3)."""
    m = max(MIN_HALF_WIDTH, int(MAX_HALF_WIDTH_S * rate_hz))
    while m > MIN_HALF_WIDTH and gain_error(rate_hz, m, f_max) > GAIN_TOLERANCE:
        m -= 1
    return m


def derivative(x, rate_hz, half_width, deriv):
    """The ``deriv``-th derivative of ``x`` at the samples M..N−1−M (length N − 2M)."""
    c = coefficients(rate_hz, half_width, deriv)
    return np.lib.stride_tricks.sliding_window_view(np.asarray(x, dtype=float), c.size) @ c
