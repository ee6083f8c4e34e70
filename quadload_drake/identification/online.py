"""The identifier running in the flight: the recursive DFT (Eq 14) at the mocap rate, the running
Eq 17 estimate as an output (paper §II-C: the recursive DFT is what makes it real-time).

Sample n, taken at ``offset + n/rate_hz``, enters a (2M+1)-sample window whose centre gives ÿ_Q
(the batch differentiator's weights) and y_e, and that pair updates the spectra by one Eq 14
step; after the last sample the estimate is the batch estimate
(:func:`~quadload_drake.identification.estimator.identify` on the same samples). Before the end
the running estimate is Eq 17 on the partial spectra, whose transient term models the current end
and assumes the log started at rest (the identification flight starts in hover). Fed by a
``ZeroOrderHold`` of the same period, an ``offset`` in (0, period) reads each sample after it
is held.

See docs/identification.md#the-estimate.
"""

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from quadload_drake.identification import differentiate
from quadload_drake.identification.dft import band, recursive_dft_spectrum, recursive_dft_step
from quadload_drake.identification.estimator import DEFAULT_F_MAX, fit_spectra

__all__ = ["OnlineLoesIdentifier"]


class OnlineLoesIdentifier(LeafSystem):
    """Input ``positions`` = (y_Q, z_Q, y_P, z_P) (m); outputs ``estimate`` = (K, ω_n, ζ) (NaN
    until one period at f_max is in) and ``samples`` (how many samples the DFT holds, ≤ N).

    Parameters
    ----------
    rate_hz : sampling rate (the mocap's).
    n_samples : samples the flight will deliver; the DFT length is N = n_samples − 2M (Eq 14
        needs N before the first sample: W_N fixes the bins). Later samples are ignored.
    f_max, numerator, method : as :func:`~quadload_drake.identification.estimator.identify`.
    refresh_period : seconds between running estimates (the last sample always gets one).
    offset : time of the first sample (s).
    grid : (s, optional) the period of the flight's other events, when the sampling instants
        are on it (``offset`` and the period whole multiples of it): the samples are then taken
        at its instants k·grid, not at offset + n/rate_hz, which rounding puts a hair apart from
        them (each such pair cuts an integrator step shorter than a microsecond).
    """

    def __init__(self, rate_hz, n_samples, f_max=DEFAULT_F_MAX, numerator="k", method="transient",
                 refresh_period=0.5, offset=0.0, grid=None):
        super().__init__()
        self.rate_hz = float(rate_hz)
        self.half_width = differentiate.half_width(self.rate_hz, f_max)
        self.N = int(n_samples) - 2 * self.half_width
        self._k, self._omega = band(self.N, self.rate_hz, f_max)
        self.band_hz = (self._omega[0] / (2 * np.pi), self._omega[-1] / (2 * np.pi))
        self._rotation = np.exp(2j * np.pi * self._k / self.N)        # W_N^{−k}
        self._weights = differentiate.coefficients(self.rate_hz, self.half_width, 2)
        self._options = (numerator, method)
        self._refresh = max(1, int(round(refresh_period * self.rate_hz)))
        self._first_estimate = int(np.ceil(self.rate_hz / f_max))
        width = 2 * self.half_width + 1
        m = self._k.size
        # Discrete state: spectra of (y_e, ÿ_Q) as complex pairs | window of (y_Q, y_e) | estimate | count.
        self._spectra = slice(0, 4 * m)
        self._window = slice(4 * m, 4 * m + 2 * width)
        self._estimate = slice(4 * m + 2 * width, 4 * m + 2 * width + 3)
        initial = np.zeros(4 * m + 2 * width + 4)
        initial[self._estimate] = np.nan
        self._width, self._m = width, m
        self._state = self.DeclareDiscreteState(initial)
        self._positions = self.DeclareVectorInputPort("positions", 4)
        period = 1.0 / self.rate_hz
        ticks = (None if grid is None else (round(period / grid), round(offset / grid)))
        if ticks is None or not np.allclose(np.array(ticks) * grid, (period, offset),
                                            rtol=0.0, atol=1e-12):
            self._grid = None
            self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        else:   # every ticks[0]-th instant of the grid, from the ticks[1]-th
            self._grid, self._every, self._first = grid, *ticks
            self.DeclarePeriodicDiscreteUpdateEvent(grid, 0.0, self._update)
        self.DeclareVectorOutputPort("estimate", 3, self._calc_estimate, {self.xd_ticket()})
        self.DeclareVectorOutputPort("samples", 1, self._calc_samples, {self.xd_ticket()})

    def _update(self, context, discrete_state):
        if self._grid is not None:
            tick = round(context.get_time() / self._grid) - self._first
            if tick < 0 or tick % self._every:
                return EventStatus.DidNothing()
        x = np.array(context.get_discrete_state_vector().get_value())
        received = int(x[-1])
        if received >= self.N + 2 * self.half_width:
            return EventStatus.DidNothing()
        y_Q, _, y_P, _ = self._positions.Eval(context)
        window = x[self._window].reshape(2, self._width)
        window[:, :-1] = window[:, 1:]
        window[:, -1] = (y_Q, y_P - y_Q)
        x[self._window] = window.ravel()
        x[-1] = received + 1
        absorbed = received + 2 - self._width             # DFT samples after this update
        if absorbed > 0:
            spectra = x[self._spectra].view(complex).reshape(2, self._m)
            sample = np.array([window[1, self.half_width], window[0] @ self._weights])
            spectra = recursive_dft_step(spectra, sample, self._rotation)
            x[self._spectra] = spectra.view(float).ravel()
            if absorbed == self.N or (absorbed >= self._first_estimate and absorbed % self._refresh == 0):
                Ye, U = recursive_dft_spectrum(spectra, self._rotation)
                fit = fit_spectra(Ye, U, self._omega, self.rate_hz, *self._options)
                x[self._estimate] = (fit.K, fit.wn, fit.zeta)
        discrete_state.get_mutable_vector().SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_estimate(self, context, output):
        output.SetFromVector(context.get_discrete_state_vector().get_value()[self._estimate])

    def _calc_samples(self, context, output):
        received = context.get_discrete_state_vector().get_value()[-1]
        output.SetFromVector([max(0.0, received + 1 - self._width)])
