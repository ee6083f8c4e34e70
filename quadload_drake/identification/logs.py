"""Flight logs: the positions of quadrotor and load on a uniform time grid, and their CSV form.

CSV format: a header row naming at least ``t,y_Q,z_Q,y_P,z_P`` (s, m; y forward, z up), optionally
``y_r`` (the position reference, m); other columns are ignored, and columns of another name can be
mapped (``{"y_Q": "quad_y", ...}``). Every used cell must be a finite number and t strictly
increasing.

Sampling policy (mocap logs jitter and drop frames): with h the median step,
- every step within 1 % of h: the log is used as it is (uniform, Fs = 1/mean step);
- otherwise, if no step exceeds 3h (at most two consecutive frames lost): the positions are
  resampled on t₀ + i·h by a cubic spline. Its error on a sinusoid of frequency f across a gap Δt
  is ≈ (2πfΔt)⁴/384 of the amplitude: below 1e-4 for 3 frames at 100 Hz up to 2 Hz;
- otherwise: an :class:`InputError` — resampling across longer gaps would invent the signal.
"""

import csv
import dataclasses
from pathlib import Path
from typing import Optional

import numpy as np
from scipy.interpolate import CubicSpline

from quadload_drake.errors import InputError
from quadload_drake.outputs import write_text_atomically

__all__ = ["COLUMNS", "UNIFORM_JITTER", "MAX_STEP_RATIO", "FlightLog", "parse_columns",
           "read_log", "log_csv", "write_log"]

COLUMNS = ("t", "y_Q", "z_Q", "y_P", "z_P")   # required, in file order
OPTIONAL_COLUMNS = ("y_r",)
UNIFORM_JITTER = 0.01   # steps within 1 % of the median count as uniform
MAX_STEP_RATIO = 3.0    # the longest step resampling may bridge, in median steps


@dataclasses.dataclass(frozen=True)
class FlightLog:
    """Uniformly sampled positions (m) at times ``t`` (s); ``y_r`` is the reference when known.

    Build it with :meth:`from_arrays` or :meth:`from_samples`, which check and resample.
    """
    t: np.ndarray
    y_Q: np.ndarray
    z_Q: np.ndarray
    y_P: np.ndarray
    z_P: np.ndarray
    y_r: Optional[np.ndarray] = None
    resampled: bool = False

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.size

    @property
    def rate_hz(self) -> float:
        """Sampling rate Fs (Hz) of the uniform grid."""
        return (self.n - 1) / (self.t[-1] - self.t[0])

    @property
    def y_e(self) -> np.ndarray:
        """Load position relative to the quadrotor, y_e = y_P − y_Q (paper Fig 2)."""
        return self.y_P - self.y_Q

    @property
    def positions(self) -> np.ndarray:
        """(4, N) rows y_Q, z_Q, y_P, z_P: the online identifier's input layout."""
        return np.vstack([self.y_Q, self.z_Q, self.y_P, self.z_P])

    @classmethod
    def from_samples(cls, t, positions, y_r=None):
        """From Drake's layout: ``positions`` (4, N) rows y_Q, z_Q, y_P, z_P (``VectorLog.data()``)."""
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[0] != 4:
            raise InputError(f"positions must have 4 rows (y_Q, z_Q, y_P, z_P), got shape {positions.shape}")
        return cls.from_arrays(t, *positions, y_r=y_r)

    @classmethod
    def from_arrays(cls, t, y_Q, z_Q, y_P, z_P, y_r=None):
        """Check the samples and put them on a uniform grid (see the module's sampling policy)."""
        signals = {"y_Q": y_Q, "z_Q": z_Q, "y_P": y_P, "z_P": z_P}
        if y_r is not None:
            signals["y_r"] = y_r
        t = np.asarray(t, dtype=float).ravel()
        signals = {name: np.asarray(v, dtype=float).ravel() for name, v in signals.items()}
        for name, v in [("t", t), *signals.items()]:
            if v.size != t.size:
                raise InputError(f"column {name} has {v.size} samples, t has {t.size}")
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                raise InputError(f"column {name} is not finite at sample {bad[0]} ({v[bad[0]]})")
        if t.size < 3:
            raise InputError(f"the log has {t.size} samples; at least 3 are needed")
        step = np.diff(t)
        if np.any(step <= 0.0):
            i = int(np.flatnonzero(step <= 0.0)[0])
            raise InputError(f"time is not strictly increasing at sample index {i + 1} "
                             f"(t = {t[i]:.6g} s then {t[i + 1]:.6g} s)")
        h = float(np.median(step))
        if np.max(np.abs(step - h)) <= UNIFORM_JITTER * h:
            return cls(t, y_r=signals.pop("y_r", None), **signals)
        if step.max() > MAX_STEP_RATIO * h:
            i = int(np.argmax(step))
            raise InputError(
                f"sampling too uneven to resample: a {step[i] * 1e3:.4g} ms step at t = {t[i]:.6g} s is "
                f"{step[i] / h:.3g}x the median {h * 1e3:.4g} ms (tolerated: steps up to "
                f"{MAX_STEP_RATIO:g}x the median are resampled by cubic spline)")
        grid = t[0] + h * np.arange(int(np.floor((t[-1] - t[0]) / h * (1.0 + 1e-12))) + 1)
        resampled = {name: CubicSpline(t, v)(grid) for name, v in signals.items()}
        return cls(grid, y_r=resampled.pop("y_r", None), resampled=True, **resampled)


