"""Shared by the bench scripts: the median wall time of repeated runs."""

import statistics
import time


def median_seconds(run, repeats):
    """Median wall time (s) of ``repeats`` calls of ``run()``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
