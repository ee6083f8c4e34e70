"""Speed of the shrinking-horizon swing-up re-solve (SwingReplanner) over a simulated swing-up.

    python bench/bench_replan.py [--lag 0.05] [--seed 0] [--repeat 3]

Goal: one re-solve ≤ 2 ms median at 50 Hz. The swing-up (pendulum plan of the tests: K = −1,
ω_n = 3.13 rad/s, ζ = 0.01, L = 1 m, x_F = (1.3, 3.0, 0.7, 0), t_F = 5 s, the spec's bounds,
|c| ≤ 8 m/s²) is flown in closed loop on the replanner's own nonlinear model (predict): at every
tick the re-solve starts from the true state plus an estimate error (σ 2 mm, 5 mm/s, 2 mm,
5 mm/s, 0.05 m/s²), its first command is applied, and a process disturbance (σ 1 mm/s on ẏ_Q,
3 mm/s on ẏ_e per tick) is added. A failed re-solve keeps the previous solution's next command.
Times are the wall time of each solve() call (updates, every active-set round, read-back).
"""

import argparse
import statistics
import time

import numpy as np

try:  # (the folders of today; a tree before them kept the LOES at the top)
    from quadload_drake.identification.loes import Loes
except ImportError:
    from quadload_drake.loes import Loes
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.replan import SwingReplanner
from quadload_drake.planning.spec import SwingSpec

LOES = Loes(K=-1.0, wn=3.13, zeta=0.01)
SPEC = SwingSpec(x0=[0, 0, 0, 0], xf=[1.3, 3.0, 0.7, 0.0], tf_min=5, tf_max=5, cable_length=1.0)
ESTIMATE_SIGMA = np.array([0.002, 0.005, 0.002, 0.005, 0.05])
PROCESS_SIGMA = np.array([0.0, 0.001, 0.0, 0.003, 0.0])


def fly(replanner, rng):
    """One closed-loop swing-up: (solve times s, failed ticks, |x(t_F) − x_F| max, rounds)."""
    n = replanner.num_ticks
    x = replanner.nominal_state(0) + rng.normal(0, 1, 5) * ESTIMATE_SIGMA
    applied = np.zeros(n)
    times, failed, rounds = [], [], []
    previous, previous_k = None, None
    for k in range(n):
        result = replanner.solve(k, x + rng.normal(0, 1, 5) * ESTIMATE_SIGMA)
        times.append(result.solve_time_s)
        rounds.append(result.rounds)
        if result.success:
            previous, previous_k = result.commands, k
            applied[k] = result.commands[0]
        else:
            failed.append(k)
            applied[k] = (
                previous[k - previous_k] if previous is not None else replanner.nominal_command(k)
            )
        x = replanner.predict(x, replanner.grid[k], replanner.grid[k + 1], applied)
        x = x + rng.normal(0, 1, 5) * PROCESS_SIGMA
    return times, failed, float(np.max(np.abs(x[:4] - replanner.xf))), rounds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lag", type=float, default=0.05, help="τ_a, s")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="swing-ups per solver")
    args = parser.parse_args()
    plans = {
        "pendulum": plan_swing(LOES, SPEC, model="pendulum"),
        "loes": plan_swing(LOES, SPEC, model="loes"),
    }
    print(
        f"{'model':>9} {'solver':>9} {'build ms':>9} {'median ms':>10} {'min ms':>7} "
        f"{'p90 ms':>7} {'max ms':>7} {'rounds':>6} {'failed':>7} {'miss':>8}  nominal"
    )
    for model, plan in plans.items():
        for solver in ("clarabel", "osqp"):
            builds, times, failed, misses, rounds = [], [], 0, [], []
            rng = np.random.default_rng(args.seed)
            for _ in range(args.repeat):
                start = time.perf_counter()
                replanner = SwingReplanner(
                    plan,
                    LOES,
                    SPEC.cable_length,
                    args.lag,
                    u_max=8.0,
                    x_min=SPEC.x_min,
                    x_max=SPEC.x_max,
                    model=model,
                    solver=solver,
                )
                builds.append(time.perf_counter() - start)
                t, f, miss, r = fly(replanner, rng)
                times += t
                failed += len(f)
                misses.append(miss)
                rounds += r
            ms = np.array(times) * 1e3
            print(
                f"{model:>9} {solver:>9} {statistics.median(builds) * 1e3:9.0f} "
                f"{np.median(ms):10.3f} {ms.min():7.3f} {np.percentile(ms, 90):7.3f} "
                f"{ms.max():7.2f} {np.mean(rounds):6.2f} "
                f"{f'{failed}/{len(ms)}':>7} {max(misses):8.1e}  {replanner.nominal_status}"
            )
    print(
        f"({replanner.num_ticks} ticks per swing-up; 'failed': re-solves with success=False: "
        "the last ~0.4 s, where |c| <= 8 m/s² can no longer null the noise at the fixed t_F, "
        "and ticks where the noisy state is past a bound the plan touches; "
        "'miss': worst max|x(t_F) − x_F| of the flights)"
    )


if __name__ == "__main__":
    main()
