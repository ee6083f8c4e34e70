"""Speed of the identification flight (25 s simulated): wall time and real-time factor, median of 5,
then a profile of one flight showing where the time goes. Run: python bench/bench_idflight.py"""

import cProfile
import pstats
import statistics
import time

from quadload_drake.flights.identification_flight import build_identification_flight
from quadload_drake.flights.vehicle import simulate
from quadload_drake.world import World


def one_flight(world):
    start = time.perf_counter()
    diagram, handles = build_identification_flight(world)
    built = time.perf_counter()
    record = simulate(diagram, handles, 25.0)
    return built - start, record.wall_time_s


def main():
    world = World()
    one_flight(world)  # warm-up (imports, first-use costs)
    runs = [one_flight(world) for _ in range(5)]
    build = statistics.median(r[0] for r in runs)
    sim = statistics.median(r[1] for r in runs)
    print("identification flight, 25 s simulated, median of 5")
    print(f"  build   {build * 1e3:7.1f} ms")
    print(f"  simulate {sim:6.3f} s   real-time factor {25.0 / sim:5.1f}x   (goal >= 30x)")
    profile = cProfile.Profile()
    diagram, handles = build_identification_flight(world)
    profile.runcall(simulate, diagram, handles, 25.0)
    print("\nwhere the time goes (one flight, profiled, top 10 by own time):")
    pstats.Stats(profile).sort_stats("tottime").print_stats(10)


if __name__ == "__main__":
    main()
