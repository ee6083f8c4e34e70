"""The LOES from a flight log: frequency-domain least squares of paper Eq 11–12 and 16–17.

At each bin ω_k of the band (Eq 15), with Ỹ the DFT of y_e and Ũ that of ÿ_Q, the equation error is

    (jω)²Ỹ = −2ζω_n·(jω)Ỹ − ω_n²·Ỹ [+ b1·(jω)Ũ] + K·Ũ [+ T(jω)]            (Eq 11–12)

The paper's estimator ("paper") has no T and holds only for a log that starts and ends at rest.
The default ("transient") estimates with the parameters the transient term of a finite record
(Pintelon & Schoukens), T(jω) = Fs·(c₀ + c₁·jω) with real c₀, c₁, its columns
e^{jω_k h/2}·(1, jω_k); the derivation is in docs/identification.md#the-estimate.
"""

import dataclasses

import numpy as np
from scipy.signal import cont2discrete, lfilter

from quadload_drake.common.errors import InputError
from quadload_drake.identification import differentiate
from quadload_drake.identification.dft import band, dft
from quadload_drake.identification.loes import Loes
from quadload_drake.identification.logs import FlightLog

__all__ = [
    "METHODS",
    "NUMERATORS",
    "DEFAULT_F_MAX",
    "LoesEstimate",
    "SpectralFit",
    "fit_spectra",
    "identify",
]

METHODS = ("transient", "paper")
NUMERATORS = ("k", "zero")
DEFAULT_F_MAX = 1.5  # Hz: covers a 0.7 Hz chirp and pendulums with L ≳ 0.15 m (f_n ≤ 1.25 Hz)

# Thresholds of the warnings (why an estimate should not be trusted).
RESONANCE_MARGIN = 1.2  # the band must reach 1.2 f_n so both flanks of the peak are fitted
SWING_TO_NOISE = 5.0  # y_e RMS below 5x the measurement noise is a tiny swing
CONDITION_LIMIT = 1e8  # condition number of the column-scaled Re(XᴴX)
FIT_MINIMUM = 80.0  # % below which the LOES does not explain the swing
AT_REST_NOISE = 5.0  # a log end is at rest when y_e's RMS over 1 s is below 5x the noise
AT_REST_SWING = 0.05  # ... or below 5 % of the whole swing's RMS


@dataclasses.dataclass(frozen=True)
class SpectralFit:
    """Solution of Eq 17 on one band: parameters, condition numbers, relative residual, and the
    standard error of ω_n (rad/s) from the least squares' covariance."""

    K: float
    wn: float
    zeta: float
    b1: float
    theta: np.ndarray
    condition_number: float
    condition_number_scaled: float
    residual: float
    wn_std: float = float("nan")


def regression(Ye, U, omega, rate_hz, numerator="k", method="transient"):
    """Ỹ (m,) and X̃ (m, p) of Eq 12; columns (jω)Ỹ, Ỹ, [(jω)Ũ], Ũ, [transient e^{jωh/2}(1, jω)]."""
    jw = 1j * omega
    columns = [jw * Ye, Ye] + ([jw * U] if numerator == "zero" else []) + [U]
    if method == "transient":
        origin = np.exp(jw / (2.0 * rate_hz))
        columns += [origin, origin * jw]
    return jw * jw * Ye, np.column_stack(columns)


