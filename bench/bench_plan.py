"""Speed of the swing-up planner (medians of repeated runs).

    python bench/bench_plan.py [--repeat N] [--cpu]

LOES (Eq 9): the wall time from spec to verified plan (the build, the convex QP and its cuts,
the trajectories, the exact simulation of the plan), the transcription built once per knot
count and its numbers updated (the first plan of a knot count pays the DirectCollocation build,
printed apart); the nine Fig 7 cases, the Fig 7 set in all, a free t_F. Pendulum (Eq 7): one
plan at fixed t_F by sequential convex programming (the default), and by SNOPT and IPOPT on the
same transcription, on the nine cases.
Goals: a LOES plan ≤ 2 ms median over the nine cases; a pendulum plan ≤ 20 ms median.
``--cpu``: process CPU time instead of wall time (what a loaded machine distorts least).
"""

import argparse
import statistics
import time

try:  # (the folders of today; a tree before them kept the LOES at the top)
    from quadload_drake.identification.loes import PAPER_LOES
except ImportError:
    from quadload_drake.loes import PAPER_LOES
from quadload_drake.planning import collocation, transcription
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec, paper_cases

CLOCK = [time.perf_counter]  # (time.process_time with --cpu)


def timed(repeat, **kwargs):
    """(median wall s, median solve s, the last plan) of ``repeat`` plans on the paper's LOES."""
    walls, solves = [], []
    for _ in range(repeat):
        start = CLOCK[0]()
        plan = plan_swing(PAPER_LOES, **kwargs)
        walls.append(CLOCK[0]() - start)
        solves.append(plan.solve_time_s)
    return statistics.median(walls), statistics.median(solves), plan


def cold_build(spec):
    """Wall time of the first plan of a knot count (the transcription built), s."""
    transcription._TRANSCRIPTIONS.clear()
    start = CLOCK[0]()
    plan_swing(PAPER_LOES, spec)
    return CLOCK[0]() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    parser.add_argument("--cpu", action="store_true", help="process CPU time, not wall time")
    args = parser.parse_args()
    n = args.repeat
    if args.cpu:
        CLOCK[0] = time.process_time
    print("LOES, spec to verified plan (Clarabel):")
    clock = "cpu ms" if args.cpu else "wall ms"
    print(
        f"{'case':>14} {'knots':>5} {'cuts':>4} {clock:>8} {'solve ms':>9} {'cold ms':>8} "
        f"{'cost':>10}"
    )
    walls, total = [], 0.0
    for (y0, tf), spec in paper_cases():
        cold = cold_build(spec)
        wall, solve, plan = timed(n, spec=spec)
        walls.append(wall)
        total += wall
        print(
            f"{f'({y0:g} m, {tf:g} s)':>14} {plan.knots:5d} {plan.cuts:4d} {wall * 1e3:8.2f} "
            f"{solve * 1e3:9.2f} {cold * 1e3:8.2f} {plan.cost:10.6f}"
        )
    print(
        f"median case {statistics.median(walls) * 1e3:.2f} ms (goal <= 2 ms); the nine cases "
        f"{total * 1e3:.1f} ms in all"
    )
    saturated = SwingSpec().with_y0(1.0).with_tf(2.0)
    wall, solve, plan = timed(max(3, n // 3), spec=saturated)
    print(
        f"(1 m, 2 s), the input saturated: {plan.knots} knots after refinement, wall "
        f"{wall * 1e3:.1f} ms, cost {plan.cost:.6f}"
    )
    free = SwingSpec().with_tf(3.0, 7.0)
    free.time_cost = 0.5
    wall, solve, plan = timed(n, spec=free)
    print(
        f"free t_F in [3, 7] s, time cost 0.5: t_F = {plan.tf:.3f} s, {len(plan.tf_sweep)} "
        f"QPs: wall {wall * 1e3:.1f} ms"
    )

    print("\npendulum (Eq 7), fixed t_F, no verification:")
    # None: the default SCP (its QPs condensed, Clarabel where they do not settle); then the NLPs
    solvers = [None] + [s for s in ("snopt", "ipopt") if s in collocation.available_solvers()]
    print(
        f"{'case':>14} "
        + " ".join(f"{(s or 'SCP') + ' ms':>11}" for s in solvers)
        + f" {'SCP QPs':>7} {'cost rel. to snopt':>18}"
    )
    medians = {s: [] for s in solvers}
    for (y0, tf), spec in paper_cases():
        row, plans = [], {}
        for solver in solvers:
            wall, _, plans[solver] = timed(
                n if solver is None else max(3, n // 7),
                spec=spec,
                model="pendulum",
                solver=solver,
                verify=False,
            )
            medians[solver].append(wall)
            row.append(f"{wall * 1e3:11.1f}")
        scp = plans[None]
        rel = (
            f"{(scp.cost - plans['snopt'].cost) / plans['snopt'].cost:+18.1e}"
            if "snopt" in plans
            else f"{'-':>18}"
        )
        print(f"{f'({y0:g} m, {tf:g} s)':>14} " + " ".join(row) + f" {scp.iterations:7d} {rel}")
    print(
        "median case: "
        + ", ".join(f"{s or 'SCP'} {statistics.median(v) * 1e3:.1f} ms" for s, v in medians.items())
        + " (goal: SCP <= 20 ms)"
    )


if __name__ == "__main__":
    main()
