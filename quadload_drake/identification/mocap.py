"""3-D motion capture to the plane of the swing, and the Motive (OptiTrack) CSV export read as is.

The swing plane: the quad's and the load's 3-D positions become the planar ``y, z`` (``z`` up,
``y`` the horizontal direction of the swing), along a named horizontal axis or along the
principal direction of the load's horizontal motion relative to the quad (its sign makes its
largest component positive; K, ω_n and ζ do not depend on it: y_e and ÿ_Q change sign together).

The Motive export: CSV format version 1.2x with *Header information* on (OptiTrack's *Data
Export: CSV* page, docs.optitrack.com/motive/data-export/data-export-csv): a line of key, value
pairs (``Format Version``, ``Length Units``, …), a blank line, the ``Type``, ``Name`` and ``ID``
rows, a row of what each column holds (``Rotation``, ``Position``), a ``Frame,Time (Seconds),X,…``
row, then one row per frame (an occluded marker: a blank cell). Motive is Y-up by default; lengths
in the header's Length Units (Meters or Millimeters). A rigid body is chosen by name over a
marker of the same name.

The format in full: docs/identification.md#inputs.
"""

import csv
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import InputError
from quadload_drake.identification.logs import FlightLog

__all__ = ["swing_plane", "is_motive", "read_motive", "motive_take"]

AXES = "xyz"
MOTIVE_UNITS = {"meters": "m", "millimeters": "mm"}
AXIS_SHARE = 0.1  # an --axis holding less of the relative motion than this is the wrong one


def swing_plane(quad, load, up, axis=None):
    """(y_Q, z_Q, y_P, z_P) and a sentence saying the plane, from (N, 3) positions (NaN: missing).

    ``up`` is the vertical axis's index; ``axis`` a horizontal axis name, or None for the
    principal direction of the load's horizontal motion relative to the quad.
    """
    horizontal = [i for i in range(3) if i != up]
    names = "/".join(AXES[i] for i in horizontal)
    relative = (load - quad)[:, horizontal]
    relative = relative[np.all(np.isfinite(relative), axis=1)]
    relative -= relative.mean(axis=0)
    if axis is not None:
        if AXES.index(axis) == up:
            raise InputError(
                f"--axis {axis} is the vertical here ({AXES[up]} up): use one of {names}"
            )
        _check_axis(axis, horizontal, np.sum(relative**2, axis=0))
        direction = np.array([float(i == AXES.index(axis)) for i in horizontal])
        said = f"swing plane along +{axis} (--axis)"
    else:
        share, vectors = np.linalg.eigh(relative.T @ relative)
        direction = vectors[:, -1] * np.sign(vectors[np.argmax(np.abs(vectors[:, -1])), -1])
        said = (
            f"swing plane along ({', '.join(f'{v:+.3f}' for v in direction)}) in {names}: the "
            f"principal direction of the load's motion relative to the quad "
            f"({share[-1] / max(share.sum(), 1e-300):.1%} of it; --axis to choose)"
        )
    return (
        quad[:, horizontal] @ direction,
        quad[:, up],
        load[:, horizontal] @ direction,
        load[:, up],
        said,
    )


def _check_axis(axis, horizontal, power):
    """Refuse ``--axis`` along which the load hardly swings relative to the quad (less than
    AXIS_SHARE of its motion along the other horizontal axis): the swing is along that one."""
    along, across = power[[AXES[i] == axis for i in horizontal]][0], power.max()
    if along < AXIS_SHARE * across:
        other = AXES[horizontal[int(np.argmax(power))]]
        raise InputError(
            f"--axis {axis}: the load swings along {other}, not {axis} (its motion "
            f"relative to the quad along {axis} is {along / across:.1%} of that "
            f"along {other}): give --axis {other}, or leave --axis out"
        )


def _rows(path):
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            return list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None


