"""Output files are written whole or not at all: a temporary file beside the target, then a rename."""

import os
import tempfile
from pathlib import Path

__all__ = ["write_text_atomically", "write_bytes_atomically", "check_writable"]


def check_writable(path, option):
    """Raise :class:`InputError` now if ``path`` cannot be written (checked before the work)."""
    from quadload_drake.errors import InputError
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, not a file")
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise InputError(f"{option} {path}: cannot write there (no such folder, or not writable)")


def write_bytes_atomically(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that a reader never sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomically(path, text: str) -> Path:
    """Text version of :func:`write_bytes_atomically` (UTF-8)."""
    return write_bytes_atomically(path, text.encode("utf-8"))
