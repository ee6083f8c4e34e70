"""``quadload-drake sweep``: Monte Carlo robustness of the mission, the trackers side by side."""

from pathlib import Path

from quadload_drake.errors import InputError
from quadload_drake.outputs import check_file, json_text, write_text_atomically
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "run", "summary_table"]


def add_arguments(parser):
    parser.add_argument("--trials", type=int, required=True, help="number of perturbed trials")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed; trial seeds derive from it (default 0)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--world", default="hummingbird", help="base world YAML file (default: hummingbird)")
    parser.add_argument("--trackers", help="comma-separated trackers to fly in each trial "
                        "(default: all of paper, feedforward, tvlqr, replan)")
    parser.add_argument("--json", type=Path, required=True, help="where to write summary and records")


def summary_table(result):
    """The per-tracker summary as lines of text (least clearance over the crossings, in cm)."""
    keys = ("min", "q05", "q25", "median", "q95")
    lines = [f"{result['trials']} trials, seed {result['seed']}, {result['jobs']} jobs, "
             f"{result['wall_time_s']:.0f} s wall; pass = no contact, not aborted, every clearance "
             f">= {result['pass_clearance_m'] * 100:g} cm, at rest in the room beyond, swing settled",
             f"{'tracker':<12} {'passed':>9} {'95% CI':>9} {'refused':>7} {'aborted':>7} {'touched':>7} "
             f"{'crossed':>7} " + " ".join(f"{k:>6}" for k in keys) + "  (least clearance, cm)"]
    for name, s in result["trackers"].items():
        c = s["least_clearance_m"]
        low, high = s["pass_rate_95ci"]
        quantiles = " ".join(f"{c[k] * 100:6.1f}" if c["crossings"] else f"{'-':>6}" for k in keys)
        lines.append(f"{name:<12} {s['passed']:>4}/{s['trials']:<4} {low * 100:3.0f}-{high * 100:3.0f} % "
                     f"{s['refused']:>7} {s['aborted']:>7} {s['touched_wall']:>7} {c['crossings']:>7} {quantiles}")
    lines.append("pass rate by total delay (link + capture latency): " + "; ".join(
        f"{name} " + ", ".join(f"{b['passed']}/{b['trials']} in {b['delay_s'][0] * 1e3:.0f}-"
                               f"{b['delay_s'][1] * 1e3:.0f} ms" for b in s["by_total_delay"])
        for name, s in result["trackers"].items()))
    for name, s in result["trackers"].items():
        if s["causes"]:
            lines.append(f"{name} failures: " + "; ".join(f"{k} x{v}" for k, v in s["causes"].items()))
    return lines


def run(args):
    if args.trials < 1:
        raise InputError(f"--trials must be at least 1, got {args.trials}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    if args.seed < 0:
        raise InputError(f"--seed must be non-negative, got {args.seed}")
    from quadload_drake.window_flight import TRACKERS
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
