"""A plan given as the 50 Hz setpoint stream ``t,y_r,yd_r,ydd_r,y_e_pred`` (what ``plan --csv``
writes and a lab streams to its controller), usable wherever a planned swing is flown.

Design notes: docs/lab.md#setpoint-files.
"""

import dataclasses
from typing import Protocol

import numpy as np

from quadload_drake.common.errors import InputError
from quadload_drake.common.tables import read_table

__all__ = ["Plan", "SetpointPlan", "read_setpoints", "COLUMNS"]

COLUMNS = ("t", "y_r", "yd_r", "ydd_r", "y_e_pred")
MAX_STEP_S = 0.1  # s: setpoints further apart than this cannot describe a swing (ω_n·h > 0.3)
MIN_DURATION_S = 1.0  # s: a swing-up shorter than this is not one (half a pendulum period)


class Plan(Protocol):
    """What a flight reads of a swing-up plan, whoever made it (a ``SwingPlan`` planned here, a
    ``SetpointPlan`` read from a file): its final time t_F (s) and, at times ``t`` clamped to
    [0, t_F], arrays of the set-points, the load offset it predicts and its LOES state."""

    tf: float

    def reference(self, t):
        """(y_r, ẏ_r, ÿ_r) at t."""

    def y_e_pred(self, t):
        """The load offset y_e = y_P − y_Q predicted at t."""

    def loes_state(self, t):
        """(y_Q, ẏ_Q, y_e, ẏ_e) rows (4 × len(t)) at t."""


@dataclasses.dataclass(frozen=True)
class SetpointPlan:
    """Setpoints linearly interpolated in time, t from 0 to ``tf`` (s): a :class:`Plan`; ``y_e``
    holds the column y_e_pred of the file."""

    t: np.ndarray
    y_r: np.ndarray
    yd_r: np.ndarray
    ydd_r: np.ndarray
    y_e: np.ndarray

    @property
    def tf(self) -> float:
        return float(self.t[-1])

    def _at(self, values, t):
        return np.interp(np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.tf), self.t, values)

    def reference(self, t):
        """(y_r, ẏ_r, ÿ_r) at t (arrays; clamped to [0, t_F])."""
        return self._at(self.y_r, t), self._at(self.yd_r, t), self._at(self.ydd_r, t)

    def y_e_pred(self, t):
        """The predicted load offset y_e at t (clamped to [0, t_F])."""
        return self._at(self.y_e, t)

    def loes_state(self, t):
        """(y_Q, ẏ_Q, y_e, ẏ_e) rows at t; ẏ_e by differentiating the predicted y_e."""
        return np.array(
            [
                self._at(self.y_r, t),
                self._at(self.yd_r, t),
                self._at(self.y_e, t),
                self._at(np.gradient(self.y_e, self.t), t),
            ]
        )


def read_setpoints(path) -> SetpointPlan:
    """Read and check a setpoint CSV (``quadload_drake.common.tables``' rules; every cell a finite
    number); errors are :class:`InputError` naming the problem."""
    columns = read_table(path, {name: name for name in COLUMNS})
    if len(columns["t"]) < 2:
        raise InputError(f"{path}: needs at least two rows of setpoints, got {len(columns['t'])}")
    table = np.column_stack([columns[name] for name in COLUMNS])
    t = table[:, 0]
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: t must start at 0 and increase strictly")
    if t[-1] < MIN_DURATION_S:
        raise InputError(
            f"{path}: the plan lasts {t[-1]:g} s; a swing-up takes at least {MIN_DURATION_S:g} s"
        )
    if np.max(np.diff(t)) > MAX_STEP_S * (1.0 + 1e-9):  # (0.8 − 0.7 is 0.1 + 1e-16 in floats)
        raise InputError(
            f"{path}: setpoints {np.max(np.diff(t)):g} s apart; a swing needs them at most "
            f"{MAX_STEP_S:g} s apart (plan --csv writes them at 50 Hz)"
        )
    return SetpointPlan(*table.T)
