"""Flight logs: the positions of quadrotor and load on a uniform time grid, and their CSV form.

CSV format: a header row naming at least ``t,y_Q,z_Q,y_P,z_P`` (s, m; y forward, z up), optionally
``y_r`` (the position reference, m); other columns are ignored, and columns of another name can be
mapped (``{"y_Q": "quad_y", ...}``). t must be finite and strictly increasing; a position cell may
be empty or NaN (an occluded marker).

Every reader (this CSV, a Motive export in ``mocap.py``, a ROS bag in ``rosbag.py``) ends in
:meth:`FlightLog.from_arrays`, one pipeline: (1) units made SI, an implausible unit refused;
(2) the ends without every position cut; (3) outliers beyond what a pendulum can move in a frame,
6 g·h²/2 plus 8 robust σ of the noise, rejected (more than 1 % refused); (4) gaps bridged per
signal by a cubic spline up to ``max_gap_s``, a longer gap refused; (5) a jittered time grid
resampled on t₀ + i·h. Each repair is stated in ``FlightLog.repairs``.

Design notes: docs/identification.md#imperfect-logs.
"""

import dataclasses
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import median_filter

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import write_text_atomically
from quadload_drake.common.tables import read_table, table_csv

__all__ = [
    "COLUMNS",
    "UNIFORM_JITTER",
    "MAX_GAP_S",
    "MAX_OUTLIER_SHARE",
    "TIME_UNITS",
    "LENGTH_UNITS",
    "FlightLog",
    "parse_columns",
    "read_log",
    "log_csv",
    "write_log",
]

COLUMNS = ("t", "y_Q", "z_Q", "y_P", "z_P")  # required, in file order
OPTIONAL_COLUMNS = ("y_r",)
POSITIONS = ("y_Q", "z_Q", "y_P", "z_P")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
UNIFORM_JITTER = 0.01  # steps within 1 % of the median count as uniform
LOST_FRAME_STEP = 1.5  # a step over 1.5 median steps has lost a frame
MAX_GAP_S = 0.35  # the longest step between measured samples that is bridged (s)
RATE_RANGE_HZ = (5.0, 20000.0)  # what capture systems and pose streams run at
CAPTURE_RATE_HZ = (20.0, 2000.0)  # the usual ones: a guessed time unit must land here
MAX_POSITION_M = 100.0  # no capture volume is larger
OUTLIER_ACCELERATION = 6.0 * 9.81  # m/s²: more than a pendulum (or the quad) can make
OUTLIER_NOISE = 8.0  # robust σ of the noise added to the bound
MAX_OUTLIER_SHARE = 0.01  # more rejected frames than this is refused


