"""One QP of the sequential convex programming on Eq 7 (``Transcription._scp``), condensed onto
its inputs as the LOES QP is (``Transcription.closed_form``).

Each interval's collocation rows linearised about the iterate z, D_k (x_k, u_k, x_{k+1},
u_{k+1}) = D_k z_k − d_k(z), solved for x_{k+1} in turn (one banded solve) give every knot
value as z' = c + Z u' (x_0 fixed). The QP of the iterate is then min u'ᵀHu' (H: the exact
FOH ∫u² of Eq 21, tridiagonal) with the 4 rows x_{N−1} = x_F (Eq 26), the trust region ∩ the
knot bounds (Eq 27–28) on every other knot value and the linearised cuts as rows of Z, solved
by ``active_set_qp`` (banded solves) from the previous QP's active set. The condensed QP is kept
while the iterate is (a rejected step only shrinks the region).

The program Clarabel solves prices the first SCP_CUT_SLACK cuts' excess at μ = SCP_PENALTY
instead of forbidding it; the optimum with hard cuts is that program's where none of their
multipliers exceeds μ (its KKT conditions with no slack). Where that fails, or the active set
does not settle (an infeasible region), ``solve`` returns None and Clarabel solves the program.
"""

import numpy as np
import scipy.linalg

from quadload_drake.planning import transcription as tr

__all__ = ["CondensedQP"]


class CondensedQP:
    """The SCP's QP at the iterate z of ``trans`` (a "scp" Transcription), condensed."""

    def __init__(self, trans, z):
        self.trans, self.z = trans, z
        n = trans.knots
        Xk, Uk = trans.split(z)
        d, D = tr._hermite_simpson(trans.model, trans.h, Xk, Uk, jacobian=True)
        cols = trans._columns(np.arange(n - 1))
        rhs = np.einsum("kij,kj->ki", D, z[cols]) - d.T         # D_k z_k − d_k
        x0 = trans._x0_box.evaluator().lower_bound()
        rhs[0] -= D[0, :, :4] @ x0
        # x_1 … x_{N−1} from the rows: block lower-bidiagonal (D_x' on the diagonal, D_x below),
        # banded with 7 sub- and 3 superdiagonals, for the columns of u and the constant
        m = 4 * (n - 1)
        r, s = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
        k = np.arange(n - 1)[:, None, None]
        band = np.zeros((11, m))
        band[3 + r - s, 4 * k + s] = D[:, :, 5:9]
        band[7 + r - s, 4 * (k[1:] - 1) + s] = D[1:, :, :4]
        R = np.zeros((m, n + 1))
        rows = np.arange(m).reshape(n - 1, 4)
        R[rows, k[:, :, 0]] = -D[:, :, 4]
        R[rows, k[:, :, 0] + 1] = -D[:, :, 9]
        R[:, n] = rhs.ravel()
        S = scipy.linalg.solve_banded((7, 3), band, R, overwrite_ab=True, overwrite_b=True,
                                      check_finite=False)
        c, Z = np.zeros(5 * n), np.zeros((5 * n, n))
        c[:4], c[4:4 * n], Z[4:4 * n], Z[4 * n:] = x0, S[:, n], S[:, :n], np.eye(n)
        self.c, self.Z = c, Z
        self.end = slice(4 * (n - 1), 4 * n)
        self.free = np.r_[4:4 * (n - 1), 4 * n:5 * n]           # the knot values not fixed
        h = trans.h
        self.Q = 2 * np.vstack([np.r_[0.0, h / 6], (np.r_[h, 0.0] + np.r_[0.0, h]) / 3])
        self.cut_rows = self.cut_shift = None
        if trans.cuts:  # g z'_k within the bounds less (g(z) − g z_k), g the cut's gradient
            values, rows = trans._cut_linearisation(z)
            ks = trans._columns(np.array([k for k, _, _ in trans.cuts]))
            self.cut_rows = np.einsum("cj,cjn->cn", rows, Z[ks])
            self.cut_shift = values - np.einsum("cj,cj->c", rows, z[ks]) \
                + np.einsum("cj,cj->c", rows, c[ks])
        self.C = Z[self.free] if self.cut_rows is None else np.vstack([Z[self.free],
                                                                       self.cut_rows])
        self.xf = np.asarray(trans._xf_box.evaluator().lower_bound())

    def solve(self, lo, hi, start=()):
        """The QP's optimum in the region lo ≤ z' ≤ hi (the knot box), from the active rows
        ``start``: (z', the active rows), or (None, None) where the active set does not settle
        or an elastic cut's multiplier exceeds μ."""
        trans, c, free = self.trans, self.c, self.free
        lo_rows, hi_rows = lo[free] - c[free], hi[free] - c[free]
        if self.cut_rows is not None:
            i_s = [i for _, _, i in trans.cuts]
            lo_rows = np.r_[lo_rows, trans.lo[i_s] - self.cut_shift]
            hi_rows = np.r_[hi_rows, trans.hi[i_s] - self.cut_shift]
        u, active = tr.active_set_qp(self.Q, self.Z[self.end], self.xf - c[self.end], self.C,
                                     lo_rows, hi_rows, start)
        if u is None:
            return None, None
        elastic = [row for row, _ in active if 0 <= row - free.size < tr.SCP_CUT_SLACK]
        if elastic and np.max(np.abs(self._multipliers(u, active, elastic))) > tr.SCP_PENALTY:
            return None, None
        return c + self.Z @ u, active

    def _multipliers(self, u, active, rows):
        """The multipliers of the active ``rows`` from stationarity Qu + Aᵀλ = 0."""
        A = np.vstack([self.Z[self.end], self.C[[row for row, _ in active]]])
        Qu = (self.Q[1] * u + np.r_[self.Q[0, 1:] * u[1:], 0.0]
              + np.r_[0.0, self.Q[0, 1:] * u[:-1]])
        lam = np.linalg.lstsq(A.T, -Qu, rcond=None)[0]
        at = {row: j for j, (row, _) in enumerate(active)}
        return lam[[4 + at[row] for row in rows]]
