"""The identifier running in the flight: the recursive DFT (Eq 14) at the mocap rate, the running
Eq 17 estimate as an output (paper §II-C: the recursive DFT is what makes it real-time).

It samples its input at ``offset + n/rate_hz``; sample n enters a (2M+1)-sample window, whose
centre gives ÿ_Q (the batch differentiator's weights) and y_e, and that pair is one Eq 14 step
of the spectra. The samples wait in a buffer until the next running estimate (or until it is
full) and enter the spectra together, in the closed form of their Eq 14 steps
(:func:`~quadload_drake.identification.dft.recursive_dft_block`). The DFT therefore holds the
samples M..N−1−M of the ``n_samples`` received, the same as
:func:`~quadload_drake.identification.estimator.identify` on a log of those samples, and after
the last one its estimate is the batch estimate. Fed by a ``ZeroOrderHold`` of the same
period, an ``offset`` in (0, period) makes it read each sample after it is held (at the same
instant it would read the previous one: simultaneous discrete updates).

See docs/identification.md#the-estimate.
"""

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from pydrake.systems.framework import EventStatus, LeafSystem

from quadload_drake.identification import differentiate
from quadload_drake.identification.dft import (
    band,
    recursive_dft_block,
    recursive_dft_spectrum,
    rotation_powers,
)
from quadload_drake.identification.estimator import DEFAULT_F_MAX, fit_spectra

__all__ = ["OnlineLoesIdentifier"]


class OnlineLoesIdentifier(LeafSystem):
    """Input ``positions`` = (y_Q, z_Q, y_P, z_P) (m); outputs ``estimate`` = (K, ω_n, ζ) (NaN
    until one period at f_max is in) and ``samples`` (how many samples the DFT has taken, ≤ N;
    the newest of them enter the spectra at the next estimate).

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

    def __init__(
        self,
        rate_hz,
        n_samples,
        f_max=DEFAULT_F_MAX,
        numerator="k",
        method="transient",
        refresh_period=0.5,
        offset=0.0,
        grid=None,
    ):
        super().__init__()
        self.rate_hz = float(rate_hz)
        self.half_width = differentiate.half_width(self.rate_hz, f_max)
        self.N = int(n_samples) - 2 * self.half_width
        self._k, self._omega = band(self.N, self.rate_hz, f_max)
        self.band_hz = (self._omega[0] / (2 * np.pi), self._omega[-1] / (2 * np.pi))
        self._rotation = np.exp(2j * np.pi * self._k / self.N)  # W_N^{−k}
        self._weights = differentiate.coefficients(self.rate_hz, self.half_width, 2)
        self._options = (numerator, method)
        self._refresh = max(1, int(round(refresh_period * self.rate_hz)))
        self._first_estimate = int(np.ceil(self.rate_hz / f_max))
        width = 2 * self.half_width + 1
        m = self._k.size
        self._powers = rotation_powers(self._k, self.N, self._refresh)
        # The buffer holds the last 2M samples before the block and the block's (≤ refresh).
        held = width - 1 + self._refresh
        # Discrete state: spectra of (y_e, ÿ_Q) as complex pairs | buffer of (y_Q, y_e) |
        # estimate | samples in the buffer | samples received.
        self._spectra = slice(0, 4 * m)
        self._buffer = slice(4 * m, 4 * m + 2 * held)
        self._estimate = slice(4 * m + 2 * held, 4 * m + 2 * held + 3)
        initial = np.zeros(4 * m + 2 * held + 5)
        initial[self._estimate] = np.nan
        self._width, self._m, self._held = width, m, held
        self._state = self.DeclareDiscreteState(initial)
        self._positions = self.DeclareVectorInputPort("positions", 4)
        period = 1.0 / self.rate_hz
        ticks = None if grid is None else (round(period / grid), round(offset / grid))
        if ticks is None or not np.allclose(
            np.array(ticks) * grid, (period, offset), rtol=0.0, atol=1e-12
        ):
            self._grid = None
            self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        else:  # every ticks[0]-th instant of the grid, from the ticks[1]-th
            self._grid, self._every, self._first = grid, *ticks
            self.DeclarePeriodicDiscreteUpdateEvent(grid, 0.0, self._update)
        self.DeclareVectorOutputPort("estimate", 3, self._calc_estimate, {self.xd_ticket()})
        self.DeclareVectorOutputPort("samples", 1, self._calc_samples, {self.xd_ticket()})

    def _update(self, context, discrete_state):
        if self._grid is not None:
            tick = round(context.get_time() / self._grid) - self._first
            if tick < 0 or tick % self._every:
                return EventStatus.DidNothing()
        # (Drake fills discrete_state with the current state: it is updated in place.)
        x = discrete_state.get_mutable_vector().get_mutable_value()
        received, held = int(x[-1]), int(x[-2])
        if received >= self.N + 2 * self.half_width:
            return EventStatus.DidNothing()
        y_Q, _, y_P, _ = self._positions.Eval(context).tolist()
        start = self._buffer.start
        x[start + held], x[start + self._held + held] = y_Q, y_P - y_Q
        x[-1], x[-2] = received + 1, held + 1
        absorbed = received + 2 - self._width  # DFT samples after this update
        estimate = absorbed == self.N or (
            absorbed >= self._first_estimate and absorbed % self._refresh == 0
        )
        if absorbed > 0 and (estimate or held + 1 == self._held):
            spectra = x[self._spectra].view(complex).reshape(2, self._m)
            spectra[:] = self._absorb(x[self._buffer].reshape(2, self._held), held + 1, spectra)
            x[-2] = self._width - 1
            if estimate:
                Ye, U = recursive_dft_spectrum(spectra, self._rotation)
                fit = fit_spectra(Ye, U, self._omega, self.rate_hz, *self._options)
                x[self._estimate] = (fit.K, fit.wn, fit.zeta)
        return EventStatus.Succeeded()

    def _absorb(self, buffer, held, spectra):
        """The spectra after the buffer's block (its windows' centres, y_e and ÿ_Q); the buffer
        keeps its last 2M samples for the next block."""
        block = held - (self._width - 1)
        windows = sliding_window_view(buffer[0, :held], self._width)
        centre = buffer[1, self.half_width : self.half_width + block]
        spectra = recursive_dft_block(
            spectra, np.array([centre, windows @ self._weights]), self._powers
        )
        buffer[:, : self._width - 1] = buffer[:, block:held]
        return spectra

    def _calc_estimate(self, context, output):
        output.SetFromVector(context.get_discrete_state_vector().get_value()[self._estimate])

    def _calc_samples(self, context, output):
        received = context.get_discrete_state_vector().get_value()[-1]
        output.SetFromVector([max(0.0, received + 1 - self._width)])
