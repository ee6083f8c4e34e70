"""Monte Carlo robustness of the mission: pass rate per tracker over perturbed worlds.

    python bench/bench_sweep.py --trials 100 --jobs 2 [--seed S] [--json OUT]

Each trial perturbs the default world (quadload_drake.sweep.runner.PERTURBATIONS), identifies it,
plans
on what it identified and flies every tracker. Prints the pass rate at >= 2 cm per tracker with
its 95 % interval, least-clearance quantiles, failure causes, wall time, and which perturbation
the least clearance follows (Spearman rank correlation over the crossings). The truth is
perturbed; the lab measures cable, masses and window with instrument errors and believes the
nominal delays and noise. Goal: >= 99 % for the default tracker, >= 95 % in every delay bin up to
50 ms, no contact by a flight that was neither refused nor aborted.
"""

import argparse
import time

from quadload_drake.common.outputs import json_text, write_text_atomically
from quadload_drake.sweep.report import summary_table
from quadload_drake.sweep.runner import (
    DRAW_LABELS,
    PERTURBATIONS,
    cause_category,
    rank_correlations,
    sweep,
)
from quadload_drake.world import TRACKERS, World


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the summary and records here")
    parser.add_argument(
        "--link-delay",
        help="LO,HI: draw the true link delay (s) from this range "
        "instead (a stress beyond the stated 0-40 ms; the lab still believes 20 ms)",
    )
    args = parser.parse_args()
    perturbations = dict(PERTURBATIONS)
    if args.link_delay:
        low, high = (float(v) for v in args.link_delay.split(","))
        perturbations["command_link.delay_s"] = ("absolute", low, high)
    world = World()
    print(
        f"sweep: {args.trials} trials, {args.jobs} jobs, seed {args.seed}, default tracker "
        f"'{world.mission.tracker}'",
        flush=True,
    )
    start = time.perf_counter()

    def progress(i, record):
        if "error" in record:
            print(f"  {i:3d} seed {record['seed']:>10}: error {record['error']}", flush=True)
            return
        verdicts = "  ".join(
            f"{t} {'ok  ' if o['passed'] else 'FAIL'} "
            + (
                f"{'-':>6}"
                if o["least_clearance_m"] is None
                else f"{o['least_clearance_m'] * 100:6.1f}"
            )
            + ("" if o["passed"] else f" [{cause_category(o['cause'])}]")
            for t, o in record["trackers"].items()
        )
        print(f"  {i:3d} {time.perf_counter() - start:6.0f} s  {verdicts}", flush=True)

    result = sweep(
        world,
        args.trials,
        seed=args.seed,
        jobs=args.jobs,
        progress=progress,
        perturbations=perturbations,
    )
    print()
    for line in summary_table(result):
        print(line)
    print(
        f"wall time {result['wall_time_s']:.0f} s = {result['wall_time_s'] / args.trials:.1f} s "
        f"per trial "
        f"with {args.jobs} jobs"
    )
    print("Spearman rho of the least clearance with each draw (crossings only):")
    print(f"  {'tracker':<12}" + "".join(f"{label:>9}" for label in DRAW_LABELS.values()))
    for tracker in TRACKERS:
        rho = rank_correlations(result["records"], tracker)
        if rho:
            print(
                f"  {tracker:<12}"
                + "".join(f"{rho.get(k, float('nan')):9.2f}" for k in DRAW_LABELS)
            )
    if args.json:
        write_text_atomically(args.json, json_text(result))
        print(f"records: {args.json}")


if __name__ == "__main__":
    main()
