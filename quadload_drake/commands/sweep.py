"""``quadload-drake sweep``: Monte Carlo robustness of the mission, the trackers side by side."""

from pathlib import Path

from quadload_drake.errors import InputError
from quadload_drake.outputs import check_file, json_text, write_text_atomically
from quadload_drake.sweep_report import summary_table
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    parser.add_argument("--trials", type=int, required=True, help="number of perturbed trials")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed; trial seeds derive from it (default 0)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--world", default="hummingbird", help="base world YAML file (default: hummingbird)")
    parser.add_argument("--trackers", help="comma-separated trackers to fly in each trial "
                        "(default: all of paper, feedforward, tvlqr, replan)")
    parser.add_argument("--json", type=Path, required=True, help="where to write summary and records")


def run(args):
    if args.trials < 1:
        raise InputError(f"--trials must be at least 1, got {args.trials}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    if args.seed < 0:
        raise InputError(f"--seed must be non-negative, got {args.seed}")
    from quadload_drake.world import TRACKERS
    trackers = TRACKERS if args.trackers is None else tuple(dict.fromkeys(args.trackers.split(",")))
    unknown = [repr(name) for name in trackers if name not in TRACKERS]
    if unknown:
        raise InputError(f"--trackers: unknown tracker {', '.join(unknown)} "
                         f"(choose from {', '.join(TRACKERS)})")
    check_file(args.json, "--json")
    scenario = load_scenario(args.world)
    if scenario.lab != scenario.truth:
        raise InputError(f"sweep: the world file {args.world} has a 'lab:' mapping; a sweep draws the "
                         "lab's beliefs itself (measurement errors about the base world)")
    world = scenario.truth
    from quadload_drake.sweep import cause_category, sweep
    print(f"sweep: {args.trials} trials of world {args.world}, seed {args.seed}, {args.jobs} jobs, "
          f"trackers {', '.join(trackers)} ...", flush=True)

    def progress(i, record):
        if "error" in record:
            verdicts = f"error: {record['error']}"
        else:
            verdicts = ", ".join(f"{name} {'pass' if o['passed'] else 'FAIL'} "
                                 + ("" if o["least_clearance_m"] is None else f"{o['least_clearance_m'] * 100:.1f} cm")
                                 + ("" if o["passed"] else f" ({cause_category(o['cause'])})")
                                 for name, o in record["trackers"].items())
        print(f"  trial {i}/{args.trials} (seed {record['seed']}): {verdicts}", flush=True)

    result = sweep(world, args.trials, seed=args.seed, jobs=args.jobs, trackers=trackers,
                   progress=progress)
    for line in summary_table(result):
        print(line)
    write_text_atomically(args.json, json_text(result))
    print(f"  report: {args.json}")
    return 0
