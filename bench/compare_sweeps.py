"""Two sweep folders of the same trials, record by record: the discrete outcomes that must be
equal and the largest change of every number.

    python bench/compare_sweeps.py BEFORE_DIR AFTER_DIR

Each folder is a ``sweep --out`` folder (its ``records.jsonl``). Prints each differing discrete
field (x_F, dive, slack, refusal, per tracker passed/refused/aborted/cause/contacts) and, per
numeric field, the largest absolute difference over all trials; exits 1 when a discrete field
differs, 0 otherwise.
"""

import json
import math
import sys
from pathlib import Path

DISCRETE = ("xf", "dive_m", "slack", "refusal")
TRACKER_DISCRETE = ("passed", "refused", "aborted", "cause", "contacts")


def records(folder):
    lines = (Path(folder) / "records.jsonl").read_text().splitlines()
    return {r["seed"]: r for r in map(json.loads, lines)}


def numbers(value, path=""):
    """(path, number) of every finite number in a JSON value."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, (int, float)):
        if math.isfinite(value):
            yield path, float(value)
        return
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for key, item in items:
        yield from numbers(item, f"{path}.{key}" if path else str(key))


def main(before, after):
    a, b = records(before), records(after)
    if a.keys() != b.keys():
        print(f"different trials: {sorted(a.keys() ^ b.keys())}")
        return 1
    discrete = []
    for seed in sorted(a):
        ra, rb = a[seed], b[seed]
        discrete += [(seed, k, ra[k], rb[k]) for k in DISCRETE if ra[k] != rb[k]]
        for tracker in ra["trackers"]:
            ta, tb = ra["trackers"][tracker], rb["trackers"][tracker]
            discrete += [
                (seed, f"{tracker}.{k}", ta[k], tb[k]) for k in TRACKER_DISCRETE if ta[k] != tb[k]
            ]
    largest = {}
    for seed in a:
        nb = dict(numbers(b[seed]))
        for path, x in numbers(a[seed]):
            if path.startswith("draws") or path == "seed" or path not in nb:
                continue
            key = path.split(".", 1)[-1] if path.startswith("trackers.") else path
            largest[key] = max(largest.get(key, 0.0), abs(nb[path] - x))
    print(f"{len(a)} trials; discrete fields that differ: {len(discrete)}")
    for row in discrete:
        print("  seed {}: {} {!r} -> {!r}".format(*row))
    for key, value in sorted(largest.items(), key=lambda kv: -kv[1]):
        print(f"  {key:45s} {value:.3g}")
    return 1 if discrete else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(*sys.argv[1:]))
