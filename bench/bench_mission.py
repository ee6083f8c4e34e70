"""Wall time of the whole mission pipeline on the default world, every tracker flown.

    python bench/bench_mission.py [--repeat N]

run_mission(World(), trackers=TRACKERS): identification flight → identify → plan → one window
flight per tracker. Median of N (default 3) runs, the split of where the time goes, and each
window flight's real-time factor (simulated s per wall s), and the final plan's solver and times
(the rest of the planning step is the x_F/altitude search and the rehearsal). Goals: the whole
mission ≤ 2 s (a demo ≤ 60 s); the planning step ≤ 0.3 s.
"""

import argparse
import statistics

from quadload_drake.mission import outcome_line, planner_text, run_mission
from quadload_drake.world import TRACKERS
from quadload_drake.world import World

STAGES = (("identification flight", "identification_flight_s"), ("identify", "identify_s"),
          ("planning", "planning_s"), ("window flights", "window_flights_s"), ("total", "total_s"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs to take the median of (default 3)")
    args = parser.parse_args()
    world = World()
    results = [run_mission(world, trackers=TRACKERS) for _ in range(args.repeat)]
    print(f"mission pipeline, default world, trackers {', '.join(TRACKERS)}: median of {args.repeat}")
    for label, key in STAGES:
        runs = [r.timings[key] for r in results]
        print(f"  {label:<22} {statistics.median(runs):7.2f} s   (runs: "
              f"{', '.join(f'{v:.2f}' for v in runs)})")
    print("  goals: total <= 2 s (a demo <= 60 s), planning <= 0.3 s")
    plans = [r.mission_plan.plan for r in results]
    print(f"  final plan: {planner_text(plans[0])}, solve "
          f"{statistics.median(p.solve_time_s for p in plans) * 1e3:.1f} ms, build and the rest "
          f"{statistics.median(p.build_time_s for p in plans) * 1e3:.1f} ms (medians); the search "
          f"and the rehearsal the rest of the planning step")
    identification = [r.identification for r in results]
    print(f"  identification flight: {identification[0].t[-1]:.1f} s simulated, real-time factor "
          f"{statistics.median(f.t[-1] / f.wall_time_s for f in identification):.1f}x")
    print("window flights (median of runs):")
    for tracker in TRACKERS:
        flights = [r.flights[tracker] for r in results]
        print(f"  {tracker:<12} {flights[0].t[-1]:.1f} s simulated in "
              f"{statistics.median(f.wall_time_s for f in flights):.2f} s, real-time factor "
              f"{statistics.median(f.t[-1] / f.wall_time_s for f in flights):5.1f}x;  "
              + outcome_line(results[-1].outcomes[tracker]))


if __name__ == "__main__":
    main()
