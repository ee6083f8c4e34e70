"""A plan given as the 50 Hz setpoint stream ``t,y_r,yd_r,ydd_r,y_e_pred`` (what ``plan --csv``
writes and a lab streams to its controller), usable wherever a planned swing is flown."""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from quadload_drake.errors import InputError

__all__ = ["SetpointPlan", "read_setpoints", "COLUMNS"]

COLUMNS = ("t", "y_r", "yd_r", "ydd_r", "y_e_pred")
MAX_STEP_S = 0.1     # s: setpoints further apart than this cannot describe a swing (ω_n·h > 0.3)
MIN_DURATION_S = 1.0  # s: a swing-up shorter than this is not one (half a pendulum period)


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
    table = []
    for line, row in enumerate(rows[1:], start=2):
        values = []
        for c in COLUMNS:
            i = header.index(c)
            try:
                value = float(row[i])
            except (ValueError, IndexError):
                cell = repr(row[i]) if i < len(row) else "nothing"
                raise InputError(f"{path}: line {line}, column '{c}': {cell} is not a number") from None
            if not np.isfinite(value):
                raise InputError(f"{path}: line {line}, column '{c}': {row[i].strip()} is not finite")
            values.append(value)
        table.append(values)
    if len(table) < 2:
        raise InputError(f"{path}: needs at least two rows of setpoints, got {len(table)}")
    table = np.array(table)
    t = table[:, 0]
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: t must start at 0 and increase strictly")
    if t[-1] < MIN_DURATION_S:
        raise InputError(f"{path}: the plan lasts {t[-1]:g} s; a swing-up takes at least {MIN_DURATION_S:g} s")
    if np.max(np.diff(t)) > MAX_STEP_S:
        raise InputError(f"{path}: setpoints {np.max(np.diff(t)):g} s apart; a swing needs them at most "
                         f"{MAX_STEP_S:g} s apart (plan --csv writes them at 50 Hz)")
    return SetpointPlan(*table.T)
