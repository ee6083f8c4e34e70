"""Checks against physics, not only the solver: the LOES of Eq 9 integrated exactly.

Under a first-order-hold input u (linear between knots) the LOES state at t_k + τ is an exact
linear function of (x_k, u_k, u_{k+1}), from the matrix exponential of the augmented system
d/dt (x, u, u̇) = (A x + B u, u̇, 0).
"""

import functools
import math

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import LinearSystem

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
    return np.concatenate(
        [
            Phi[..., :n],
            (Phi[..., n] - Phi[..., n + 1] / h)[..., None],
            (Phi[..., n + 1] / h)[..., None],
        ],
        axis=-1,
    )


def _exponential(M, tau):
    """e^{Mτ}, by Drake's zero-order-hold discretisation of ẋ = M x (Eigen's matrix
    exponential)."""
    n = M.shape[0]
    system = LinearSystem(M, np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, 1)))
    return DiscreteTimeApproximation(system, tau).A()


@functools.lru_cache(maxsize=64)
def _substep_maps(loes, h, m):
    """Maps of x(t_k + τ) from (x_k, u_k, u_{k+1}) at τ = h/m, 2h/m, …, h:
    e^{M jτ} = (e^{Mτ})^j, one exponential (kept for the next plan on the same mesh)."""
    M, n = _augmented(loes.A, loes.B), loes.A.shape[0]
    step = _exponential(M, h / m)
    powers = [step]
    for _ in range(m - 1):
        powers.append(powers[-1] @ step)
    return _foh_columns(np.array(powers)[:, :n], h)


@functools.lru_cache(maxsize=64)
def _mesh_maps(loes, steps, m):
    """For the knot steps ``steps`` (a float array's bytes), m substeps an interval: the
    intervals' keys (equal steps, up to the knot times' round-off, share one), the substep maps
    by key, and (K0, KU), the knot states x_k = K0_k x_0 + KU_k u (k < N−1, stacked) of the
    FOH input through knot values u, composed from the knot-to-knot maps (kept for the next
    plan on the same mesh)."""
    steps = np.frombuffer(steps)
    n, knots = loes.A.shape[0], len(steps) + 1
    keys = np.round(steps / steps.max(), 9)
    maps = {key: _substep_maps(loes, float(steps[np.argmax(keys == key)]), m) for key in set(keys)}
    K0, KU = np.zeros((knots - 1, n, n)), np.zeros((knots - 1, n, knots))
    K0[0] = np.eye(n)
    for k, key in enumerate(keys[:-1].tolist()):
        E = maps[key][-1]
        K0[k + 1], KU[k + 1] = E[:, :n] @ K0[k], E[:, :n] @ KU[k]
        KU[k + 1, :, k : k + 2] += E[:, n:]
    return keys, maps, K0.reshape(-1, n), KU.reshape(-1, knots)


def simulate_loes(loes, knot_times, u_knots, x0, max_step=GRID_STEP):
    """Exact LOES response to the FOH input through (knot_times, u_knots).

    Returns (t, X): each knot interval subdivided uniformly into the same number of steps, the
    longest ≤ ``max_step`` (X is 4 × len(t)).
    """
    knot_times = np.asarray(knot_times, dtype=float)
    u = np.asarray(u_knots, dtype=float).ravel()
    x0 = np.asarray(x0, dtype=float)
    steps = np.diff(knot_times)
    m = max(1, math.ceil(steps.max() / max_step - 1e-9))
    n = loes.A.shape[0]
    keys, maps, K0, KU = _mesh_maps(loes, steps.tobytes(), m)
    knots = (K0 @ x0 + KU @ u).reshape(-1, n)  # knot to knot, then every substep at once
    Z = np.column_stack([knots, u[:-1], u[1:]])  # (N−1, 6): (x_k, u_k, u_{k+1})
    sub = np.empty((len(keys), m, n))
    for key, E in maps.items():
        rows = keys == key
        sub[rows] = (Z[rows] @ E.reshape(m * n, -1).T).reshape(-1, m, n)
    t = knot_times[:-1, None] + steps[:, None] * (np.arange(1, m + 1) / m)
    X = np.empty((n, 1 + sub.shape[0] * m))  # row-major: a state's samples side by side
    X[:, 0], X[:, 1:] = x0, sub.reshape(-1, n).T
    return np.concatenate([knot_times[:1], t.ravel()]), X


def bound_violation(X, U, spec) -> float:
    """Worst excess (≥ 0) of the states X (4 × n) and inputs U over the bounds of Eq 27–28
    and the load's (``spec.load_range`` on y_P = y_Q + y_e)."""
    x_min = np.asarray(spec.x_min)[:, None]
    x_max = np.asarray(spec.x_max)[:, None]
    U = np.asarray(U)
    load_min, load_max = spec.load_range
    excess = [
        np.max(X.max(axis=1, keepdims=True) - x_max),
        np.max(x_min - X.min(axis=1, keepdims=True)),
        np.max(U - spec.u_max),
        np.max(spec.u_min - U),
    ]
    if math.isfinite(load_min) or math.isfinite(load_max):
        excess += [np.max(X[0] + X[2] - load_max), np.max(load_min - X[0] - X[2])]
    return float(max(0.0, *excess))
