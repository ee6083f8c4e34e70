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
LOES = (-0.976, 3.11, 0.0056)   # the default world's identified LOES (K, ω_n, ζ), rounded


def _speed_worker():
    from quadload_drake.identification_flight import fly_identification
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
        fly_pass(scenario, loes, mission_plan, tracker)
        out[f"window {tracker}"] = time.process_time() - start
    SwingReplanner.solve = solve
    out["re-solve (median)"] = statistics.median(solves)
    start = time.process_time()
    fly_identification(scenario)
    out["identification"] = time.process_time() - start
    return out


def _check_worker():
    import numpy as np

    from quadload_drake.mission import run_mission
    from quadload_drake.world import World

    result = run_mission(World(), trackers=TRACKERS)
    plan = result.mission_plan
    e = result.estimate
    out = {"loes": [e.K, e.wn, e.zeta],
           "online": result.identification.online_estimate.tolist(),
           "id_state": result.identification.state.tolist(),
           "xf": list(plan.spec.xf), "z_cruise": plan.z_cruise, "dive": plan.dive_m,
           "slack": plan.slack, "flights": {}}
    for tracker, record in result.flights.items():
        o = result.outcomes[tracker]
        out["flights"][tracker] = {
            "state": record.state.tolist(), "stage": np.asarray(record.stage).tolist(),
            "least": record.clearance["min_clearance_m"],
            "least_t": record.clearance["min_clearance_time_s"],
            "by_edge": record.clearance["min_clearance_by_edge_m"],
            "contacts": [[c["t"], c["body"], c["edge"]] for c in record.clearance["contacts"]],
            "passed": o["passed"], "aborted": o["aborted"], "cause": o["cause"],
            "cable_events": o["cable_events"]}
    return out


def _run(tree, task):
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, str(HERE), "--worker", task], cwd=tree, env=env,
                          capture_output=True, text=True, check=False)
    if done.returncode:
        sys.exit(f"worker {task} in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.splitlines()[-1])


def _base_tree(commit, folder):
    tree = Path(folder) / "base"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), commit],
                   check=True, capture_output=True)
    return tree


def _speed(base, rounds):
    runs = {"before": [], "after": []}
    for i in range(rounds):
        order = (("before", base), ("after", REPO))
        for name, tree in (order if i % 2 == 0 else order[::-1]):
            runs[name].append(_run(tree, "speed"))
            print(f"round {i + 1}/{rounds} {name}: " + ", ".join(
                f"{k} {v * (1e3 if 'solve' in k else 1):.3g}" for k, v in runs[name][-1].items()),
                file=sys.stderr, flush=True)
    print(f"process CPU, median of {rounds} interleaved rounds (re-solve in ms, flights in s)")
    print(f"{'':>22} {'before':>9} {'after':>9} {'ratio':>7}")
    for key in runs["before"][0]:
        scale = 1e3 if "solve" in key else 1.0
        a = statistics.median(r[key] for r in runs["before"]) * scale
        b = statistics.median(r[key] for r in runs["after"]) * scale
        print(f"{key:>22} {a:9.3f} {b:9.3f} {a / b:6.2f}x")


def _check(base):
    import numpy as np

    a, b = _run(base, "check"), _run(REPO, "check")
    rel = [abs(x - y) / abs(x) for x, y in zip(a["loes"], b["loes"])]
    print(f"identified LOES  before {a['loes']}\n                 after  {b['loes']}  "
          f"largest relative change {max(rel):.2e}")
    print(f"online estimate  largest relative change "
          f"{max(abs(x - y) / abs(x) for x, y in zip(a['online'], b['online'])):.2e}")
    sa, sb = np.array(a["id_state"]), np.array(b["id_state"])
    print(f"identification flight: states' largest change {np.max(np.abs(sa - sb)):.2e}")
    same = all(a[k] == b[k] for k in ("xf", "dive", "slack")) and a["z_cruise"] == b["z_cruise"]
    print(f"x_F, altitude, dive, slack identical: {same} "
          f"(altitude change {abs(a['z_cruise'] - b['z_cruise']):.2e} m)")
    ok = same and max(rel) <= 1e-6
    for tracker in a["flights"]:
        fa, fb = a["flights"][tracker], b["flights"][tracker]
        xa, xb = np.array(fa["state"]), np.array(fb["state"])
        positions = np.max(np.abs(xa[:, :5] - xb[:, :5]))
        least = max(abs(fa["least"][k] - fb["least"][k]) for k in fa["least"])
        times = max(abs(fa["least_t"][k] - fb["least_t"][k]) for k in fa["least_t"])
        discrete = all(fa[k] == fb[k] for k in ("stage", "passed", "aborted", "cause"))
        contacts = ([c[1:] for c in fa["contacts"]] == [c[1:] for c in fb["contacts"]]
                    and [e["to"] for e in fa["cable_events"]] == [e["to"] for e in fb["cable_events"]])
        bit = bool(np.array_equal(xa, xb))
        print(f"{tracker:>12}: positions {positions:.2e} m, least clearances {least:.2e} m "
              f"(times {times:.2e} s), stages/pass/abort/cause {discrete}, contacts and cable "
              f"events {contacts}, bit-identical states {bit}, passed {fb['passed']}")
        ok &= positions <= 1e-6 and least <= 1e-6 and discrete and contacts
    print("the same flights" if ok else "FLIGHTS DIFFER")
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
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force",
                        str(Path(folder) / "base")], check=False, capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