@dataclasses.dataclass(frozen=True)
class FlightLog:
    """Uniformly sampled positions (m) at times ``t`` (s); ``y_r`` is the reference when known.

    Build it with :meth:`from_arrays` or :meth:`from_samples`, which check, repair and resample;
    ``repairs`` says what they repaired, ``source`` where the samples came from (when not a CSV).
    """

    t: np.ndarray
    y_Q: np.ndarray
    z_Q: np.ndarray
    y_P: np.ndarray
    z_P: np.ndarray
    y_r: np.ndarray | None = None
    resampled: bool = False
    repairs: tuple[str, ...] = ()
    source: str = ""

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
    def from_samples(cls, t, positions, y_r=None, **options):
        """From Drake's layout: ``positions`` (4, N) rows y_Q, z_Q, y_P, z_P
        (``VectorLog.data()``)."""
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[0] != 4:
            raise InputError(
                f"positions must have 4 rows (y_Q, z_Q, y_P, z_P), got shape {positions.shape}"
            )
        return cls.from_arrays(t, *positions, y_r=y_r, **options)

    @classmethod
    def from_arrays(
        cls,
        t,
        y_Q,
        z_Q,
        y_P,
        z_P,
        y_r=None,
        *,
        time_unit="s",
        length_unit="m",
        max_gap_s=MAX_GAP_S,
        source="",
        repair=True,
    ):
        """Check the samples, repair them and put them on a uniform grid (the module's pipeline).

        NaN positions are missing samples; ``time_unit`` and ``length_unit`` are the arrays'.
        ``repair=False`` stops after step 1: the samples as measured, NaN cells and dropped
        frames left missing (what a live loop sees; ``max_gap_s`` unused).
        """
        if time_unit not in TIME_UNITS or length_unit not in LENGTH_UNITS:
            raise InputError(
                f"unknown unit {time_unit!r} or {length_unit!r}: time in "
                f"{'|'.join(TIME_UNITS)}, length in {'|'.join(LENGTH_UNITS)}"
            )
        if repair and not max_gap_s >= 0.0:
            raise InputError(
                f"the longest gap to bridge must be a number of seconds ≥ 0, got {max_gap_s}"
            )
        signals = {"y_Q": y_Q, "z_Q": z_Q, "y_P": y_P, "z_P": z_P}
        if y_r is not None:
            signals["y_r"] = y_r
        t = np.asarray(t, dtype=float).ravel() * TIME_UNITS[time_unit]
        signals = {
            name: np.asarray(v, dtype=float).ravel() * LENGTH_UNITS[length_unit]
            for name, v in signals.items()
        }
        for name, v in [("t", t), *signals.items()]:
            if v.size != t.size:
                raise InputError(f"column {name} has {v.size} samples, t has {t.size}")
            bad = np.flatnonzero(np.isinf(v) if name != "t" else ~np.isfinite(v))
            if bad.size:
                raise InputError(f"column {name} is not finite at sample {bad[0]} ({v[bad[0]]})")
        if t.size < 3:
            raise InputError(f"the log has {t.size} samples; at least 3 are needed")
        step = np.diff(t)
        if np.any(step <= 0.0):
            i = int(np.flatnonzero(step <= 0.0)[0])
            raise InputError(
                f"time is not strictly increasing at sample index {i + 1} "
                f"(t = {t[i]:.6g} s then {t[i + 1]:.6g} s)"
            )
        h = float(np.median(step))
        check_units(h, signals, time_unit, length_unit)
        if not repair:
            return cls(t, y_r=signals.pop("y_r", None), source=source, **signals)
        repairs = []
        t, signals = trim_ends(t, signals, repairs)
        reject_outliers(t, signals, h, repairs)
        bridge = check_gaps(t, signals, h, max_gap_s, repairs)
        step = np.diff(t)
        uniform = np.max(np.abs(step - h)) <= UNIFORM_JITTER * h
        if uniform and not bridge:
            return cls(
                t, y_r=signals.pop("y_r", None), repairs=tuple(repairs), source=source, **signals
            )
        grid = (
            t
            if uniform
            else t[0] + h * np.arange(int(np.floor((t[-1] - t[0]) / h * (1.0 + 1e-12))) + 1)
        )
        filled = {}
        for name, v in signals.items():
            ok = np.isfinite(v)
            filled[name] = v if uniform and ok.all() else CubicSpline(t[ok], v[ok])(grid)
        return cls(
            grid,
            y_r=filled.pop("y_r", None),
            resampled=not uniform,
            repairs=tuple(repairs),
            source=source,
            **filled,
        )


def plural(count, noun):
    """ "1 gap", "2 gaps"."""
    return f"{count} {noun}{'' if count == 1 else 's'}"


