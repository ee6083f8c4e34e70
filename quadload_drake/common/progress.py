"""Progress on long work, for a person watching: a bar over a sweep's trials, stage lines of a
mission. Both go to stderr, and only when it is a terminal and ``--quiet`` was not given, so
logs, pipes and tests see the results on stdout and nothing else.

See docs/sweeps.md#progress-on-a-terminal.
"""

import sys

__all__ = ["shown", "stage_printer", "TrialBar"]


def shown(quiet):
    """Whether progress is shown: not ``quiet``, and stderr is a terminal."""
    return not quiet and sys.stderr.isatty()


def stage_printer(quiet):
    """A ``say(message)`` printing a stage line on stderr, or doing nothing (see :func:`shown`)."""
    if not shown(quiet):
        return lambda message: None
    return lambda message: print(message, file=sys.stderr, flush=True)


class TrialBar:
    """A tqdm bar over a sweep's ``total`` trials, ``done`` of them run before (a resumed sweep):
    the count, each tracker's pass rate so far and the ETA (of the trials this run makes)."""

    def __init__(self, total, trackers, done=(), quiet=False):
        from tqdm import tqdm

        self._passed = dict.fromkeys(trackers, 0)
        self._count = 0
        for record in done:
            self._add(record)
        self._bar = tqdm(
            total=total,
            initial=len(done),
            unit="trial",
            file=sys.stderr,
            disable=not shown(quiet),
            dynamic_ncols=True,
            smoothing=0.1,
        )
        self._bar.set_postfix_str(self._rates(), refresh=False)

    def _add(self, record):
        self._count += 1
        for name in self._passed:
            self._passed[name] += "error" not in record and record["trackers"][name]["passed"]

    def _rates(self):
        if not self._count:
            return ""
        return "passed " + ", ".join(
            f"{name} {n / self._count:.0%}" for name, n in self._passed.items()
        )

    def update(self, record):
        """One more trial done: ``record``."""
        self._add(record)
        self._bar.set_postfix_str(self._rates(), refresh=False)
        self._bar.update()

    def close(self):
        self._bar.close()
