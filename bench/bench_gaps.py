"""The narrow window: the default tracker's pass rate against the gap's height.

    python bench/bench_gaps.py --trials 100 --jobs 2 --out DIR [--gaps 1.0,0.9,0.8,0.7,0.6]
                               [--world W.yaml]

For each gap height (the 1.0 m cable, the lower edge 0.9 m up) a sweep of ``--trials`` honest
trials (the truth perturbed, the lab as it measures: quadload_drake.sweep.runner) of the default
tracker,
written to DIR/gap<h, 2 decimals>.json (``--world``: on that world instead of the default, e.g.
a mission that allows a slack phase); a gap whose file is already there is read, not rerun (the same
seeds
give the same records). Prints, per gap, the passes (>= 2 cm) with the 95 % Wilson interval, the
refusals before take-off, the flights that touched the wall, the least clearance of the flown
ones, the rehearsal's error (rehearsed minus flown least clearance) and the stage-III dives
chosen; draws DIR/pass_rate_vs_gap.png. A gap's trials show the sweep's progress bar on a terminal.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import json_text, write_text_atomically
from quadload_drake.common.progress import TrialBar
from quadload_drake.sweep.runner import sweep
from quadload_drake.world import load_world, replace_field

GAPS = (1.0, 0.9, 0.8, 0.7, 0.6)


def run_gap(base, height, trials, jobs, seed, out):
    path = out / f"gap{height:.2f}.json"
    if path.exists():
        return json.loads(path.read_text())
    world = replace_field(base, "window.gap_height", height)
    tracker = world.mission.tracker
    bar = TrialBar(trials, (tracker,))  # (on stderr, when it is a terminal)
    try:
        result = sweep(
            world,
            trials,
            seed=seed,
            jobs=jobs,
            trackers=(tracker,),
            progress=lambda i, record: bar.update(record),
        )
    finally:
        bar.close()
    write_text_atomically(path, json_text(result))
    return result


def row(height, result):
    ((tracker, s),) = result["trackers"].items()
    records = [r for r in result["records"] if "error" not in r]
    flown = [r for r in records if r["trackers"][tracker]["least_clearance_m"] is not None]
    least = np.array([r["trackers"][tracker]["least_clearance_m"] for r in flown])
    errors = np.array(
        [
            r["rehearsed_clearance_m"] - r["trackers"][tracker]["least_clearance_m"]
            for r in flown
            if r.get("rehearsed_clearance_m") is not None
        ]
    )
    dives = [r.get("dive_m", 0.0) for r in flown]
    return {
        "gap_m": height,
        "trials": s["trials"],
        "passed": s["passed"],
        "ci": s["pass_rate_95ci"],
        "refused": s["refused"],
        "touched": s["touched_wall"],
        "errors": len(result["records"]) - len(records),
        "flown": len(flown),
        "least_cm": np.percentile(least, [0, 5, 50]) * 100 if least.size else None,
        "rehearsal_error_cm": (np.percentile(errors, [50, 95, 100]) * 100 if errors.size else None),
        "dives": {d: dives.count(d) for d in sorted(set(dives))},
    }


def figure(rows, path):
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    h = np.array([r["gap_m"] for r in rows])
    rate = np.array([r["passed"] / r["trials"] for r in rows])
    low, high = np.array([r["ci"] for r in rows]).T
    refused = np.array([r["refused"] / r["trials"] for r in rows])
    touched = np.array([r["touched"] / r["trials"] for r in rows])
    ax.errorbar(
        h,
        rate * 100,
        yerr=[(rate - low) * 100, (high - rate) * 100],
        fmt="o-",
        capsize=4,
        label="passed (>= 2 cm), 95 % Wilson interval",
    )
    ax.plot(h, refused * 100, "s--", label="refused before take-off")
    ax.plot(h, touched * 100, "x:", color="red", label="touched the wall")
    ax.axhline(95, color="grey", lw=0.8)
    ax.set_xlabel("gap height (m); cable 1.0 m, hanging system 1.13 m")
    ax.set_ylabel("% of trials")
    ax.set_ylim(-3, 103)
    ax.invert_xaxis()
    counts = {r["trials"] for r in rows}
    ax.set_title(
        "default tracker; honest trials per gap: "
        + (
            f"{counts.pop()}"
            if len(counts) == 1
            else ", ".join(f"{r['trials']} at {r['gap_m']:g} m" for r in rows)
        ),
        fontsize=9,
    )
    ax.legend(loc="center left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gaps", default=",".join(f"{g:g}" for g in GAPS))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--world", help="a world YAML to sweep (default: the hummingbird world)")
    args = parser.parse_args()
    try:
        base = load_world(args.world)
    except InputError as error:
        parser.error(str(error))  # (one line, exit 2)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [
        row(g, run_gap(base, g, args.trials, args.jobs, args.seed, args.out))
        for g in (float(v) for v in args.gaps.split(","))
    ]
    print(
        f"{'gap m':>6} {'passed':>8} {'95% CI':>10} {'refused':>7} {'touched':>7} {'flown':>5} "
        f"{'least cm min/q05/med':>21} {'rehearsal err cm med/q95/max':>29}  dives"
    )
    for r in rows:
        least = "-" if r["least_cm"] is None else "/".join(f"{v:.1f}" for v in r["least_cm"])
        err = (
            "-"
            if r["rehearsal_error_cm"] is None
            else "/".join(f"{v:.1f}" for v in r["rehearsal_error_cm"])
        )
        print(
            f"{r['gap_m']:>6.2f} {r['passed']:>3}/{r['trials']:<4} "
            f"{r['ci'][0] * 100:4.0f}-{r['ci'][1] * 100:3.0f} % "
            f"{r['refused']:>7} {r['touched']:>7} {r['flown']:>5} {least:>21} {err:>29}  "
            + ", ".join(f"{d:g} m x{n}" for d, n in r["dives"].items())
        )
    figure(rows, args.out / "pass_rate_vs_gap.png")
    print(f"figure: {args.out / 'pass_rate_vs_gap.png'}")


if __name__ == "__main__":
    main()