def fit_spectra(Ye, U, omega, rate_hz, numerator="k", method="transient") -> SpectralFit:
    """Eq 16–17: θ̂ = Re(X̃ᴴX̃)⁻¹ Re(X̃ᴴỸ), solved as the stacked real least squares it is.

    θ = (−2ζω_n, −ω_n², [b1], K, [c₀, c₁]). ω_n is NaN when the estimate of ω_n² is not positive.
    The condition numbers are of Re(X̃ᴴX̃) as is and with unit-norm columns (the warnings use it);
    ω_n's standard error is σ(θ₂)/(2ω_n), σ² the residual's variance per degree of freedom.
    """
    Y, X = regression(Ye, U, omega, rate_hz, numerator, method)
    A = np.vstack([X.real, X.imag])
    b = np.concatenate([Y.real, Y.imag])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0.0] = 1.0
    scaled = A / scale
    solution, _, rank, singular = np.linalg.lstsq(scaled, b, rcond=None)
    theta = solution / scale
    wn = float(np.sqrt(-theta[1])) if theta[1] < 0.0 else float("nan")
    zero = numerator == "zero"
    singular_full = np.linalg.svd(A, compute_uv=False)

    def condition(s):
        return float((s[0] / s[-1]) ** 2) if s[-1] > 0.0 else float("inf")

    residuals = b - A @ theta
    dof = A.shape[0] - A.shape[1]
    wn_std = float("nan")
    if dof > 0 and rank == A.shape[1] and np.isfinite(wn):
        variance = (residuals @ residuals / dof) * np.linalg.inv(scaled.T @ scaled)[1, 1]
        wn_std = float(np.sqrt(variance) / scale[1] / (2.0 * wn))
    return SpectralFit(
        K=float(theta[3 if zero else 2]),
        wn=wn,
        zeta=float(-theta[0] / (2.0 * wn)),
        b1=float(theta[2]) if zero else 0.0,
        theta=theta,
        condition_number=condition(singular_full),
        condition_number_scaled=condition(singular),
        residual=float(np.linalg.norm(residuals) / max(np.linalg.norm(b), np.finfo(float).tiny)),
        wn_std=wn_std,
    )


@dataclasses.dataclass(frozen=True)
class LoesEstimate:
    """An identified LOES (Eq 8) with what it rests on.

    K (-), wn (rad/s), zeta (-), b1 (s; 0 unless numerator "zero"); the band (Hz) of Eq 15; N the
    DFT length and n_samples the log's; Fs (Hz); the condition numbers of Re(X̃ᴴX̃); fit_percent =
    100·(1 − ‖y−ŷ‖/‖y−ȳ‖) of the LOES simulated on the measured ÿ_Q against y_e; residual =
    ‖Ỹ − X̃θ̂‖/‖Ỹ‖; warnings (why not to trust it; empty when fine); the samples used (t, ÿ_Q,
    y_e) and the simulated ŷ_e; wn_std, ω_n's standard error (rad/s, ``fit_spectra``).
    """

    K: float
    wn: float
    zeta: float
    b1: float
    method: str
    numerator: str
    band_hz: tuple[float, float]
    N: int
    n_samples: int
    rate_hz: float
    condition_number: float
    condition_number_scaled: float
    fit_percent: float
    residual: float
    warnings: tuple[str, ...]
    t: np.ndarray = dataclasses.field(repr=False, compare=False)
    u: np.ndarray = dataclasses.field(repr=False, compare=False)
    y_e: np.ndarray = dataclasses.field(repr=False, compare=False)
    y_e_model: np.ndarray = dataclasses.field(repr=False, compare=False)
    wn_std: float = float("nan")

    @property
    def loes(self) -> Loes:
        """The identified LOES; ``.loes.linear_system()`` is Eq 9 as a Drake ``LinearSystem``."""
        return Loes(K=self.K, wn=self.wn, zeta=self.zeta, b1=self.b1)

    def summary(self) -> dict:
        """JSON-ready numbers (NaN becomes None)."""

        def number(v):
            return None if not np.isfinite(v) else float(v)

        return {
            "K": number(self.K),
            "wn": number(self.wn),
            "wn_std": number(self.wn_std),
            "zeta": number(self.zeta),
            "b1": number(self.b1),
            "fit_percent": number(self.fit_percent),
            "band_hz": [float(f) for f in self.band_hz],
            "n_samples": self.n_samples,
            "n_dft": self.N,
            "rate_hz": self.rate_hz,
            "method": self.method,
            "numerator": self.numerator,
            "condition_number": number(self.condition_number),
            "condition_number_scaled": number(self.condition_number_scaled),
            "residual": number(self.residual),
            "warnings": list(self.warnings),
        }


