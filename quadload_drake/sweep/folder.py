"""A sweep's folder: its parameters first, its records streamed as they land, so it can resume.

``world.yaml`` (the base world) and ``sweep.json`` (trials, seed, trackers, perturbations) are
written before any trial. ``records.jsonl`` gets one JSON line per trial in completion order,
flushed and fsynced before the next record is taken: a sweep killed by SIGINT or SIGKILL loses
only the trials in flight. A resumed sweep reads all three back; a truncated last line (the
record being written when the sweep was killed) is cut off, so that trial runs again.
``parts.json`` lists each run of the sweep (the first, each resume): its executor, jobs, trials
run and wall time, rewritten as each record lands (a killed part counts until its last record).
The report (``quadload_drake.sweep.report``) is written last.

See docs/sweeps.md#streaming-and-resuming.
"""

import dataclasses
import fcntl
import json
import os
import time
from pathlib import Path

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import json_text, jsonable, write_all
from quadload_drake.world import load_scenario, world_to_yaml

__all__ = [
    "SweepParameters",
    "start",
    "read",
    "read_parts",
    "RecordStream",
    "PARAMETERS",
    "WORLD",
    "RECORDS",
    "PARTS",
]

PARAMETERS, WORLD, RECORDS, PARTS = "sweep.json", "world.yaml", "records.jsonl", "parts.json"


@dataclasses.dataclass(frozen=True)
class SweepParameters:
    """What fixes a sweep's records (with its base world): the trials are the first ``trials``
    seeds of ``seed`` (``quadload_drake.sweep.runner.trial_seeds``)."""

    trials: int
    seed: int
    trackers: tuple
    perturbations: (
        dict  # dotted field -> (kind, low, high), as quadload_drake.sweep.runner.PERTURBATIONS
    )


def _fsync_folder(folder):
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def start(folder, parameters, world):
    """Write the base ``world`` and the ``parameters`` into ``folder`` (checked empty before),
    before any trial runs; ``sweep.json`` last, so a folder that has it has its world."""
    folder = Path(folder)
    write_all({folder / WORLD: world_to_yaml(world)})
    write_all({folder / PARAMETERS: json_text(dataclasses.asdict(parameters))})
    _fsync_folder(folder)


def _parameters(folder):
    path = Path(folder) / PARAMETERS
    if not path.is_file():
        raise InputError(
            f"--resume {folder}: no {PARAMETERS} there (not a folder written by sweep --out)"
        )
    try:
        data = json.loads(path.read_text())
        parameters = SweepParameters(**data)
        trackers = tuple(parameters.trackers)
        perturbations = {k: tuple(v) for k, v in parameters.perturbations.items()}
        valid = (
            isinstance(parameters.trials, int)
            and parameters.trials >= 1
            and isinstance(parameters.seed, int)
            and parameters.seed >= 0
            and trackers
            and all(len(v) == 3 for v in perturbations.values())
        )
    except (OSError, UnicodeDecodeError, ValueError, TypeError, AttributeError) as e:
        raise InputError(
            f"--resume {folder}: {PARAMETERS} is not a sweep's parameters "
            f"({(str(e).splitlines() or [type(e).__name__])[0]})"
        ) from None
    if not valid:
        raise InputError(f"--resume {folder}: {PARAMETERS} is not a sweep's parameters")
    return dataclasses.replace(parameters, trackers=trackers, perturbations=perturbations)


def _records(path):
    """The records of ``records.jsonl`` and the length in bytes of its complete lines (a last
    line without its newline was cut short by a kill, and is not a record)."""
    if not path.exists():
        return [], 0
    data = path.read_bytes()
    complete = data[: data.rfind(b"\n") + 1]
    records = []
    for number, line in enumerate(complete.splitlines(), 1):
        try:
            record = json.loads(line)
        except (UnicodeDecodeError, ValueError):
            record = None
        if not (isinstance(record, dict) and "seed" in record):
            raise InputError(f"--resume: {path} line {number} is not a trial's record")
        records.append(record)
    return records, len(complete)


def read(folder):
    """A sweep folder's ``(parameters, world, records, length)``: ``length`` is the size in
    bytes of the records' complete lines (where :class:`RecordStream` resumes writing)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"--resume {folder}: no such folder")
    parameters = _parameters(folder)
    world = load_scenario(folder / WORLD).truth
    records, length = _records(folder / RECORDS)
    return parameters, world, records, length


def read_parts(folder):
    """The parts of the sweep in ``folder`` so far (``parts.json``; none before any record)."""
    path = Path(folder) / PARTS
    if not path.exists():
        return []
    try:
        parts = json.loads(path.read_text())
        valid = isinstance(parts, list) and all(
            isinstance(p["wall_time_s"], (int, float)) for p in parts
        )
    except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError):
        valid = False
    if not valid:
        raise InputError(f"--resume {folder}: {PARTS} is not a list of the sweep's parts")
    return parts


class RecordStream:
    """``records.jsonl`` of a sweep folder, open for appending from ``length`` bytes (a cut-short
    last line dropped) and locked: a second sweep writing the same folder is an InputError.
    ``part`` ({executor, jobs}) is this run of the sweep: its trials and wall time go into
    ``parts.json`` after the folder's earlier parts as each record lands."""

    def __init__(self, folder, length=0, part=None):
        self.path = Path(folder) / RECORDS
        self._file = open(self.path, "ab")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            raise InputError(f"{folder}: another sweep is writing {RECORDS} there") from None
        self._file.truncate(length)
        self.written = 0
        self._earlier = read_parts(folder)
        self._part, self._start = dict(part or {}), time.perf_counter()

    @property
    def parts(self):
        """The sweep's parts: the folder's earlier ones, then this one so far."""
        return [
            *self._earlier,
            {
                **self._part,
                "trials_run": self.written,
                "wall_time_s": time.perf_counter() - self._start,
            },
        ]

    def write(self, record):
        """Append ``record`` as one line, flushed and fsynced before this returns."""
        self._file.write(json.dumps(jsonable(record), allow_nan=False).encode("utf-8") + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.written += 1
        write_all({self.path.with_name(PARTS): json_text(self.parts)})

    def finish(self, wall_time_s):
        """This part ended after ``wall_time_s``: the parts, as written into ``parts.json``."""
        parts = self.parts
        parts[-1]["wall_time_s"] = wall_time_s
        write_all({self.path.with_name(PARTS): json_text(parts)})
        return parts

    def close(self):
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
