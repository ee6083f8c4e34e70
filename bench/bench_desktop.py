"""A tick's cost on the desktop: the wall time of ``DesktopController.step()`` over a flight.

    python bench/bench_desktop.py [--tracker replan] [--world hummingbird]

The default world's mission (its identification flight, identified LOES and planned, rehearsed
plan, as ``demo`` makes it) is flown split (``desktop.fly_split``): the truth's vehicle as one
diagram, the controller as the other. Every ``step()`` call (one per capture frame: the
estimator's update, and at command ticks the mode switcher's decision with its re-solve and the
outer PD) is timed. Prints the median, p99 and max wall time and the stage of the slowest
tick. Goal: p99 ≤ 5 ms (a quarter of the 20 ms command period).
"""

import argparse
import time
import types

import numpy as np

from quadload_drake.desktop import STAGE_NAMES, DesktopController, fly_split
from quadload_drake.identification import identify
from quadload_drake.identification_flight import fly_identification
from quadload_drake.mission import outcome_line, plan_mission
from quadload_drake.world import TRACKERS, load_scenario


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracker", choices=TRACKERS, default="replan")
    parser.add_argument("--world", default="hummingbird")
    args = parser.parse_args()
    scenario = load_scenario(args.world)
    lab = scenario.lab
    estimate = identify(fly_identification(scenario).flight_log(), f_max=lab.chirp.f_max)
    mission = types.SimpleNamespace(lab=lab, loes=estimate.loes, tracker=lab.mission.tracker,
                                    mission_plan=plan_mission(lab, estimate.loes),
                                    refused=False, refusal=None)
    ticks = []
    step = DesktopController.step

    def timed(controller, t, frame):
        start = time.perf_counter()
        command = step(controller, t, frame)
        ticks.append((time.perf_counter() - start, t, command.stage))
        return command

    DesktopController.step = timed
    record, outcome = fly_split(scenario.truth, mission, args.tracker)
    seconds = np.array([s for s, _, _ in ticks])
    slowest = int(np.argmax(seconds))
    print(f"{args.world}, tracker {args.tracker}: {outcome_line(outcome)}")
    print(f"step(): {seconds.size} ticks, median {np.median(seconds) * 1e3:.3f} ms, "
          f"p99 {np.percentile(seconds, 99) * 1e3:.3f} ms, max {seconds.max() * 1e3:.3f} ms "
          f"(t = {ticks[slowest][1]:.2f} s, stage {ticks[slowest][2]}: "
          f"{STAGE_NAMES[ticks[slowest][2]]}); goal p99 <= 5 ms")
    for stage, name in STAGE_NAMES.items():
        mine = [s for s, _, st in ticks if st == stage]
        if mine:
            print(f"  stage {stage} ({name}): {len(mine)} ticks, median "
                  f"{np.median(mine) * 1e3:.3f} ms, p99 {np.percentile(mine, 99) * 1e3:.3f} ms, "
                  f"max {max(mine) * 1e3:.3f} ms")
    print(f"flight: {record.t[-1]:.2f} s simulated in {record.wall_time_s:.2f} s wall")


if __name__ == "__main__":
    main()
