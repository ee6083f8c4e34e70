"""What repairing an imperfect mocap log costs the estimate: the simulated identification flight
(100 Hz, 1 mm noise), spoiled as a lab's log is, identified against its clean estimate.

    python bench/bench_repair.py [--f-max HZ]
Prints the relative change of K, ω_n and ζ per case (the goal: 1 %, 1 %, 10 %) and the warning
that says what was repaired; nothing here is a test.
"""

import argparse

import numpy as np

from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification import identify
from quadload_drake.identification.logs import FlightLog
from quadload_drake.world import load_scenario


def cases(log):
    """name -> (t, y_Q, z_Q, y_P, z_P, options) of the spoiled log; each at the largest swing."""
    t, y_Q, z_Q, y_P, z_P = (np.array(v) for v in (log.t, log.y_Q, log.z_Q, log.y_P, log.z_P))
    i = int(np.argmax(np.abs(log.y_e)))
    occluded_y, occluded_z = y_P.copy(), z_P.copy()
    occluded_y[i - 5 : i + 5] = occluded_z[i - 5 : i + 5] = np.nan
    keep = np.ones(t.size, bool)
    keep[i - 15 : i + 15] = False
    spiked = y_P.copy()
    spiked[i] += 0.05
    quad_spiked = y_Q.copy()
    quad_spiked[i] += 0.05
    return {
        "10 occluded load frames": ((t, y_Q, z_Q, occluded_y, occluded_z), {}),
        "0.3 s of dropped frames": ((t[keep], y_Q[keep], z_Q[keep], y_P[keep], z_P[keep]), {}),
        "time in ms (--time-unit ms)": ((t * 1e3, y_Q, z_Q, y_P, z_P), {"time_unit": "ms"}),
        "lengths in mm (--length-unit mm)": (
            (t, *(1e3 * v for v in (y_Q, z_Q, y_P, z_P))),
            {"length_unit": "mm"},
        ),
        "5 cm spike of the load marker": ((t, y_Q, z_Q, spiked, z_P), {}),
        "5 cm spike of the quad marker": ((t, quad_spiked, z_Q, y_P, z_P), {}),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--f-max", type=float, default=0.7)
    args = parser.parse_args()
    log = fly_identification(load_scenario("hummingbird")).flight_log()
    clean = identify(log, f_max=args.f_max)
    print(f"clean: K = {clean.K:.6g}, ω_n = {clean.wn:.6g} rad/s, ζ = {clean.zeta:.5g}")
    print(f"{'case':36s} {'ΔK':>9s} {'Δω_n':>9s} {'Δζ':>9s}   kept as is (no repair): ΔK")
    for name, (columns, options) in cases(log).items():
        estimate = identify(FlightLog.from_arrays(*columns, **options), f_max=args.f_max)
        d = [
            e / c - 1
            for e, c in zip(
                (estimate.K, estimate.wn, estimate.zeta), (clean.K, clean.wn, clean.zeta)
            )
        ]
        raw = ""
        if "spike" in name:  # the spike kept, bypassing the pipeline
            raw = f"{identify(FlightLog(*columns), f_max=args.f_max).K / clean.K - 1:+.4%}"
        print(f"{name:36s} {d[0]:+9.4%} {d[1]:+9.4%} {d[2]:+9.4%}   {raw}")
        for warning in estimate.warnings:
            print(f"    warning: {warning}")


if __name__ == "__main__":
    main()
