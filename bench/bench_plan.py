"""Speed of the swing-up planner (medians of repeated runs, solve time apart from build time).

    python bench/bench_plan.py [--repeat N]

Goals (issue 4): default path ≤ 4 ms per fixed-t_F paper case, the nine Fig 7 cases ≤ 0.1 s in
all, free t_F ≤ 50 ms, the pendulum model ≤ 0.5 s; SNOPT and IPOPT on the same transcription
for comparison.
"""

import argparse
import statistics
import time

from quadload_drake.loes import PAPER_LOES
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec, paper_cases


def timed(repeat, **kwargs):
    """Medians over ``repeat`` plans: (solve s, build s, wall s without verification, plan)."""
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        plan = plan_swing(PAPER_LOES, verify=False, **kwargs)
        runs.append((plan.solve_time_s, plan.build_time_s, time.perf_counter() - start))
    return [statistics.median(r[i] for r in runs) for i in range(3)] + [plan]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    n = parser.parse_args().repeat
    print(f"{'case':>14} {'solver':>9} {'solve ms':>9} {'build ms':>9} {'wall ms':>8} "
          f"{'cost':>10} {'cuts':>4}")
    totals = {"solve": 0.0, "wall": 0.0}
    default = {}
    for (y0, tf), spec in paper_cases():
        solve, build, wall, plan = timed(n, spec=spec)
        default[(y0, tf)] = solve
        totals["solve"] += solve
        totals["wall"] += wall
        print(f"{f'({y0:g} m, {tf:g} s)':>14} {plan.solver:>9} {solve * 1e3:9.2f} "
              f"{build * 1e3:9.2f} {wall * 1e3:8.2f} {plan.cost:10.6f} {plan.cuts:4d}")
    print(f"nine Fig 7 cases: solve {totals['solve'] * 1e3:.1f} ms, wall {totals['wall'] * 1e3:.1f} ms "
          f"(goal <= 100 ms); median case solve "
          f"{statistics.median(default.values()) * 1e3:.2f} ms (goal <= 4 ms)")

    for solver in ("snopt", "ipopt"):
        spec = SwingSpec()
        solve, build, wall, plan = timed(max(3, n // 3), spec=spec, solver=solver)
        ratio = solve / default[(0.0, 5.0)]
        print(f"{'(0 m, 5 s)':>14} {plan.solver:>9} {solve * 1e3:9.2f} {build * 1e3:9.2f} "
              f"{wall * 1e3:8.2f} {plan.cost:10.6f} {plan.cuts:4d}  x{ratio:.0f} the default solve")

    free = SwingSpec().with_tf(3.0, 7.0)
    free.time_cost = 0.5
    solve, build, wall, plan = timed(n, spec=free)
    print(f"free t_F in [3, 7] s, time cost 0.5: t_F = {plan.tf:.3f} s, objective "
          f"{plan.objective:.6f}, {len(plan.tf_sweep)} QPs: solve {solve * 1e3:.1f} ms, "
          f"wall {wall * 1e3:.1f} ms (goal <= 50 ms)")

    solve, build, wall, plan = timed(max(3, n // 3), spec=SwingSpec(), model="pendulum")
    print(f"pendulum model (0 m, 5 s), {plan.solver} warm-started from the LOES plan: solve "
          f"{solve * 1e3:.0f} ms, wall {wall * 1e3:.0f} ms (goal <= 500 ms), cost "
          f"{plan.cost:.6f}")


if __name__ == "__main__":
    main()
