"""Spectra of the logged signals on the identification band (paper Eq 13–15).

The band is the bins k = 1..m with Δf = Fs/N and m = ⌊f_max/Δf⌋ (Eq 15). The regression of
Eq 11–12 is in continuous time, so bin k stands for the angular frequency ω_k = 2πk·Fs/N in rad/s
(the paper's Δω = Δf·2π/Fs is the same bin in rad per sample).

See docs/identification.md#the-estimate.
"""

import numpy as np

from quadload_drake.common.errors import InputError

__all__ = [
    "band",
    "dft_direct",
    "dft",
    "recursive_dft_step",
    "recursive_dft_block",
    "rotation_powers",
    "recursive_dft",
    "recursive_dft_spectrum",
]


def band(n, rate_hz, f_max):
    """Bins and angular frequencies of Eq 15.

    Returns
    -------
    k : ndarray of int, the bins 1..m with m = ⌊f_max·N/Fs⌋.
    omega : ndarray, ω_k = 2πk·Fs/N in rad/s.
    """
    m = int(np.floor(f_max * n / rate_hz * (1.0 + 1e-12)))
    if m < 1:
        raise InputError(
            f"the band is empty: f_max = {f_max:g} Hz is below Δf = Fs/N = "
            f"{rate_hz / n:.4g} Hz (fewer samples than one period at f_max)"
        )
    k = np.arange(1, m + 1)
    return k, 2.0 * np.pi * k * rate_hz / n


def dft_direct(x, k):
    """Eq 13, the DFT sum x̃[k] = Σ_i x[i]·W_N^{ki}, W_N = e^{−j2π/N}, for bins ``k``.

    ``x`` has the samples along its last axis (several signals may be stacked in rows).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    return x @ np.exp(-2j * np.pi * np.outer(np.arange(n), k) / n)


def dft(x, k):
    """Eq 13 for bins ``k`` computed by the FFT (the same numbers as :func:`dft_direct`)."""
    return np.fft.rfft(np.asarray(x, dtype=float), axis=-1)[..., k]


def recursive_dft_step(state, x, rotation):
    """One sample of Eq 14: x̃_k[n] = x[n] + W_N^{−k}·x̃_k[n−1], all bins at once.

    ``state`` has shape (signals, bins), ``x`` (signals,), ``rotation`` = W_N^{−k} (bins,).
    """
    return x[:, None] + rotation * state


def rotation_powers(k, n, count):
    """W_N^{−kp} for p = 0..``count`` (rows) and the bins ``k`` (columns): the steps of
    :func:`recursive_dft_block`."""
    return np.exp(2j * np.pi * np.outer(np.arange(count + 1), k) / n)


def recursive_dft_block(state, x, powers):
    """B samples of Eq 14 at once:
    x̃_k[n+B] = W_N^{−kB}·x̃_k[n] + Σ_j W_N^{−k(B−1−j)}·x[n+1+j], j = 0..B−1
    (the same sums as B :func:`recursive_dft_step` calls, rounded in another order).

    ``state`` (signals, bins), ``x`` (signals, B), ``powers`` = :func:`rotation_powers` of at
    least B steps.
    """
    b = x.shape[-1]
    return powers[b] * state + x @ powers[b - 1 :: -1]


def recursive_dft_spectrum(state, rotation):
    """x̃[k] = x̃_k[N] of Eq 14: one more step with x[N] = 0 puts the phase origin at sample 0.

    Before the last sample it is the partial sum Σ_{i≤n} x[i]·e^{−jω_k(t_i − t_{n+1})}, phase
    origin one period after the newest sample.
    """
    return rotation * state


def recursive_dft(x, k):
    """Eq 14 run over all samples of ``x`` (signals in rows); equals :func:`dft_direct`."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    rotation = np.exp(2j * np.pi * np.asarray(k) / x.shape[-1])
    state = np.zeros((x.shape[0], len(k)), dtype=complex)
    for sample in x.T:
        state = recursive_dft_step(state, sample, rotation)
    return recursive_dft_spectrum(state, rotation)