def model_fit(fit: SpectralFit, u, y, rate_hz):
    """ŷ_e: the LOES on the measured ÿ_Q (first-order hold), its initial state and a constant
    offset (marker placement) fitted by least squares; returns (ŷ_e, fit %)."""
    if not np.isfinite(fit.wn):
        return np.full_like(y, np.nan), float("nan")
    numerator = [fit.b1, fit.K] if fit.b1 != 0.0 else [fit.K]
    num, den, _ = cont2discrete(
        (numerator, [1.0, 2.0 * fit.zeta * fit.wn, fit.wn**2]), 1.0 / rate_hz, method="foh"
    )
    num = np.ravel(num)
    forced = lfilter(num, den, u)
    zeros = np.zeros_like(u)
    basis = np.column_stack(
        [lfilter(num, den, zeros, zi=e)[0] for e in np.eye(len(den) - 1)] + [np.ones_like(u)]
    )
    free, *_ = np.linalg.lstsq(basis, y - forced, rcond=None)
    model = forced + basis @ free
    return model, float(100.0 * (1.0 - np.linalg.norm(y - model) / np.linalg.norm(y - y.mean())))


def noise_std(x):
    """Measurement noise of a smooth signal from its second differences (robust, MAD)."""
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def diagnose(fit, band_hz, y, rate_hz, f_max, method, half_width, fit_percent):
    """Warnings saying why the numbers should not be trusted (poor excitation, bad fit)."""
    warnings = []
    if not np.isfinite(fit.wn) or fit.zeta <= 0.0:
        warnings.append(
            "non-physical estimate (ω_n² ≤ 0 or ζ ≤ 0): the log does not show a "
            "damped pendulum in the band"
        )
    else:
        f_n = fit.wn / (2.0 * np.pi)
        band = f"the band {band_hz[0]:.3g}–{band_hz[1]:.3g} Hz"
        if f_n < band_hz[0]:
            warnings.append(
                f"the pendulum resonance {f_n:.3g} Hz is below {band}: the log is "
                f"too short to resolve it (the band starts at 1/duration; log longer)"
            )
        elif f_n > band_hz[1] / RESONANCE_MARGIN:
            where = "below" if f_n > band_hz[1] else "too close to"
            top = RESONANCE_MARGIN * f_n
            warnings.append(
                f"{band} ends {where} the pendulum resonance {f_n:.3g} Hz; the fit "
                f"needs a band reaching {RESONANCE_MARGIN:g}·f_n = {top:.3g} Hz: raise "
                f"f_max (identify's and the chirp's) to {top:.3g} Hz or more"
            )
    sigma = noise_std(y)
    swing = float(np.std(y))
    if swing < SWING_TO_NOISE * sigma:
        warnings.append(
            f"tiny swing: y_e RMS {swing * 1e3:.3g} mm is below {SWING_TO_NOISE:g}x the "
            f"measurement noise ({sigma * 1e3:.2g} mm)"
        )
    if fit.condition_number_scaled > CONDITION_LIMIT:
        warnings.append(
            f"ill-conditioned regression: cond Re(XᴴX) = {fit.condition_number_scaled:.2g} "
            f"(scaled columns) > {CONDITION_LIMIT:.0e}"
        )
    if np.isfinite(fit_percent) and fit_percent < FIT_MINIMUM:
        warnings.append(
            f"poor fit: the LOES explains {fit_percent:.1f} % of y_e (< {FIT_MINIMUM:g} %)"
        )
    if differentiate.gain_error(rate_hz, half_width, f_max) > 10.0 * differentiate.GAIN_TOLERANCE:
        warnings.append(
            f"f_max {f_max:g} Hz is too close to Fs = {rate_hz:.4g} Hz for ÿ_Q: "
            f"its gain error is {differentiate.gain_error(rate_hz, half_width, f_max):.1%}"
        )
    second = max(int(rate_hz), 2)
    ends = [
        name
        for name, part in (("start", y[:second]), ("end", y[-second:]))
        if np.std(part) > max(AT_REST_NOISE * sigma, AT_REST_SWING * swing)
    ]
    if method == "paper" and ends:
        warnings.append(
            f"the load swings at the {' and '.join(ends)} of the log: the paper's plain "
            "Eq 16–17 estimate is biased (use method 'transient')"
        )
    return tuple(warnings)


