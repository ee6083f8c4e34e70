"""The paper's claim (§II-C): the frequency-domain estimate resists high-frequency noise. Compare it
with a time-domain equation-error least squares (ARX(2,2,1) on the same samples:
y[n] + a1·y[n−1] + a2·y[n−2] = b1·u[n−1] + b2·u[n−2], converted to continuous time by the pole map
s = Fs·ln z and the DC gain) over position noise 0.5–5 mm, on known-LOES logs ending mid-swing.

    python bench/bench_fd_vs_arx.py [--seeds N]
Prints the median relative errors of K, ω_n, ζ per noise level (plus a noise-free sanity row) and
says whether the claim holds.
"""

import argparse

import numpy as np

from quadload_drake.identification import identify
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.identification.synthetic import synthetic_log

NOISE_MM = (0.5, 1.0, 2.0, 5.0)


def arx(u, y, rate_hz):
    """(K, ω_n, ζ) of the ARX(2,2,1) least-squares fit, mapped to Eq 8."""
    A = np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
    a1, a2, b1, b2 = np.linalg.lstsq(A, y[2:], rcond=None)[0]
    s = np.log(np.roots([1.0, a1, a2]).astype(complex)) * rate_hz
    wn = float(np.sqrt(np.prod(s).real))  # s1·s2 = ω_n²
    zeta = float(-np.sum(s).real / (2.0 * wn))  # s1 + s2 = −2ζω_n
    return (b1 + b2) / (1.0 + a1 + a2) * wn**2, wn, zeta


def errors(K, wn, zeta):
    return np.abs([K / PAPER_LOES.K - 1, wn / PAPER_LOES.wn - 1, zeta / PAPER_LOES.zeta - 1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    args = parser.parse_args()
    print(
        "median relative errors |K|, |ω_n|, |ζ| (PAPER_LOES, 100 Hz, chirp to 0.7 Hz, 2 s past it)"
    )
    print(
        f"{'noise':>8} {'frequency domain (transient)':>32} {'frequency domain (paper)':>28} "
        f"{'ARX time domain':>28}"
    )
    holds = []
    for noise in (0.0,) + NOISE_MM:  # 0: both methods are right without noise (a sanity row)
        fd, paper, td = [], [], []
        for seed in range(args.seeds):
            log = synthetic_log(
                PAPER_LOES, noise=noise * 1e-3, seed=seed, f_max=0.7, chirp=20.0, settle=2.0
            )
            e = identify(log)
            fd.append(errors(e.K, e.wn, e.zeta))
            p = identify(log, method="paper")
            paper.append(errors(p.K, p.wn, p.zeta))
            td.append(errors(*arx(e.u, e.y_e, e.rate_hz)))
        fd, paper, td = (np.median(x, axis=0) for x in (fd, paper, td))
        if noise > 0.0:
            holds.append(np.all(fd < td))
        print(
            f"{noise:>6g}mm "
            + "   ".join(" ".join(f"{v:8.2%}" for v in x) for x in (fd, paper, td))
        )
    verdict = "holds" if all(holds) else "does not hold at every level"
    print(
        f"claim (frequency domain more accurate than time-domain equation error under noise): "
        f"{verdict}"
    )


if __name__ == "__main__":
    main()
