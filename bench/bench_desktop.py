"""A tick's cost on the desktop: the wall time of ``DesktopController.step()`` over a flight.

    python bench/bench_desktop.py [--tracker replan] [--world hummingbird]

The default world's mission (its identification flight, identified LOES and planned, rehearsed
plan, as ``demo`` makes it) is flown split (``desktop.fly_split``): the truth's vehicle as one
diagram, the controller as the other. Every ``step()`` call (one per capture frame: the
estimator's update, and at command ticks the mode switcher's decision with its re-solve and the
outer PD) is timed, in wall time and in the CPU time of its thread (which a loaded machine's
preemptions leave out). Prints the median, p99 and max of each, per stage too, and the stage of
the slowest tick. Goal: p99 ≤ 5 ms (a quarter of the 20 ms command period).
"""

import argparse
import time
import types

import numpy as np

from quadload_drake.desktop import STAGE_NAMES, DesktopController, fly_split
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification import identify
from quadload_drake.mission.judging import outcome_line
from quadload_drake.mission.planning_step import plan_mission
from quadload_drake.world import TRACKERS, load_scenario


def _spread(seconds):
    return (
        f"median {np.median(seconds) * 1e3:.3f} ms, p99 {np.percentile(seconds, 99) * 1e3:.3f} "
        f"ms, max {seconds.max() * 1e3:.3f} ms"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracker", choices=TRACKERS, default="replan")
    parser.add_argument("--world", default="hummingbird")
    args = parser.parse_args()
    scenario = load_scenario(args.world)
    lab = scenario.lab
    estimate = identify(fly_identification(scenario).flight_log(), f_max=lab.chirp.f_max)
    mission = types.SimpleNamespace(
        lab=lab,
        loes=estimate.loes,
        tracker=lab.mission.tracker,
        mission_plan=plan_mission(lab, estimate.loes),
        refused=False,
        refusal=None,
    )
    ticks = []
    step = DesktopController.step

    def timed(controller, t, frame):
        wall, cpu = time.perf_counter(), time.thread_time()
        command = step(controller, t, frame)
        ticks.append((time.perf_counter() - wall, time.thread_time() - cpu, t, command.stage))
        return command

    DesktopController.step = timed
    record, outcome = fly_split(scenario.truth, mission, args.tracker)
    print(f"{args.world}, tracker {args.tracker}: {outcome_line(outcome)}")
    print(f"step(): {len(ticks)} ticks; goal p99 <= 5 ms")
    stages = np.array([stage for *_, stage in ticks])
    for clock, column in (("wall", 0), ("cpu", 1)):
        seconds = np.array([tick[column] for tick in ticks])
        slowest = int(np.argmax(seconds))
        print(
            f"  {clock}: {_spread(seconds)} (the slowest at t = {ticks[slowest][2]:.2f} s, "
            f"stage {stages[slowest]}: {STAGE_NAMES[stages[slowest]]})"
        )
        for stage, name in STAGE_NAMES.items():
            if np.any(stages == stage):
                print(
                    f"    stage {stage} ({name}), {np.count_nonzero(stages == stage)} ticks: "
                    f"{_spread(seconds[stages == stage])}"
                )
    print(f"flight: {record.t[-1]:.2f} s simulated in {record.wall_time_s:.2f} s wall")


if __name__ == "__main__":
    main()
