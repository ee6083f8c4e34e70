"""A plan given as the 50 Hz setpoint stream ``t,y_r,yd_r,ydd_r,y_e_pred`` (what ``plan --csv``
writes and a lab streams to its controller), usable wherever a planned swing is flown."""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from quadload_drake.errors import InputError

__all__ = ["SetpointPlan", "read_setpoints", "COLUMNS"]

COLUMNS = ("t", "y_r", "yd_r", "ydd_r", "y_e_pred")


@dataclasses.dataclass(frozen=True)
class SetpointPlan:
    """Setpoints linearly interpolated in time; t from 0 to ``tf`` (s)."""
    t: np.ndarray
    y_r: np.ndarray
    yd_r: np.ndarray
    ydd_r: np.ndarray
    y_e_pred: np.ndarray

    @property
    def tf(self) -> float:
        return float(self.t[-1])

    def _at(self, values, t):
        return np.interp(np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.tf), self.t, values)

    def reference(self, t):
        """(y_r, ẏ_r, ÿ_r) at t (arrays; clamped to [0, t_F])."""
        return self._at(self.y_r, t), self._at(self.yd_r, t), self._at(self.ydd_r, t)

    def loes_state(self, t):
        """(y_Q, ẏ_Q, y_e, ẏ_e) rows at t; ẏ_e by differentiating the predicted y_e."""
        return np.array([self._at(self.y_r, t), self._at(self.yd_r, t), self._at(self.y_e_pred, t),
                         self._at(np.gradient(self.y_e_pred, self.t), t)])


def read_setpoints(path) -> SetpointPlan:
    """Read and check a setpoint CSV; errors are :class:`InputError` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"plan file not found: {path}")
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read plan {path}: {e}") from None
    if not rows:
        raise InputError(f"{path}: empty plan file")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (need {','.join(COLUMNS)})")
    try:
        table = np.array([[float(row[header.index(c)]) for c in COLUMNS] for row in rows[1:]])
    except (ValueError, IndexError):
        raise InputError(f"{path}: every row needs a number in each of {','.join(COLUMNS)}") from None
    if table.shape[0] < 2 or not np.all(np.isfinite(table)):
        raise InputError(f"{path}: needs at least two rows of finite numbers")
    t = table[:, 0]
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: t must start at 0 and increase strictly")
    return SetpointPlan(*table.T)
