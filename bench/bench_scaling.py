"""Scaling of a sweep: trials per second with 1 and 2 workers, on the process pool and on Dask.

    python bench/bench_scaling.py [--trials 4] [--trackers replan] [--workers 1,2] [--repeats 1]
                                  [--no-dask]

For each executor (the spawned process pool; a Dask LocalCluster of worker processes with one
thread each, which needs the [cluster] extra) and each worker count, the time from starting the
executor to the last record of the same ``--trials`` seeds (start-up, the workers' imports and
first-trial warm-up included, as a user meets them), its median over ``--repeats``, trials/s and
the parallel efficiency (rate with n workers / (n x the rate with 1)). Then what bounds a large
sweep: each executor's overhead per task (no-op tasks), the size of a record, the cost of
the fsync that streams each one (sweep --out), and a worker's peak memory. The machine's load
average is printed with each run: this machine is shared, so read the rates with it.
"""

import argparse
import json
import os
import resource
import statistics
import tempfile
import time

from quadload_drake.sweep.executors import trial_executor
from quadload_drake.sweep.runner import sweep
from quadload_drake.world import World

NOOP_TASKS = 2000


def children_cpu_s():
    """CPU seconds (user + system) of this process's finished children and theirs."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_sweep(trials, workers, trackers, dask):
    """Wall time from starting the executor to the last record, the executor's start-up, the
    workers' CPU seconds (reaped when the executor closes) and the records."""
    start, cpu = time.perf_counter(), children_cpu_s()
    with trial_executor(workers, dask) as executor:
        up = time.perf_counter() - start
        result = sweep(World(), trials, seed=0, jobs=workers, trackers=trackers, executor=executor)
    return time.perf_counter() - start, up, children_cpu_s() - cpu, result["records"]


def overhead_per_task(workers, dask):
    """Seconds per no-op task, submitted all at once and waited for (the executor already up)."""
    with trial_executor(workers, dask) as executor:
        list(executor.map(abs, range(workers * 4)))  # (the workers started)
        start = time.perf_counter()
        futures = [executor.submit(abs, -i) for i in range(NOOP_TASKS)]
        for future in futures:
            future.result()
        return (time.perf_counter() - start) / NOOP_TASKS


def fsync_per_record(record, n=200):
    line = (json.dumps(record) + "\n").encode()
    with tempfile.NamedTemporaryFile(dir=".") as f:
        start = time.perf_counter()
        for _ in range(n):
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
        return (time.perf_counter() - start) / n


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--trackers", default="replan")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--no-dask", action="store_true", help="the process pool only")
    args = parser.parse_args()
    trackers = tuple(args.trackers.split(","))
    counts = [int(n) for n in args.workers.split(",")]
    kinds = [("pool", None)] + ([] if args.no_dask else [("dask", "local")])
    print(
        f"{args.trials} trials (seed 0, trackers {', '.join(trackers)}), {os.cpu_count()} cores; "
        "time from starting the executor to the last record",
        flush=True,
    )
    rates, cpu_per_trial, share, records = {}, {}, {}, None
    for name, dask in kinds:
        for n in counts:
            runs = []
            for _ in range(args.repeats):
                load = os.getloadavg()[0]
                wall, up, cpu, records = timed_sweep(args.trials, n, trackers, dask)
                runs.append((wall, cpu))
                print(
                    f"  {name} x{n}: {wall:6.1f} s (executor up in {up:.1f} s), workers' CPU "
                    f"{cpu:.1f} s, "
                    f"load average before {load:.1f}, after {os.getloadavg()[0]:.1f}",
                    flush=True,
                )
            wall, cpu = (statistics.median(v) for v in zip(*runs))
            rates[name, n], cpu_per_trial[name, n], share[name, n] = (
                args.trials / wall,
                cpu / args.trials,
                cpu / (wall * n),
            )
    print(
        "\nefficiency: trials/s with n workers over n x trials/s with 1; CPU share: the workers' "
        "CPU time "
        "over n x wall (below 100 %: the cores were busy with other work, or the workers idle)"
    )
    print(
        f"{'executor':<8} {'workers':>7} {'trials/s':>9} {'wall s/trial':>12} {'CPU s/trial':>11} "
        f"{'CPU share':>9} {'efficiency':>10}"
    )
    for (name, n), rate in rates.items():
        efficiency = rate / (n * rates[name, counts[0]] / counts[0])
        print(
            f"{name:<8} {n:>7} {rate:9.4f} {1 / rate:12.1f} {cpu_per_trial[name, n]:11.1f} "
            f"{share[name, n]:9.0%} {efficiency:10.0%}"
        )
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    size = statistics.median(len(json.dumps(r)) for r in records)
    print(
        f"\nrecord: {size:.0f} bytes of JSON (median); streamed with fsync: "
        f"{fsync_per_record(records[0]) * 1e3:.2f} ms a record here"
    )
    print(f"largest pool worker's peak memory: {peak_mb:.0f} MB")
    for name, dask in kinds:
        print(
            f"{name}: {overhead_per_task(2, dask) * 1e3:.2f} ms per no-op task (2 workers, "
            f"{NOOP_TASKS} tasks)"
        )


if __name__ == "__main__":
    main()
