"""The flight loop before and after, side by side: process CPU of the window flight per tracker,
the identification flight and the replan tracker's re-solve, and (``--check``) the same flights.

    python bench/bench_speed.py [--base 36a2b13] [--rounds 5] [--check]

The code before is a git worktree of ``--base`` made in a temporary folder; each round runs one
worker process per tree, in alternating order (interleaved: both see the same load). A worker
plans the default world's mission once on a fixed LOES (untimed), then times, in process CPU
(``time.process_time``): each tracker's window flight (``mission.fly_pass``: build, simulation
and judging, the clearance included), the identification flight (``fly_identification``) and
every re-solve of the replan flight (``SwingReplanner.solve``). Printed: the medians over the
rounds and each ratio before/after.

``--check`` runs the default world's mission (``run_mission``, every tracker) once per tree and
compares what the Rules of issue 26 name: the identified LOES, x_F, altitude, dive, slack, and
per tracker the positions over the flight, the least clearances and their times, the stages
tick for tick, aborts, contacts and passes.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
REPO = HERE.parent.parent
TRACKERS = ("paper", "feedforward", "tvlqr", "replan")
LOES = (-0.976, 3.11, 0.0056)  # the default world's identified LOES (K, ω_n, ζ), rounded


def _speed_worker():
    from quadload_drake.identification_flight import fly_identification

    try:  # (the folders of today; a tree before them kept the LOES at the top)
        from quadload_drake.identification.loes import Loes
    except ImportError:
        from quadload_drake.loes import Loes
    from quadload_drake.mission import fly_pass, plan_mission
    from quadload_drake.planning.replan import SwingReplanner
    from quadload_drake.world import World, as_scenario

    scenario = as_scenario(World())
    loes = Loes(*LOES)
    mission_plan = plan_mission(scenario.lab, loes)
    out = {}
    solve, solves = SwingReplanner.solve, []

    def timed_solve(self, k, xi):
        start = time.process_time()
        result = solve(self, k, xi)
        solves.append(time.process_time() - start)
        return result

    for tracker in TRACKERS:
        SwingReplanner.solve = timed_solve if tracker == "replan" else solve
        start = time.process_time()
        fly_pass(scenario, loes, mission_plan, tracker=tracker)
        out[f"window {tracker}"] = time.process_time() - start
    SwingReplanner.solve = solve
    out["re-solve (median)"] = statistics.median(solves)
    start = time.process_time()
    fly_identification(scenario)
    out["identification"] = time.process_time() - start
    return out


def _flight_facts(record, outcome):
    import numpy as np

    return {
        "t": record.t.tolist(),
        "state": record.state.tolist(),
        "stage": np.asarray(record.stage).tolist(),
        "least": record.clearance["min_clearance_m"],
        "least_t": record.clearance["min_clearance_time_s"],
        "by_edge": record.clearance["min_clearance_by_edge_m"],
        "contacts": [[c["t"], c["body"], c["edge"]] for c in record.clearance["contacts"]],
        "passed": outcome.passed,
        "aborted": outcome.aborted,
        "cause": outcome.cause,
        "cable_events": [e.to for e in outcome.cable_events],
    }


def _check_worker():
    try:  # (the folders of today; a tree before them kept the LOES at the top)
        from quadload_drake.identification.loes import Loes
    except ImportError:
        from quadload_drake.loes import Loes
    from quadload_drake.mission import evaluate_flight, plan_mission, run_mission
    from quadload_drake.window_flight import PASS_TIME_S, fly_window
    from quadload_drake.world import World, as_scenario

    result = run_mission(World(), trackers=TRACKERS)
    plan = result.mission_plan
    e = result.estimate
    out = {
        "loes": [e.K, e.wn, e.zeta],
        "online": result.identification.online_estimate.tolist(),
        "id_state": result.identification.state.tolist(),
        "choice": {
            "xf": list(plan.spec.xf),
            "z_cruise": plan.z_cruise,
            "dive": plan.dive_m,
            "slack": plan.slack,
        },
        "pass_until": World().mission.start + plan.plan.tf + PASS_TIME_S,
        "mission": {
            tracker: _flight_facts(record, result.outcomes[tracker])
            for tracker, record in result.flights.items()
        },
    }
    # The flight loop alone: the same plan at the same altitude in both trees.
    scenario, loes = as_scenario(World()), Loes(*LOES)
    chosen = plan_mission(scenario.lab, loes)
    z = round(chosen.z_cruise, 3)
    out["fixed"] = {}
    for tracker in TRACKERS:
        record = fly_window(
            scenario,
            chosen.plan,
            loes,
            z_cruise=z,
            tracker=tracker,
            replanner=chosen.replanner,
            dive=chosen.dive_m,
            slack=chosen.slack,
        )
        out["fixed"][tracker] = _flight_facts(
            record, evaluate_flight(scenario.truth, record, chosen.plan)
        )
    return out


def _run(tree, task):
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(
        [sys.executable, str(HERE), "--worker", task],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode:
        sys.exit(f"worker {task} in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.splitlines()[-1])


def _base_tree(commit, folder):
    tree = Path(folder) / "base"
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), commit],
        check=True,
        capture_output=True,
    )
    return tree


def _speed(base, rounds):
    runs = {"before": [], "after": []}
    for i in range(rounds):
        order = (("before", base), ("after", REPO))
        for name, tree in order if i % 2 == 0 else order[::-1]:
            runs[name].append(_run(tree, "speed"))
            print(
                f"round {i + 1}/{rounds} {name}: "
                + ", ".join(
                    f"{k} {v * (1e3 if 'solve' in k else 1):.3g}" for k, v in runs[name][-1].items()
                ),
                file=sys.stderr,
                flush=True,
            )
    print(
        f"process CPU, median of {rounds} interleaved rounds (re-solve in ms, flights in s); "
        "ratio: of the medians, and the median of each round's own ratio"
    )
    print(f"{'':>22} {'before':>9} {'after':>9} {'ratio':>7} {'rounds':>7}")
    for key in runs["before"][0]:
        scale = 1e3 if "solve" in key else 1.0
        a = statistics.median(r[key] for r in runs["before"]) * scale
        b = statistics.median(r[key] for r in runs["after"]) * scale
        paired = statistics.median(x[key] / y[key] for x, y in zip(runs["before"], runs["after"]))
        print(f"{key:>22} {a:9.3f} {b:9.3f} {a / b:6.2f}x {paired:6.2f}x")


def _compare(name, fa, fb, until):
    """Print and judge one flight against the other (the Rules of issue 26)."""
    import numpy as np

    from quadload_drake.systems.clearance import _WATCH
    from quadload_drake.systems.plant import load_position

    def positions(f):
        x = np.array(f["state"])
        return np.column_stack([x[:, :2], np.column_stack(load_position(x))])

    t = np.array(fa["t"])
    moved = np.abs(positions(fa) - positions(fb)).max(axis=1)
    least = max(abs(fa["least"][k] - fb["least"][k]) for k in fa["least"])
    edges = max(
        abs(fa["by_edge"][k] - fb["by_edge"][k])
        for k in fa["by_edge"]
        if np.isfinite(fa["by_edge"][k])
    )
    near = [k for k in fa["least"] if fa["least"][k] < _WATCH]  # (the monitor isolates there)
    times = max((abs(fa["least_t"][k] - fb["least_t"][k]) for k in near), default=0.0)
    discrete = all(fa[k] == fb[k] for k in ("stage", "passed", "aborted", "cause", "cable_events"))
    contacts = [c[1:] for c in fa["contacts"]] == [c[1:] for c in fb["contacts"]]
    bit = fa["state"] == fb["state"]
    print(
        f"{name:>22}: positions {moved[t <= until].max():.2e} m to the pass, "
        f"{moved.max():.2e} m in all; least clearances {least:.2e} m, by edge {edges:.2e} m, "
        f"their times {times:.2e} s (within {_WATCH} m); stages, cable, pass, abort, cause "
        f"{'same' if discrete else 'DIFFER'}; contacts {'same' if contacts else 'DIFFER'}; "
        f"bit-identical {bit}; passed {fb['passed']}"
    )
    return moved.max() <= 1e-6 and least <= 1e-6 and discrete and contacts


def _check(base):
    import numpy as np

    a, b = _run(base, "check"), _run(REPO, "check")
    rel = max(abs(x - y) / abs(x) for x, y in zip(a["loes"], b["loes"]))
    online = max(abs(x - y) / abs(x) for x, y in zip(a["online"], b["online"]))
    moved = np.max(np.abs(np.array(a["id_state"]) - np.array(b["id_state"])))
    print(
        f"identification flight: states {moved:.2e}, online (K, wn, zeta) relative {online:.2e}"
        f", identified LOES relative {rel:.2e}"
    )
    ca, cb = a["choice"], b["choice"]
    same = ca["xf"] == cb["xf"] and ca["dive"] == cb["dive"] and ca["slack"] == cb["slack"]
    dz = abs(ca["z_cruise"] - cb["z_cruise"])
    print(
        f"mission's choice: x_F, dive, slack {'same' if same else 'DIFFER'}; the balanced "
        f"altitude moved {dz:.2e} m"
    )
    ok = same and dz <= 1e-6 and rel <= 1e-6 and online <= 1e-6
    for kind in ("mission", "fixed"):
        print(
            {
                "mission": "the mission's flights (identify, plan, fly):",
                "fixed": "the flight loop alone (one plan, one altitude, in both):",
            }[kind]
        )
        for tracker in a[kind]:
            ok &= _compare(f"{kind} {tracker}", a[kind][tracker], b[kind][tracker], a["pass_until"])
    print("the same flights within 1e-6 m" if ok else "NOT within the Rules' 1e-6 m everywhere")
    return ok


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="36a2b13", help="the commit before (default 36a2b13)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--check", action="store_true", help="compare the flights, not the time")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(_speed_worker() if args.worker == "speed" else _check_worker()))
        return
    folder = tempfile.mkdtemp(prefix="bench_speed_")
    try:
        base = _base_tree(args.base, folder)
        if args.check:
            sys.exit(0 if _check(base) else 1)
        _speed(base, args.rounds)
    finally:
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "remove", "--force", str(Path(folder) / "base")],
            check=False,
            capture_output=True,
        )
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
