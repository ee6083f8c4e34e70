"""Other worlds: the whole mission on the corners of the ranges a lab may fly, one world each.

    python bench/bench_worlds.py [--jobs 2] [--tracker T] [--only NAME ...]

Each world changes the default one (the truth; the lab knows it exactly unless the world says
otherwise) and flies identification, planning, the verdict and the pass with the default tracker.
Prints per world: the verdict, the outcome, the least clearance, the stop and the swing; and
whether the world's swung-up system fits the gap with 2 cm to spare on each side (the quad's
top and the load's bottom at the largest swing the planner may ask for), so that a world that
fits and is refused shows. Goal: every world passes with >= 2 cm or is refused before stage II
with a reason; none touches the wall.
"""

import argparse
import concurrent.futures
import math
import multiprocessing

from quadload_drake.mission.judging import outcome_line
from quadload_drake.mission.run import run_mission
from quadload_drake.planning.terminal import SWING_LIMIT_RAD
from quadload_drake.world import Scenario, World, replace_field, validate


def _window(bottom, height=1.0, wall_y=2.0):
    """A window and the hover altitude to match (the quad centred for a 45° swing)."""
    return {
        "window.gap_bottom": bottom,
        "window.gap_height": height,
        "window.wall_y": wall_y,
        "hover.z": bottom + 0.5 * height + 0.35,
    }


WORLDS = {
    "default": {},
    "cable 0.8 m": {"cable.length": 0.8},
    "cable 1.2 m": {"cable.length": 1.2, "hover.z": 1.7},
    "load 0.05 kg": {"load.mass": 0.05},
    "load 0.09 kg": {"load.mass": 0.09},
    "quad 0.45 kg": {"quadrotor.mass": 0.45},
    "quad 0.6 kg, tilt 0.6 rad": {"quadrotor.mass": 0.6, "quadrotor.tilt_max": 0.6},
    "link 40 ms": {"command_link.delay_s": 0.04},
    "link 30 ms": {"command_link.delay_s": 0.03},
    "noise 3 mm": {"motion_capture.noise_std": 0.003},
    "gust +1 m/s": {"gust.peak_speed": 1.0, "gust.start": 6.0, "gust.duration": 1.0},
    "gust -1 m/s": {"gust.peak_speed": -1.0, "gust.start": 7.0, "gust.duration": 1.0},
    "window 2.5 m away": _window(0.9, wall_y=2.5),
    "lower edge 1.3 m": _window(1.3),
    "gap 0.9 m": _window(0.9, 0.9),
    "gap 0.9 m, cable 0.8 m": {**_window(0.9, 0.9), "cable.length": 0.8},
    "gap 0.1 m": {"window.gap_bottom": 1.4, "window.gap_height": 0.1},
    "wrong lab (0.09 kg, 1.03 m, 35 ms)": {
        "load.mass": 0.09,
        "cable.length": 1.03,
        "command_link.delay_s": 0.035,
    },
}
LAB = {
    "wrong lab (0.09 kg, 1.03 m, 35 ms)": {
        "load.mass": 0.07,
        "cable.length": 1.0,
        "command_link.delay_s": 0.02,
    }
}


def scenario(name):
    truth = World()
    for path, value in WORLDS[name].items():
        truth = replace_field(truth, path, value)
    lab = truth
    for path, value in LAB.get(name, {}).items():
        lab = replace_field(lab, path, value)
    return Scenario(validate(truth), validate(lab))


def fits(world):
    """Whether the system swung to the planner's largest angle fits the gap with 2 cm a side."""
    height = (
        0.5 * world.quadrotor.body_height
        + world.cable.length * math.cos(SWING_LIMIT_RAD)
        + world.load.radius
    )
    return height + 0.04 <= world.window.gap_height


def fly(name, tracker):
    s = scenario(name)
    result = run_mission(s, trackers=(tracker or s.lab.mission.tracker,))
    outcome = next(iter(result.outcomes.values()))
    return name, fits(s.lab), outcome


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tracker", help="the tracker (default: the world's)")
    parser.add_argument("--only", nargs="*", help="world names to fly (default: all)")
    args = parser.parse_args()
    names = args.only or list(WORLDS)
    with concurrent.futures.ProcessPoolExecutor(
        args.jobs, mp_context=multiprocessing.get_context("spawn")
    ) as pool:
        results = list(pool.map(fly, names, [args.tracker] * len(names)))
    touched = 0
    for name, fit, outcome in results:
        touched += bool(outcome["contacts"])
        verdict = "REFUSED" if outcome["refused"] else "passed" if outcome["passed"] else "FAILED"
        print(f"{name:<36} fits {'yes' if fit else 'no ':<3} {verdict:<8} {outcome_line(outcome)}")
    passed = sum(o["passed"] for _, _, o in results)
    refused = sum(o["refused"] for _, _, o in results)
    print(
        f"{len(results)} worlds: {passed} passed, {refused} refused, "
        f"{len(results) - passed - refused} flown and failed, {touched} touched the wall"
    )


if __name__ == "__main__":
    main()