def is_motive(path) -> bool:
    """Whether ``path`` is a file whose first cell is Motive's ``Format Version``."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8-sig") as f:
            return path.is_file() and f.readline().startswith("Format Version,")
    except (OSError, UnicodeDecodeError):
        return False


def read_motive(path, quad_body, load_body, axis=None, length_unit=None, **options) -> FlightLog:
    """A Motive CSV export (module doc) as a FlightLog; ``options`` go to ``from_arrays``."""
    if not quad_body or not load_body:
        raise InputError(
            f"{path} is a Motive export: name its bodies with --quad-body NAME --load-body NAME"
        )
    rows = _rows(path)
    meta = dict(zip(rows[0][::2], rows[0][1::2]))
    axes_row = next((i for i, r in enumerate(rows) if r[:1] == ["Frame"]), None)
    labels = {r[1]: r for r in rows[: axes_row or 0] if len(r) > 1 and r[1] in ("Type", "Name")}
    if axes_row is None or set(labels) != {"Type", "Name"}:
        raise InputError(
            f"{path}: not a Motive export with header information (no Type, Name "
            f"and 'Frame,Time' rows)"
        )
    kinds, names, what, axes = labels["Type"], labels["Name"], rows[axes_row - 1], rows[axes_row]
    unit = MOTIVE_UNITS.get(meta.get("Length Units", "").strip().lower())
    if meta.get("Length Units") and unit is None:
        raise InputError(
            f"{path}: Length Units {meta['Length Units']!r}: export in Meters or Millimeters"
        )
    if unit and length_unit and unit != length_unit:
        raise InputError(
            f"{path}: the header says Length Units {meta['Length Units']}, "
            f"not --length-unit {length_unit}"
        )
    unit = unit or length_unit or "m"
    data = rows[axes_row + 1 :]
    if not data:
        raise InputError(f"{path} has a header but no data rows")

    def cells(j, name):
        out = np.empty(len(data))
        for k, row in enumerate(data):
            cell = row[j].strip() if j < len(row) else ""
            try:
                out[k] = float(cell) if cell else np.nan  # blank: occluded
            except ValueError:
                raise InputError(
                    f"{path}: line {axes_row + 2 + k}, {name}: {cell!r}, not a number"
                ) from None
        return out

    def position(body):
        for kind in ("Rigid Body", "Marker", "Rigid Body Marker"):
            columns = {
                axes[j].strip().upper(): j
                for j in range(len(names))
                if names[j] == body and kinds[j] == kind and what[j] == "Position"
            }
            if set(columns) >= {"X", "Y", "Z"}:
                return np.column_stack([cells(columns[a], f"{body} {a}") for a in "XYZ"])
        known = sorted({f"{n} ({k})" for n, k in zip(names[2:], kinds[2:]) if n})
        raise InputError(
            f"{path}: no rigid body or marker {body!r} with X, Y, Z positions "
            f"(the export has {', '.join(known) or 'none'})"
        )

    if quad_body == load_body:
        raise InputError(
            f"--quad-body and --load-body are both {quad_body!r}: give each body "
            "its own rigid body (or marker)"
        )
    quad, load = position(quad_body), position(load_body)
    y_Q, z_Q, y_P, z_P, plane = swing_plane(quad, load, up=1, axis=axis)
    t = cells(1, "Time (Seconds)")
    source = (
        f"Motive export {path}: {quad_body} and {load_body}, {len(data)} frames in "
        f"{unit}, Y up; {plane}"
    )
    try:
        return FlightLog.from_arrays(
            t, y_Q, z_Q, y_P, z_P, length_unit=unit, source=source, **options
        )
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


def motive_take(log: FlightLog, name="flight") -> str:
    """``log`` as the text of a Motive export (the module doc's layout, CRLF lines as Motive
    writes them): rigid bodies ``quad`` and ``load``, each a quaternion rotation (level), a
    position and a mean marker error; in millimetres, Y up, the swing along X."""
    bodies = ("quad", "load")
    header = (
        f"Format Version,1.23,Take Name,{name},Take Notes,,Capture Frame Rate,"
        f"{log.rate_hz:.6f},Export Frame Rate,{log.rate_hz:.6f},Total Frames in Take,"
        f"{log.n},Total Exported Frames,{log.n},Rotation Type,Quaternion,Length Units,"
        "Millimeters,Coordinate Space,Global"
    )
    kinds = ["Rotation"] * 4 + ["Position"] * 3 + ["Mean Marker Error"]
    rows = [
        header,
        "",
        ",Type," + ",".join(["Rigid Body"] * 16),
        ",Name," + ",".join(b for b in bodies for _ in range(8)),
        ",ID," + ",".join(str(k) for k in (1, 2) for _ in range(8)),
        ",," + ",".join(kinds * 2),
        "Frame,Time (Seconds)," + ",".join(["X", "Y", "Z", "W", "X", "Y", "Z", ""] * 2),
    ]
    for i, (t, y_Q, z_Q, y_P, z_P) in enumerate(
        zip(log.t - log.t[0], log.y_Q, log.z_Q, log.y_P, log.z_P)
    ):
        cells = [f"{i}", f"{t:.6f}"]
        for y, z in ((y_Q, z_Q), (y_P, z_P)):
            cells += ["0", "0", "0", "1", f"{1e3 * y:.17g}", f"{1e3 * z:.17g}", "0", "0.0002"]
        rows.append(",".join(cells))
    return "\r\n".join(rows) + "\r\n"
