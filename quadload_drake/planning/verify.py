"""Checks against physics, not only the solver: the LOES of Eq 9 integrated exactly.

Under a first-order-hold input u (linear between knots) the LOES state at t_k + τ is an exact
linear function of (x_k, u_k, u_{k+1}), from one matrix exponential of the augmented system
d/dt (x, u, u̇) = (A x + B u, u̇, 0).
"""

import math

import numpy as np
import scipy.linalg

__all__ = ["foh_maps", "simulate_loes", "bound_violation", "GRID_STEP"]

GRID_STEP = 1e-3  # s: the dense grid on which plans are checked


def foh_maps(A, B, h, taus):
    """E[j] (n × n+2) with x(t_k + τ_j) = E[j] @ (x_k, u_k, u_{k+1}) for a FOH input of step h."""
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n] = A, B[:, 0]
    M[n, n + 1] = 1.0
    taus = np.atleast_1d(np.asarray(taus, float))
    Phi = scipy.linalg.expm(M * taus[:, None, None])[:, :n]  # on (x_k, u_k, (u_{k+1} − u_k)/h)
    return np.concatenate([Phi[:, :, :n], (Phi[:, :, n] - Phi[:, :, n + 1] / h)[..., None],
                           (Phi[:, :, n + 1] / h)[..., None]], axis=2)


def simulate_loes(loes, knot_times, u_knots, x0, max_step=GRID_STEP):
    """Exact LOES response to the FOH input through (knot_times, u_knots).

    Returns (t, X) on the knots subdivided uniformly into steps ≤ ``max_step`` (X is 4 × len(t)).
    """
    knot_times = np.asarray(knot_times, dtype=float)
    u = np.asarray(u_knots, dtype=float).ravel()
    h = knot_times[1] - knot_times[0]
    if not np.allclose(np.diff(knot_times), h, rtol=1e-9, atol=1e-12):
        raise ValueError("simulate_loes needs uniformly spaced knots")
    m = max(1, math.ceil(h / max_step - 1e-9))
    maps = foh_maps(loes.A, loes.B, h, h * np.arange(1, m + 1) / m)  # (m, 4, 6)
    x = np.asarray(x0, dtype=float)
    states = [x[:, None]]
    for k in range(len(u) - 1):
        sub = maps @ np.concatenate([x, u[k:k + 2]])  # (m, 4)
        states.append(sub.T)
        x = sub[-1]
    t = knot_times[0] + h * np.arange((len(u) - 1) * m + 1) / m
    return t, np.hstack(states)


def bound_violation(X, U, spec) -> float:
    """Worst excess (≥ 0) of the states X (4 × n) and inputs U over the bounds of Eq 27–28."""
    x_min = np.asarray(spec.x_min)[:, None]
    x_max = np.asarray(spec.x_max)[:, None]
    U = np.asarray(U)
    excess = [np.max(X - x_max), np.max(x_min - X),
              np.max(U - spec.u_max), np.max(spec.u_min - U)]
    return float(max(0.0, *excess))
