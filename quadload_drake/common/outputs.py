"""Output files are written whole or not at all, and checked before the work that makes them.

A file is written to a temporary file beside the target, then renamed over it (through a
symbolic link: the file it points to). A verb names its outputs first (``check_file``,
``check_folder``: an unwritable one is an :class:`InputError`, exit 2, before any work; so is an
output that is one of the run's inputs or another of its outputs, ``check_apart``) and writes
several together with ``write_all`` (every one or none). ``-`` as a path is stdout: while a verb
runs with ``--json -`` (``json_to_stdout``) that JSON alone goes to stdout, after the files are
written, and the verb's human lines go to stderr.

See docs/conventions.md#outputs.
"""

import contextlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import InputError

__all__ = [
    "write_text_atomically",
    "write_bytes_atomically",
    "write_all",
    "check_file",
    "check_png",
    "check_folder",
    "check_apart",
    "reserve_folder",
    "jsonable",
    "json_text",
    "json_number",
    "STDOUT",
    "is_stdout",
    "json_to_stdout",
]

STDOUT = "-"  # an output path meaning stdout
_stdout = [None]  # the stream that a "-" output goes to while json_to_stdout runs


def is_stdout(path):
    """Whether the output ``path`` means stdout (``-``)."""
    return path is not None and str(path) == STDOUT


@contextlib.contextmanager
def json_to_stdout(json_path):
    """Run a verb whose ``--json`` is ``json_path``: with ``-`` its human lines (``print``) go
    to stderr meanwhile, so that stdout carries the JSON alone."""
    if not is_stdout(json_path):
        yield
        return
    _stdout[0] = sys.stdout
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _stdout[0] = None


def _encoded(data):
    return data.encode("utf-8") if isinstance(data, str) else data


def _temporary(path, data):
    """Write ``data`` to a fresh temporary file beside ``path`` (folders made); its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(_encoded(data))
        os.chmod(tmp, 0o644)  # mkstemp makes it private; outputs are ordinary files
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def write_bytes_atomically(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that a reader never sees a half-written file."""
    write_all({path: data})
    return Path(path)


def write_text_atomically(path, text: str) -> Path:
    """Text version of :func:`write_bytes_atomically` (UTF-8)."""
    write_all({path: text})
    return Path(path)


def write_all(files) -> list:
    """Write ``{path: text or bytes}`` all or none: every file to a temporary beside it first,
    then each renamed over its target; a ``-`` entry then goes to stdout. Returns the files'
    paths."""
    done = []
    to_stdout = [_encoded(data) for path, data in files.items() if is_stdout(path)]
    files = {path: data for path, data in files.items() if not is_stdout(path)}
    try:
        for path, data in files.items():
            target = Path(path).resolve()  # a link stays a link: its file is written
            done.append([Path(path), target, _temporary(target, data)])
        for entry in done:
            os.replace(entry[2], entry[1])
            entry[2] = None
    except OSError as e:  # (the paths were checked before the work: a full disk, a race)
        raise InputError(f"cannot write {e.filename or 'an output'}: {e.strerror or e}") from None
    finally:
        for _, _, tmp in done:
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
    stream = _stdout[0] or sys.stdout
    for data in to_stdout:
        stream.write(data.decode("utf-8"))
        stream.flush()
    return [path for path, _, _ in done]


def _probe(folder, what):
    """Raise InputError unless ``folder`` is an existing folder a file can be made in (a
    missing one is not made: a mistyped path creates nothing)."""
    folder = Path(folder).absolute()
    if not folder.exists():
        raise InputError(f"{what}: the folder {folder} does not exist (make it first)")
    if not folder.is_dir():
        raise InputError(f"{what}: {folder} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".quadload-drake-probe.")
    except OSError as e:
        raise InputError(f"{what}: cannot write in {folder} ({e.strerror or e})") from None
    os.close(fd)
    os.unlink(tmp)


def check_file(path, option):
    """Check now that ``path`` can be written (not a folder; its folder writable): the path."""
    if path is None or is_stdout(path):
        return path
    path = Path(path)
    what = f"{option} {path}"
    if path.is_dir():
        raise InputError(f"{what}: is a folder, not a file")
    if path.exists() and not path.is_file():
        raise InputError(
            f"{what}: is not a regular file (a device, a pipe or a socket); give the path of a file"
        )
    _probe(path.resolve().parent, what)
    return path


def _identity(path):
    """What makes two paths one file: its device and inode if it exists (hard and symbolic
    links alike), else the absolute path with links resolved."""
    path = Path(path)
    if path.exists():
        st = path.stat()
        return ("file", st.st_dev, st.st_ino)
    return ("path", str(path.resolve()))


def check_apart(outputs, inputs=None):
    """Refuse an output that is one of the run's inputs or another of its outputs (a run never
    writes over what it reads, nor two results into one file): :class:`InputError`.
    ``outputs``: {option: path or None}; ``inputs``: {what it is: path or None}."""
    taken = {
        _identity(path): what
        for what, path in (inputs or {}).items()
        if path is not None and Path(path).is_file()
    }  # (a world by name is no file)
    for option, path in outputs.items():
        if path is None or is_stdout(path):
            continue
        key = _identity(path)
        if key in taken:
            raise InputError(
                f"{option} {path}: is also {taken[key]}; each output needs a file "
                f"of its own, apart from the inputs"
            )
        taken[key] = option


def check_png(path, option):
    """``check_file`` for a figure, which is written as PNG: its name must end in .png."""
    if path is not None and Path(path).suffix.lower() != ".png":
        raise InputError(f"{option} {path}: figures are written as PNG; give a name ending in .png")
    return check_file(path, option)


def check_folder(path, option, empty=True):
    """Check now that the folder output ``path`` can be written: an existing folder (holding
    nothing yet if ``empty``: outputs are never overwritten), or a new one whose parent exists
    (it is made itself when written, never its missing parents). The path."""
    path = Path(path)
    what = f"{option} {path}"
    if path.exists() and not path.is_dir():
        raise InputError(f"{what}: is a file, not a folder")
    if empty and path.is_dir() and any(path.iterdir()):
        raise InputError(
            f"{what}: the folder exists and is not empty (outputs are never overwritten)"
        )
    _probe(path if path.is_dir() else path.absolute().parent, what)
    return path


def reserve_folder(stem, option):
    """Make a new empty folder ``stem``, or ``stem-2``, ``stem-3``, … if it is taken (two runs
    started in the same second get two folders), and its parent if that is missing (a verb's
    own default place, as ``demo``'s ``out/``): the path."""
    stem = Path(stem)
    check_folder(stem.parent, option, empty=False)
    for n in range(1, 1000):
        path = stem if n == 1 else stem.with_name(f"{stem.name}-{n}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    raise InputError(f"{option}: no free folder name after {stem}-999")


def jsonable(value):
    """``value`` with numpy types made plain and NaN/inf made None (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def json_number(value, where) -> float:
    """A number read back from JSON as a float, null as NaN (``jsonable`` writes a non-finite
    number as null); anything else (a bool, a string) is an :class:`InputError` naming
    ``where``."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} must be a number, got {value!r}")
    return float(value)


def json_text(value) -> str:
    """``value`` as strict JSON text (NaN and infinities as null), indented, with a newline."""
    return json.dumps(jsonable(value), indent=2, allow_nan=False) + "\n"