def check_units(h, signals, time_unit, length_unit):
    """Refuse a time step or positions no capture system has, naming the likely unit."""
    if not RATE_RANGE_HZ[0] <= 1.0 / h <= RATE_RANGE_HZ[1]:
        raw = h / TIME_UNITS[time_unit]
        likely = [
            u
            for u, scale in TIME_UNITS.items()
            if CAPTURE_RATE_HZ[0] <= 1.0 / (raw * scale) <= CAPTURE_RATE_HZ[1]
        ]
        hint = (
            f": t is likely in {likely[0]} ({1.0 / (raw * TIME_UNITS[likely[0]]):.4g} Hz), "
            f"pass --time-unit {likely[0]}"
            if likely
            else ": check the time unit (--time-unit)"
        )
        raise InputError(
            f"the median time step is {raw:.4g} {time_unit} ({1.0 / h:.4g} Hz), "
            f"outside any capture rate ({RATE_RANGE_HZ[0]:g} Hz–{RATE_RANGE_HZ[1] / 1e3:g} kHz)"
            f"{hint}"
        )
    for name in POSITIONS:
        if not np.any(np.isfinite(signals[name])):
            raise InputError(f"{name} holds no measured value (every entry empty, NaN or infinite)")
    size = {name: float(np.nanmedian(np.abs(signals[name]))) for name in POSITIONS}
    name = max(size, key=size.get)
    if size[name] > MAX_POSITION_M:
        hint = (
            "it is likely in mm: pass --length-unit mm"
            if length_unit == "m"
            else "check the length unit (--length-unit)"
        )
        raise InputError(
            f"{name} is {size[name]:.4g} m from the origin (median), larger than any "
            f"capture volume ({MAX_POSITION_M:g} m): {hint}"
        )


def trim_ends(t, signals, repairs):
    """Cut the frames before the first and after the last with every position measured."""
    whole = np.all([np.isfinite(v) for v in signals.values()], axis=0)
    if np.count_nonzero(whole) < 3:
        raise InputError(f"only {np.count_nonzero(whole)} frames have every position measured")
    first, last = np.flatnonzero(whole)[[0, -1]]
    if first > 0 or last < t.size - 1:
        repairs.append(
            f"cut {first} frames at the start and {t.size - 1 - last} at the end of the "
            f"log where a marker was not yet or no longer seen"
        )
    keep = slice(first, last + 1)
    return t[keep], {name: v[keep] for name, v in signals.items()}


def reject_outliers(t, signals, h, repairs):
    """Step 3 of the pipeline: mark single-frame jumps no pendulum makes as missing (in place).

    Judged on the uniform grid (the spline through the measured samples), so that a gap's far
    side is not a neighbour; the noise σ is the robust scale of the second difference / √6.
    """
    grid = t[0] + h * np.arange(int(np.rint((t[-1] - t[0]) / h)) + 1)
    rejected = np.zeros(t.size, bool)
    worst = (0.0, "", 0.0)
    for name in POSITIONS:
        v = signals[name]
        ok = np.flatnonzero(np.isfinite(v))
        g = CubicSpline(t[ok], v[ok])(grid)
        r = np.abs(g - median_filter(g, size=5, mode="nearest"))
        noise = 1.4826 * np.median(np.abs(np.diff(g, 2))) / np.sqrt(6.0)
        flagged = r > OUTLIER_ACCELERATION * h * h / 2.0 + OUTLIER_NOISE * noise
        k = np.clip(np.rint((t[ok] - t[0]) / h).astype(int), 0, grid.size - 1)
        bad = ok[flagged[k]]
        if bad.size:
            i = int(np.argmax(r))
            if r[i] > worst[0]:
                worst = (float(r[i]), name, float(grid[i]))
            rejected[bad] = True
            v[bad] = np.nan
    count = int(np.count_nonzero(rejected))
    if count > MAX_OUTLIER_SHARE * t.size:
        raise InputError(
            f"{count} of {t.size} frames ({count / t.size:.1%}) jump farther than a "
            f"pendulum can (the largest {worst[0] * 1e3:.3g} mm in {worst[1]} at "
            f"t = {worst[2]:.6g} s): over the {MAX_OUTLIER_SHARE:.0%} that is rejected"
        )
    if count:
        repairs.append(
            f"rejected {plural(count, 'outlier frame')} (jumps no pendulum makes; the largest "
            f"{worst[0] * 1e3:.3g} mm in {worst[1]} at t = {worst[2]:.6g} s) and "
            f"interpolated them"
        )


