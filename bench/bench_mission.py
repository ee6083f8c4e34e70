"""Wall time of the whole mission pipeline on the default world, every tracker flown.

    python bench/bench_mission.py [--repeat N]
    python bench/bench_mission.py --planning [--repeat N]

run_mission(World(), trackers=TRACKERS): identification flight → identify → plan → one window
flight per tracker. Median of N (default 3) runs, the split of where the time goes, and each
window flight's real-time factor (simulated s per wall s), and the final plan's solver and times
(the rest of the planning step is the x_F/altitude search and the rehearsal). Goals: the whole
mission ≤ 2 s (a demo ≤ 60 s); the planning step ≤ 0.3 s.

``--planning``: the planning step alone (``plan_mission`` on the default world's identified
LOES, identified once), in process CPU time, and where it goes: the x_F search's candidate
plans and their cost bounds, the stage-III predictions, the altitude balancing (clearance
tables), the stop plans, the final plans, the replan tracker's build, the rehearsal's
simulations (Drake's ``Simulator.AdvanceTo``) and the rest; the planning step outside the simulator
is the total less
the simulations. Goal: ≤ 1.0 CPU s outside the simulator.
"""

import argparse
import functools
import statistics
import time

from pydrake.systems.analysis import Simulator

from quadload_drake.identification import identify
from quadload_drake.identification_flight import fly_identification
from quadload_drake.mission import outcome_line, planner_text, run_mission
from quadload_drake.planning import terminal
from quadload_drake.world import TRACKERS, World, as_scenario

try:  # (the folders of today; a tree before them had the mission and trackers at the top)
    from quadload_drake.flights import trackers
    from quadload_drake.mission import planning_step as mission
except ImportError:
    from quadload_drake import mission, trackers

STAGES = (
    ("identification flight", "identification_flight_s"),
    ("identify", "identify_s"),
    ("planning", "planning_s"),
    ("window flights", "window_flights_s"),
    ("total", "total_s"),
)


def _timed(owner, name, clock, key=None):
    """Wrap ``owner.name`` to add its process CPU time to ``clock[key or name]``."""
    function = getattr(owner, name)

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        label = key(args, kwargs) if callable(key) else key or name
        start = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            clock[label] = clock.get(label, 0.0) + time.process_time() - start

    setattr(owner, name, wrapper)


def planning_split(repeat):
    """The planning step's process CPU time and its split, medians of ``repeat`` runs."""
    scenario = as_scenario(World())
    record = fly_identification(scenario)
    loes = identify(record.flight_log(), f_max=scenario.lab.chirp.f_max).loes
    clock, searching = {}, []
    _timed(
        mission,
        "plan_swing",
        clock,
        lambda args, kwargs: "search: candidate plans" if searching else "final plans",
    )
    search = terminal.choose_terminal

    def choose_terminal(*args, **kwargs):
        searching.append(True)
        try:
            return search(*args, **kwargs)
        finally:
            searching.pop()

    mission.choose_terminal = choose_terminal
    if hasattr(mission, "cost_bound"):  # (the code under test may predate the bound)
        _timed(mission, "cost_bound", clock, "search: cost bounds")
    _timed(terminal, "_stage_three", clock, "stage-III predictions")
    _timed(terminal, "_best_altitude", clock, "search: altitude balancing")
    _timed(terminal, "plan_stop", clock, "stop plans")
    _timed(trackers.ReplanTracker, "__init__", clock, "replan tracker build")
    _timed(Simulator, "AdvanceTo", clock, "rehearsal simulations")
    runs = []
    for _ in range(repeat):
        clock.clear()
        start = time.process_time()
        planned = mission.plan_mission(scenario.lab, loes)
        clock["total"] = time.process_time() - start
        runs.append(dict(clock))
    print(
        f"planning step, default world: x_F {planned.spec.xf}, z {planned.z_cruise:.6f} m, "
        f"dive {planned.dive_m:g} m, slack {planned.slack}, go {planned.verdict.go}; process "
        f"CPU s, median of {repeat}"
    )
    for label in runs[0]:
        values = [run.get(label, 0.0) for run in runs]
        print(f"  {label:<32} {statistics.median(values):7.3f} s")
    outside = [run["total"] - run.get("rehearsal simulations", 0.0) for run in runs]
    print(f"  {'outside the simulator':<32} {statistics.median(outside):7.3f} s   (goal <= 1.0 s)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeat", type=int, default=3, help="runs to take the median of (default 3)"
    )
    parser.add_argument(
        "--planning", action="store_true", help="the planning step alone, and its split"
    )
    args = parser.parse_args()
    if args.planning:
        planning_split(args.repeat)
        return
    world = World()
    results = [run_mission(world, trackers=TRACKERS) for _ in range(args.repeat)]
    print(
        f"mission pipeline, default world, trackers {', '.join(TRACKERS)}: median of {args.repeat}"
    )
    for label, key in STAGES:
        runs = [r.timings[key] for r in results]
        print(
            f"  {label:<22} {statistics.median(runs):7.2f} s   (runs: "
            f"{', '.join(f'{v:.2f}' for v in runs)})"
        )
    print("  goals: total <= 2 s (a demo <= 60 s), planning <= 0.3 s")
    plans = [r.mission_plan.plan for r in results]
    print(
        f"  final plan: {planner_text(plans[0])}, solve "
        f"{statistics.median(p.solve_time_s for p in plans) * 1e3:.1f} ms, build and the rest "
        f"{statistics.median(p.build_time_s for p in plans) * 1e3:.1f} ms (medians); the search "
        f"and the rehearsal the rest of the planning step"
    )
    identification = [r.identification for r in results]
    print(
        f"  identification flight: {identification[0].t[-1]:.1f} s simulated, real-time factor "
        f"{statistics.median(f.t[-1] / f.wall_time_s for f in identification):.1f}x"
    )
    print("window flights (median of runs):")
    for tracker in TRACKERS:
        flights = [r.flights[tracker] for r in results]
        print(
            f"  {tracker:<12} {flights[0].t[-1]:.1f} s simulated in "
            f"{statistics.median(f.wall_time_s for f in flights):.2f} s, real-time factor "
            f"{statistics.median(f.t[-1] / f.wall_time_s for f in flights):5.1f}x;  "
            + outcome_line(results[-1].outcomes[tracker])
        )


if __name__ == "__main__":
    main()
