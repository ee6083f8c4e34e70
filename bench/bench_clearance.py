"""Cost of the clearance geometry (goal ≤ 30 µs for all three bodies) and of the monitor per
simulator step, on the hybrid plant beside the wall with the world's integrator: hovering still
(no witness fires: the per-step cost) and swinging (each closest approach is isolated by Drake).

    python bench/bench_clearance.py [--repeats N]
Prints medians; nothing here is a test.
"""

import argparse
import statistics
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from timing import median_seconds  # bench/timing.py

from quadload_drake.geometry.clearance import clearances
from quadload_drake.systems.clearance import ClearanceMonitor
from quadload_drake.systems.plant import PlanarQuadrotorLoad, hover_state
from quadload_drake.world import World

STATES = {
    "far from the wall": lambda w: hover_state(w, y=0.0),
    "approaching, swinging": lambda w: np.array([1.6, 1.6, 0.3, 0.6, 1.0, 1, 0, 0.1, 0.5, 0]),
    "in the gap, swung up": lambda w: np.array([2.0, 1.75, -0.2, 0.7, 1.0, 1, 0, 0.1, -0.5, 0]),
    "level, penetrating": lambda w: hover_state(w, y=2.0),
}


def hover_seconds(world, with_monitor, swing, duration=5.0):
    """(wall time, steps, report) of the plant hovering beside the wall, load swung ``swing``
    rad."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(PlanarQuadrotorLoad(world))
    thrust = builder.AddSystem(ConstantVectorSource([world.total_mass * world.gravity, 0.0]))
    builder.Connect(thrust.get_output_port(), plant.get_input_port())
    if with_monitor:
        monitor = builder.AddSystem(ClearanceMonitor(world))
        builder.Connect(plant.GetOutputPort("state"), monitor.get_input_port())
    simulator = Simulator(builder.Build())
    s = world.simulation
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=s.integrator, max_step_size=s.max_step, accuracy=s.accuracy
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    context.SetAccuracy(s.accuracy)
    x0 = hover_state(world, y=world.window.wall_y - 0.85, z=world.window.gap_bottom + 0.6)
    x0[3] = swing  # 0.9 rad: the load swings to about a centimetre from the lower edge
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    elapsed = time.perf_counter() - start
    report = monitor.report(monitor.GetMyContextFromRoot(context)) if with_monitor else None
    return elapsed, simulator.get_num_steps_taken(), report


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    world = World()
    n = 5000
    for name, make in STATES.items():
        x = make(world)
        per = median_seconds(lambda x=x: [clearances(world, x) for _ in range(n)], args.repeats) / n
        print(f"clearances(), {name:22s}: {per * 1e6:5.1f} µs  {np.round(clearances(world, x), 4)}")
    for swing in (0.0, 0.9):
        bare = [hover_seconds(world, False, swing) for _ in range(args.repeats)]
        watched = [hover_seconds(world, True, swing) for _ in range(args.repeats)]
        t_bare = statistics.median(b[0] for b in bare)
        t_watched = statistics.median(w[0] for w in watched)
        steps_bare, steps_watched, report = bare[0][1], watched[0][1], watched[0][2]
        added = t_watched - t_bare
        print(
            f"swing {swing} rad, 5 s: plant alone {steps_bare} steps, "
            f"{t_bare / steps_bare * 1e6:.1f} µs/step; with the monitor {steps_watched} steps, "
            f"{t_watched / steps_watched * 1e6:.1f} µs/step; the monitor adds "
            f"{added * 1e3:.0f} ms = {added / steps_bare * 1e6:.1f} µs/step"
        )
        print("  report:", {k: report[k] for k in ("min_clearance_m", "collided")})


if __name__ == "__main__":
    main()
