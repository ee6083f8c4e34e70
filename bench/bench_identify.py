"""Speed of identification: a 25 s, 100 Hz log end to end (CSV read → LoesEstimate),
goal ≤ 50 ms; and the online identifier's cost per sample in a Drake simulation, goal ≤ 50 µs.

    python bench/bench_identify.py [--repeats N]
Prints medians and their ratio to the goal; nothing here is a test.
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from timing import median_seconds  # bench/timing.py

from quadload_drake.identification import identify, read_log, write_log
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.identification.online import OnlineLoesIdentifier
from quadload_drake.identification.synthetic import synthetic_log


def replay_seconds(log, with_identifier):
    """Wall time of replaying ``log`` through a zero-order hold, with or without the identifier."""
    h = 1.0 / log.rate_hz
    t = np.append(log.t, log.t[-1] + h)
    builder = DiagramBuilder()
    replay = builder.AddSystem(
        TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(t, np.hstack([log.positions, log.positions[:, -1:]]))
        )
    )
    if with_identifier:
        identifier = builder.AddSystem(OnlineLoesIdentifier(log.rate_hz, log.n, offset=h / 2))
        builder.Connect(replay.get_output_port(), identifier.get_input_port())
    else:  # the same periodic event count, doing nothing: the simulator's own per-sample cost
        idle = LeafSystem()
        idle.DeclarePeriodicDiscreteUpdateEvent(h, h / 2, lambda c, s: EventStatus.DidNothing())
        idle.DeclareDiscreteState(1)
        builder.AddSystem(idle)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(t[-1])
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    log = synthetic_log(
        PAPER_LOES, noise=0.001, seed=1, f_max=0.7, chirp=20.0, start=2.0, settle=3.0
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = write_log(Path(tmp) / "flight.csv", log)
        identify(read_log(path))  # warm caches (differentiator weights)
        read = median_seconds(lambda: read_log(path), args.repeats)
        total = median_seconds(lambda: identify(read_log(path)), args.repeats)
    print(f"log: {log.n} samples at {log.rate_hz:g} Hz ({log.n / log.rate_hz:g} s)")
    print(
        f"end to end (CSV read → estimate): median {total * 1e3:.1f} ms over {args.repeats} "
        f"(read {read * 1e3:.1f} ms) = {total / 50e-3:.2f}x the 50 ms goal"
    )
    full = statistics.median(replay_seconds(log, True) for _ in range(5))
    idle = statistics.median(replay_seconds(log, False) for _ in range(5))
    per, own = full / log.n, (full - idle) / log.n
    print(
        f"online identifier: median {per * 1e6:.1f} µs per sample in the replay diagram, "
        f"{own * 1e6:.1f} µs of it the identifier's own (replay with an idle event: "
        f"{idle / log.n * 1e6:.1f} µs) = {own / 50e-6:.2f}x the 50 µs goal"
    )


if __name__ == "__main__":
    main()
