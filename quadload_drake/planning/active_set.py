"""A convex QP with a banded (tridiagonal) Hessian solved by its active set: the KKT conditions
on the active rows, grown by the most broken row and shrunk by a wrong-signed multiplier until
the optimum is feasible and certified (the LOES plan's closed form, the condensed SCP's QPs)."""

import numpy as np
import scipy.linalg

ACTIVE_SET_ITERATIONS = 60  # changes of the active set before the closed form gives up
FEASIBILITY = 1e-9  # m, m/s, m/s²: a row this far beyond its bound is broken
DUAL_TOLERANCE = 1e-12  # a multiplier of the wrong sign beyond this leaves the active set


def active_set_qp(Q, E, e, C, lo, hi, start=()):
    """min ½ uᵀQu s.t. E u = e, lo ≤ C u ≤ hi, Q positive definite and tridiagonal (a banded
    (2, n) array, upper form): the KKT conditions on an active set of the rows, u = −Q⁻¹Aᵀλ with
    A Q⁻¹ Aᵀ λ = −b (A, b: E, e and the active rows at their bounds), the set grown by the most
    broken row and shrunk by a multiplier of the wrong sign until the optimum is feasible and
    every multiplier has its sign (then it is the global optimum), from the active rows
    ``start`` ((row, side) pairs, side +1 upper, −1 lower: a neighbouring problem's). Returns
    (u, the active (row, side) pairs, the KKT residual: the largest of the rows' excess over
    their bounds, the held rows' error and the stationarity error |Qu + Aᵀλ|),
    or (None, None, None) if that does not happen in ACTIVE_SET_ITERATIONS changes, an active
    set is singular, or the residual of the optimum found exceeds FEASIBILITY."""
    m = E.shape[0]
    A = np.vstack([E, C])
    Y = scipy.linalg.solveh_banded(Q, A.T)  # Q⁻¹ [Eᵀ Cᵀ]
    active, sides = [row for row, _ in start], [side for _, side in start]
    for _ in range(ACTIVE_SET_ITERATIONS):
        rows = list(range(m)) + [m + row for row in active]
        b = np.array(
            list(e) + [hi[row] if side > 0 else lo[row] for row, side in zip(active, sides)]
        )
        try:
            lam = np.linalg.solve(A[rows] @ Y[:, rows], -b)
        except np.linalg.LinAlgError:
            return None, None, None
        u = -Y[:, rows] @ lam
        multipliers = lam[m:] * np.array(sides)
        if multipliers.size and multipliers.min() < -DUAL_TOLERANCE:
            drop = int(np.argmin(multipliers))
            del active[drop], sides[drop]
            continue
        v = C @ u
        excess = np.maximum(v - hi, lo - v)
        excess[active] = -np.inf
        if not excess.size or excess.max() <= FEASIBILITY:
            Qu = Q[1] * u
            Qu[:-1] += Q[0, 1:] * u[1:]
            Qu[1:] += Q[0, 1:] * u[:-1]
            residual = max(
                np.max(excess, initial=0.0),
                np.max(np.abs(A[rows] @ u - b)),
                np.max(np.abs(Qu + A[rows].T @ lam)),
            )
            if residual > FEASIBILITY:
                return None, None, None
            return u, list(zip(active, sides)), residual
        worst = int(np.argmax(excess))
        active.append(worst)
        sides.append(1.0 if v[worst] > hi[worst] else -1.0)
    return None, None, None