def parse_columns(text):
    """``"t=time,y_Q=quad_y"`` → ``{"t": "time", "y_Q": "quad_y"}``; None or "" → {}."""
    mapping = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, header = (s.strip() for s in item.partition("="))
        if not sep or not header:
            raise InputError(f"bad column mapping {item!r}: expected NAME=HEADER, e.g. y_Q=quad_y")
        if name not in COLUMNS + OPTIONAL_COLUMNS:
            raise InputError(f"bad column mapping {item!r}: {name!r} is not one of "
                             f"{', '.join(COLUMNS + OPTIONAL_COLUMNS)}")
        mapping[name] = header
    return mapping


def read_log(path, columns=None) -> FlightLog:
    """Read a CSV flight log; ``columns`` maps our names to the file's headers (see module doc)."""
    path = Path(path)
    columns = dict(columns or {})
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise InputError(f"{path} is empty: expected a header row {','.join(COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    wanted = {name: columns.get(name, name) for name in COLUMNS}
    for name in OPTIONAL_COLUMNS:
        if name in columns or name in header:
            wanted[name] = columns.get(name, name)
    index = {}
    for name, head in wanted.items():
        if header.count(head) != 1:
            problem = "appears twice in" if header.count(head) else "is missing from"
            hint = "" if name in columns else f" (map it with --columns {name}=HEADER)"
            raise InputError(f"{path}: column {head!r} {problem} the header "
                             f"[{', '.join(header)}]{hint}")
        index[name] = header.index(head)
    data = rows[1:]
    if not data:
        raise InputError(f"{path} has a header but no data rows")
    values = {name: np.empty(len(data)) for name in index}
    for line, row in enumerate(data, start=2):
        if len(row) != len(header):
            raise InputError(f"{path}: line {line} has {len(row)} fields, the header has {len(header)}")
        for name, i in index.items():
            cell = row[i].strip()
            try:
                v = float(cell)
            except ValueError:
                what = "an empty cell" if not cell else f"{cell!r}, not a number"
                raise InputError(f"{path}: line {line}, column {wanted[name]!r}: {what}") from None
            if not np.isfinite(v):
                raise InputError(f"{path}: line {line}, column {wanted[name]!r}: {cell} is not finite")
            values[name][line - 2] = v
    try:
        return FlightLog.from_arrays(**values)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


def log_csv(log: FlightLog) -> str:
    """``log`` as CSV text (``t,y_Q,z_Q,y_P,z_P[,y_r]``, 17 significant digits)."""
    names = list(COLUMNS) + (["y_r"] if log.y_r is not None else [])
    table = np.column_stack([getattr(log, name) for name in names])
    lines = [",".join(names)] + [",".join(f"{v:.17g}" for v in row) for row in table]
    return "\n".join(lines) + "\n"


def write_log(path, log: FlightLog) -> Path:
    """Write ``log`` as CSV (``log_csv``), atomically."""
    return write_text_atomically(path, log_csv(log))