def identify(
    log: FlightLog,
    f_max: float = DEFAULT_F_MAX,
    numerator: str = "k",
    method: str = "transient",
    half_width: int | None = None,
) -> LoesEstimate:
    """Identify the LOES of Eq 8 from a log: ÿ_Q by Savitzky–Golay, DFT on the band, Eq 17.

    Parameters
    ----------
    log : the positions, uniformly sampled.
    f_max : top of the band (Hz), Eq 15; below the Nyquist rate Fs/2.
    numerator : "k" (Eq 8: K alone) or "zero" (b1·s + K, the paper's restated X̃).
    method : "transient" (bias-free, default) or "paper" (plain Eq 16–17).
    half_width : M of the differentiator; by default :func:`differentiate.half_width`.

    Raises
    ------
    InputError : f_max not in (0, Fs/2), a log shorter than one period at f_max, or too few bins.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    if numerator not in NUMERATORS:
        raise InputError(f"unknown numerator {numerator!r}: use one of {', '.join(NUMERATORS)}")
    fs = log.rate_hz
    if not 0.0 < f_max < fs / 2.0:
        raise InputError(
            f"f_max = {f_max:g} Hz must be positive and below the Nyquist rate "
            f"Fs/2 = {fs / 2.0:.4g} Hz"
        )
    duration = log.n / fs
    if duration < 1.0 / f_max:
        raise InputError(
            f"the log holds {log.n} samples ({duration:.3g} s), fewer than one period "
            f"at f_max = {f_max:g} Hz ({1.0 / f_max:.3g} s)"
        )
    M = differentiate.half_width(fs, f_max) if half_width is None else half_width
    if log.n <= 2 * M + 2:
        raise InputError(
            f"the log holds {log.n} samples; the differentiator needs more than {2 * M + 2}"
        )
    u = differentiate.derivative(log.y_Q, fs, M, 2)
    y = log.y_e[M : log.n - M]
    k, omega = band(y.size, fs, f_max)
    unknowns = 3 + (numerator == "zero") + 2 * (method == "transient")
    if 2 * k.size < unknowns + 1:
        raise InputError(
            f"the band holds {k.size} bins, too few for {unknowns} unknowns: "
            f"use a longer log or a higher f_max"
        )
    Ye, U = dft(np.vstack([y, u]), k)
    fit = fit_spectra(Ye, U, omega, fs, numerator, method)
    band_hz = (float(omega[0] / (2 * np.pi)), float(omega[-1] / (2 * np.pi)))
    model, fit_percent = model_fit(fit, u, y, fs)
    return LoesEstimate(
        K=fit.K,
        wn=fit.wn,
        zeta=fit.zeta,
        b1=fit.b1,
        method=method,
        numerator=numerator,
        band_hz=band_hz,
        N=y.size,
        n_samples=log.n,
        rate_hz=fs,
        condition_number=fit.condition_number,
        condition_number_scaled=fit.condition_number_scaled,
        fit_percent=fit_percent,
        residual=fit.residual,
        warnings=log.repairs + diagnose(fit, band_hz, y, fs, f_max, method, M, fit_percent),
        t=log.t[M : log.n - M],
        u=u,
        y_e=y,
        y_e_model=model,
        wn_std=fit.wn_std,
    )