def check_gaps(t, signals, h, max_gap_s, repairs):
    """Step 4: refuse a gap longer than ``max_gap_s``; state the ones bridged. True if any."""
    longest = (0.0, "", 0.0)
    for name, v in signals.items():
        tv = t[np.isfinite(v)]
        step = np.diff(tv)
        i = int(np.argmax(step))
        if step[i] > longest[0]:
            longest = (float(step[i]), name, float(tv[i]))
        if step[i] > max_gap_s:
            raise InputError(
                f"a {step[i] * 1e3:.4g} ms gap in {name} from t = {tv[i]:.6g} s "
                f"({round(step[i] / h) - 1} frames without it) is longer than the "
                f"{max_gap_s:g} s that is bridged (--max-gap)"
            )
    measured = t[np.all([np.isfinite(v) for v in signals.values()], axis=0)]
    step = np.diff(measured)
    lost = step > LOST_FRAME_STEP * h
    if not lost.any():
        return measured.size < t.size
    frames = int(np.sum(np.round(step[lost] / h) - 1))
    repairs.append(
        f"bridged {plural(frames, 'missing frame')} (occluded, dropped or rejected) in "
        f"{plural(np.count_nonzero(lost), 'gap')} by cubic spline; the longest "
        f"{longest[0] * 1e3:.4g} ms in {longest[1]} from t = {longest[2]:.6g} s "
        f"(bridged up to {max_gap_s:g} s)"
    )
    return True


def parse_columns(text):
    """``"t=time,y_Q=quad_y"`` → ``{"t": "time", "y_Q": "quad_y"}``; None or "" → {}."""
    mapping = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, header = (s.strip() for s in item.partition("="))
        if not sep or not header:
            raise InputError(f"bad column mapping {item!r}: expected NAME=HEADER, e.g. y_Q=quad_y")
        if name not in COLUMNS + OPTIONAL_COLUMNS:
            raise InputError(
                f"bad column mapping {item!r}: {name!r} is not one of "
                f"{', '.join(COLUMNS + OPTIONAL_COLUMNS)}"
            )
        mapping[name] = header
    return mapping


def read_log(path, columns=None, **options) -> FlightLog:
    """Read a CSV flight log; ``columns`` maps our names to the file's headers (see module doc).

    ``options`` go to :meth:`FlightLog.from_arrays` (``time_unit``, ``length_unit``, ``max_gap_s``).
    """
    path = Path(path)
    columns = dict(columns or {})
    wanted = {name: columns.get(name, name) for name in COLUMNS + OPTIONAL_COLUMNS}
    for header in set(wanted.values()):
        names = [name for name in wanted if wanted[name] == header]
        if len(names) > 1:
            raise InputError(
                f"--columns: {' and '.join(names)} would both be read from the "
                f"column {header!r}: each needs a column of its own"
            )
    values = read_table(
        path,
        wanted,
        blank=POSITIONS + OPTIONAL_COLUMNS,  # empty: an occlusion
        optional=[name for name in OPTIONAL_COLUMNS if name not in columns],
        hint=lambda name: "" if name in columns else f" (map it with --columns {name}=HEADER)",
    )
    try:
        return FlightLog.from_arrays(**values, **options)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


def log_csv(log: FlightLog) -> str:
    """``log`` as CSV text (``t,y_Q,z_Q,y_P,z_P[,y_r]``, 17 significant digits)."""
    names = list(COLUMNS) + (["y_r"] if log.y_r is not None else [])
    return table_csv({name: getattr(log, name) for name in names})


def write_log(path, log: FlightLog) -> Path:
    """Write ``log`` as CSV (``log_csv``), atomically."""
    return write_text_atomically(path, log_csv(log))
