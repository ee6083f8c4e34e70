"""Checks against physics, not only the solver: the LOES of Eq 9 integrated exactly.

Under a first-order-hold input u (linear between knots) the LOES state at t_k + τ is an exact
linear function of (x_k, u_k, u_{k+1}), from the matrix exponential of the augmented system
d/dt (x, u, u̇) = (A x + B u, u̇, 0).
"""

import math

import numpy as np
import scipy.linalg

__all__ = ["simulate_loes", "bound_violation", "GRID_STEP"]

GRID_STEP = 1e-3  # s: the dense grid on which plans are checked


def _augmented(A, B):
    """M of d/dt (x, u, u̇) = (A x + B u, u̇, 0)."""
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n], M[n, n + 1] = A, B[:, 0], 1.0
    return M


def _foh_columns(Phi, h):
    """Rows of e^{Mτ} acting on (x_k, u_k, (u_{k+1} − u_k)/h) → acting on (x_k, u_k, u_{k+1})."""
    n = Phi.shape[-1] - 2
    return np.concatenate([Phi[..., :n], (Phi[..., n] - Phi[..., n + 1] / h)[..., None],
                           (Phi[..., n + 1] / h)[..., None]], axis=-1)


def _substep_maps(M, n, h, m):
    """foh_maps at τ = h/m, 2h/m, …, h: e^{M jτ} = (e^{Mτ})^j, one exponential."""
    step = scipy.linalg.expm(M * h / m)
    powers = [step]
    for _ in range(m - 1):
        powers.append(powers[-1] @ step)
    return _foh_columns(np.array(powers)[:, :n], h)


def simulate_loes(loes, knot_times, u_knots, x0, max_step=GRID_STEP):
    """Exact LOES response to the FOH input through (knot_times, u_knots).

    Returns (t, X): each knot interval subdivided uniformly into the same number of steps, the
    longest ≤ ``max_step`` (X is 4 × len(t)).
    """
    knot_times = np.asarray(knot_times, dtype=float)
    u = np.asarray(u_knots, dtype=float).ravel()
    steps = np.diff(knot_times)
    m = max(1, math.ceil(steps.max() / max_step - 1e-9))
    M, n = _augmented(loes.A, loes.B), loes.A.shape[0]
    maps = {}
    x = np.asarray(x0, dtype=float)
    states = [x[:, None]]
    for k, h in enumerate(steps):
        if h not in maps:
            maps[h] = _substep_maps(M, n, h, m)  # (m, 4, 6)
        sub = maps[h] @ np.concatenate([x, u[k:k + 2]])  # (m, 4)
        states.append(sub.T)
        x = sub[-1]
    t = np.concatenate([knot_times[:1]]
                       + [a + (b - a) * np.arange(1, m + 1) / m
                          for a, b in zip(knot_times[:-1], knot_times[1:])])
    return t, np.hstack(states)


def bound_violation(X, U, spec) -> float:
    """Worst excess (≥ 0) of the states X (4 × n) and inputs U over the bounds of Eq 27–28."""
    x_min = np.asarray(spec.x_min)[:, None]
    x_max = np.asarray(spec.x_max)[:, None]
    U = np.asarray(U)
    excess = [np.max(X - x_max), np.max(x_min - X),
              np.max(U - spec.u_max), np.max(spec.u_min - U)]
    return float(max(0.0, *excess))
