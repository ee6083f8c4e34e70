"""One QP of the sequential convex programming on Eq 7 (``Transcription._scp``), condensed onto
its inputs as the LOES QP is (``Transcription.closed_form``).

Each interval's collocation rows linearised about the iterate z, D_k (x_k, u_k, x_{k+1},
u_{k+1}) = D_k z_k − d_k(z), solved for x_{k+1} in turn (through the transition matrices of
the linearised steps) give every knot value as z' = c + Z u' (x_0 fixed). The QP of the
iterate is then min u'ᵀHu' (H: the exact FOH ∫u² of Eq 21, tridiagonal) with the 4 rows
x_{N−1} = x_F (Eq 26), the trust region ∩ the knot bounds (Eq 27–28) on every other knot value
and the linearised cuts as rows of Z, solved by ``active_set_qp`` (banded solves) from the
previous QP's active set. The condensed QP is kept while the iterate is (a rejected step only
shrinks the region).

The program Clarabel solves prices the first SCP_CUT_SLACK cuts' excess at μ = SCP_PENALTY
instead of forbidding it; the optimum with hard cuts is that program's where none of their
multipliers exceeds μ (its KKT conditions with no slack). Where that fails, or the active set
does not settle (an infeasible region), ``solve`` returns None and Clarabel solves the program.
"""

import numpy as np

from quadload_drake.planning import active_set

__all__ = ["CondensedQP"]


SCP_PENALTY = 100.0  # μ of the ℓ1 merit ∫u² + μ‖defects‖₁ (above any collocation multiplier)
SCP_CUT_SLACK = 64  # cuts whose linearisation may be broken, at the merit's price


class CondensedQP:
    """The SCP's QP at the iterate z of ``trans`` (a "scp" Transcription), condensed."""

    def __init__(self, trans, z):
        self.trans = trans
        n = trans.knots
        Xk, Uk = trans.split(z)
        d, D = trans.defects(z, jacobian=True)
        cols = trans._columns(np.arange(n - 1))
        # x_{k+1} = A_k x_k + B_k (u_k, u_{k+1}) + r_k, so with P_k = A_{k−1} ⋯ A_0:
        # x_k = P_k (x_0 + Σ_{i<k} P_{i+1}⁻¹ (B_i (u_i, u_{i+1}) + r_i))
        inv = np.linalg.inv(D[:, :, 5:9])
        A, B = -inv @ D[:, :, :4], -inv @ D[:, :, [4, 9]]
        r = np.einsum("kij,kj->ki", inv, np.einsum("kij,kj->ki", D, z[cols]) - d.T)
        P, span = A.copy(), 1  # P[k] = P_{k+1}, by doubling (A_k ⋯ A_{k−span+1} for k ≥ span)
        while span < n - 1:
            P[span:] = P[span:] @ P[:-span]
            span *= 2
        P_inv = np.linalg.inv(P)
        W = np.einsum("kab,kbc->kac", P_inv, B)
        W_now, W_next = np.zeros((4, n)), np.zeros((4, n))  # the columns of u_i and of u_{i+1}
        W_now[:, :-1], W_next[:, 1:] = W[:, :, 0].T, W[:, :, 1].T
        G = np.tri(n - 1, n, 0)[:, None, :] * W_now  # row k−1: the knot k (i < k)
        G += np.tri(n - 1, n, 1)[:, None, :] * W_next
        x0 = trans._x0_box.evaluator().lower_bound()
        c, Z = np.zeros(5 * n), np.zeros((5 * n, n))
        c[:4], Z[4 * n :] = x0, np.eye(n)
        c[4 : 4 * n] = np.einsum(
            "kab,kb->ka", P, x0 + np.cumsum(np.einsum("kab,kb->ka", P_inv, r), axis=0)
        ).ravel()
        Z[4 : 4 * n] = (P @ G).reshape(4 * (n - 1), n)
        self.c, self.Z = c, Z
        self.end = slice(4 * (n - 1), 4 * n)
        self.free = np.r_[4 : 4 * (n - 1), 4 * n : 5 * n]  # the knot values not fixed
        h = trans.h
        self.Q = 2 * np.vstack([np.r_[0.0, h / 6], (np.r_[h, 0.0] + np.r_[0.0, h]) / 3])
        self.cut_rows = self.cut_shift = None
        if trans.cuts:  # g z'_k within the bounds less (g(z) − g z_k), g the cut's gradient
            values, rows = trans._cut_linearisation(z)
            ks = trans._columns(np.array([k for k, _, _ in trans.cuts]))
            self.cut_rows = np.einsum("cj,cjn->cn", rows, Z[ks])
            self.cut_shift = (
                values - np.einsum("cj,cj->c", rows, z[ks]) + np.einsum("cj,cj->c", rows, c[ks])
            )
        self.xf = np.asarray(trans._xf_box.evaluator().lower_bound())

    def _rows(self, rows):
        """The QP's inequality rows over u': row j < the free knot values' count bounds that
        knot value, the others the cuts (in ``trans.cuts``' order)."""
        rows = np.asarray(rows, int)
        box = rows < self.free.size
        out = np.empty((rows.size, self.trans.knots))
        out[box] = self.Z[self.free[rows[box]]]
        if not box.all():
            out[~box] = self.cut_rows[rows[~box] - self.free.size]
        return out

    def solve(self, lo, hi, start=()):
        """The QP's optimum in the region lo ≤ z' ≤ hi (the knot box), from the active rows
        ``start``: (z', the active rows), or (None, None) where the active set does not settle
        or an elastic cut's multiplier exceeds μ.

        ``active_set_qp`` sees only the rows active at ``start`` or broken by an optimum found
        so far, until that optimum keeps every row (the others inactive: the optimum of all)."""
        trans, c, free = self.trans, self.c, self.free
        lo_rows, hi_rows = lo[free] - c[free], hi[free] - c[free]
        if self.cut_rows is not None:
            i_s = [i for _, _, i in trans.cuts]
            lo_rows = np.r_[lo_rows, trans.lo[i_s] - self.cut_shift]
            hi_rows = np.r_[hi_rows, trans.hi[i_s] - self.cut_shift]
        seen, active = sorted({row for row, _ in start}), list(start)
        for _ in range(active_set.ACTIVE_SET_ITERATIONS):
            at = {row: j for j, row in enumerate(seen)}
            u, found, _ = active_set.active_set_qp(
                self.Q,
                self.Z[self.end],
                self.xf - c[self.end],
                self._rows(seen),
                lo_rows[seen],
                hi_rows[seen],
                [(at[row], side) for row, side in active],
            )
            if u is None:
                return None, None
            active = [(seen[j], side) for j, side in found]
            Zu = self.Z @ u
            v = Zu[free] if self.cut_rows is None else np.r_[Zu[free], self.cut_rows @ u]
            broken = np.flatnonzero(np.maximum(v - hi_rows, lo_rows - v) > active_set.FEASIBILITY)
            if not broken.size:
                break
            seen = sorted(set(seen) | set(broken.tolist()))
        else:
            return None, None
        elastic = [row for row, _ in active if 0 <= row - free.size < SCP_CUT_SLACK]
        if elastic and np.max(np.abs(self._multipliers(u, active, elastic))) > SCP_PENALTY:
            return None, None
        return c + Zu, active

    def _multipliers(self, u, active, rows):
        """The multipliers of the active ``rows`` from stationarity Qu + Aᵀλ = 0."""
        A = np.vstack([self.Z[self.end], self._rows([row for row, _ in active])])
        Qu = self.Q[1] * u + np.r_[self.Q[0, 1:] * u[1:], 0.0] + np.r_[0.0, self.Q[0, 1:] * u[:-1]]
        lam = np.linalg.lstsq(A.T, -Qu, rcond=None)[0]
        at = {row: j for j, (row, _) in enumerate(active)}
        return lam[[4 + at[row] for row in rows]]
