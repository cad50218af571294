"""One symmetric factorisation per Newton step of a surface: the inertia and the step from it.

A surface Newton step (:mod:`lisfem.solver.tangential`) needs two things of the shifted matrix
``K = H + t T + l I`` bordered by the level-set rows ``C`` (local: each touches one vertex) and
the body volumes' rows ``J`` (dense, few): the number of negative eigenvalues of ``K`` on the
rows' tangent space (the shift is raised until it is 0) and the solution of

    [ K  C^T  J^T ] [ d   ]   [ r1 ]
    [ C  0    0   ] [ w_c ] = [ r2 ]
    [ J  0    0   ] [ w_b ]   [ r3 ]

Both come here from ONE sparse factorisation. The level-set rows are removed exactly by their
block-diagonal null basis ``Z`` (:func:`lisfem.solver.inertia.local_null_basis`, ``Z^T Z = I``),
so ``K_r = Z^T K Z`` is factored (SuperLU in symmetric mode, no row pivoting, a fill-reducing
symmetric ordering: an ``L D L^T``), and the volume rows ``A = J Z`` are bordered through the
``nb x nb`` Schur complement ``S = A K_r^-1 A^T`` computed with the same factors.

* Inertia (Haynsworth's additivity, i.e. Sylvester's law on the block factorisation of the
  bordered matrix): ``In([[K_r, A^T], [A, 0]]) = In(K_r) + In(-S)``, so the count on the rows'
  tangent space is ``n_-(K_r) + n_+(S) - nb``. It is the count of
  :func:`lisfem.solver.inertia.reduced_negative_count` (whose minimum-degree ordering puts the
  dense volume rows last, the same elimination), without the dense rows inside the sparse
  factorisation (which doubled its cost, measured: 15 ms against 8.5 ms at 1,536 facets).
  None (unknown) where SuperLU left the symmetric permutation or a pivot of ``K_r`` or an
  eigenvalue of ``S`` is zero or not finite.
* Step: ``d = d_p + Z y`` with ``d_p = C^T (C C^T)^-1 r2`` (so ``C d = r2``), ``y`` from the
  reduced bordered system by the Schur complement, and ``w_c`` the least-squares solution of
  ``C^T w_c = r1 - K d - J^T w_b`` (exact: the reduced equations say that vector lies in the
  rows' range). The factorisation has no pivoting for stability, so every solution is checked
  on the WHOLE system: its residual must be below ``1e-12 (|K| |z| + |r|)`` (infinity norms,
  the test of :class:`lisfem.solver.bordered.BorderedKKT`) after at most two steps of
  iterative refinement with the same factors; otherwise :meth:`ReducedKKT.solve` returns None
  and the caller factors the KKT matrix by :class:`~lisfem.solver.bordered.BorderedKKT`
  (partial pivoting), as before.

The library: SuperLU (scipy), as :mod:`lisfem.solver.inertia`; a pivoted symmetric-indefinite
``L D L^T`` (MUMPS, whose inertia is a by-product, or HSL's MA57) would need a compiled
dependency for a gain the residual check already secures (the step is rejected, never wrong).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from lisfem.solver.inertia import ShiftedInertia

#: the whole system's relative residual a solution must reach (that of BorderedKKT)
RESIDUAL_TOL = 1e-12
#: iterative refinement steps with the same factors
REFINE_STEPS = 2


class ReducedKKT(ShiftedInertia):
    """:class:`~lisfem.solver.inertia.ShiftedInertia` whose :meth:`count` keeps its
    factorisation, so that :meth:`solve` gives the step at the same shift (module docstring).

    ``H`` (n, n) sparse symmetric, ``T`` (n, n) sparse or None, ``J`` (nb, n) dense volume rows,
    ``C`` (m, n) sparse local level-set rows: the rows of the KKT system and of the inertia
    alike (where the inertia has more rows than the step, use ShiftedInertia)."""

    def __init__(self, H, T, J, C):
        super().__init__(H, T, np.atleast_2d(np.asarray(J, dtype=float)), C)
        n = H.shape[0]
        if self.Z is None and self.ok:      # no local rows: Z is the identity
            self.Z = sp.identity(n, format="csc")
        self.J = np.atleast_2d(np.asarray(J, dtype=float)).reshape(-1, n)
        self.C = sp.csr_matrix(C) if C is not None else sp.csr_matrix((0, n))
        if self.ok:
            self.A = np.asarray(self.A).reshape(self.J.shape[0], self.H.shape[0])
            if getattr(self, "Zt", None) is None:
                self.Zt = self.Z.T.tocsr()
            self._gram = (self.C @ self.C.T).toarray() if self.C.shape[0] else None
        self._lu = None

    def count(self, t: float = 0.0, lev: float = 0.0):
        """The number of negative eigenvalues of ``H + t T + lev I`` on the rows' null space, or
        None (module docstring); the factors are kept for :meth:`solve` at this shift."""
        self._lu = None
        if not self.ok:
            return None
        K = self.H
        if t and self.T is not None:
            K = K + t * self.T
        if lev:
            K = K + lev * self.I
        try:
            lu = spla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
        except RuntimeError:                # exactly singular in this ordering
            return None
        if not np.array_equal(lu.perm_r, lu.perm_c):
            return None
        piv = lu.U.diagonal()
        if len(piv) != K.shape[0] or not np.all(np.isfinite(piv)) or np.any(piv == 0.0):
            return None
        neg = int(np.count_nonzero(piv < 0))
        nb = self.A.shape[0]
        Y = S = None
        if nb:
            Y = lu.solve(np.ascontiguousarray(self.A.T))
            S = self.A @ Y
            S = 0.5 * (S + S.T)
            if not np.all(np.isfinite(S)):
                return None
            ev = np.linalg.eigvalsh(S)
            if np.any(ev == 0.0):
                return None
            neg += int(np.count_nonzero(ev > 0)) - nb
        if neg < 0:
            return None
        self._lu, self._Y, self._S = lu, Y, S
        return neg

    def _reduced(self, f, h):
        """``(y, w_b)``: ``[[K_r, A^T], [A, 0]] [y; w_b] = [f; h]`` by the Schur complement."""
        y0 = self._lu.solve(f)
        if not self.A.shape[0]:
            return y0, np.zeros(0)
        wb = np.linalg.solve(self._S, self.A @ y0 - h)
        return y0 - self._Y @ wb, wb

    def _rows_lstsq(self, v):
        """``(C C^T)^-1 v`` (least squares; the level-set rows' Gram matrix)."""
        return np.linalg.lstsq(self._gram, v, rcond=None)[0]

    def _solve_once(self, K, rhs):
        n, m = K.shape[0], self.C.shape[0]
        r1, r2, r3 = rhs[:n], rhs[n:n + m], rhs[n + m:]
        d_p = self.C.T @ self._rows_lstsq(r2) if m else np.zeros(n)
        y, wb = self._reduced(self.Zt @ (r1 - K @ d_p), r3 - self.J @ d_p)
        d = d_p + self.Z @ y
        rest = r1 - K @ d - self.J.T @ wb
        wc = self._rows_lstsq(self.C @ rest) if m else np.zeros(0)
        return np.r_[d, wc, wb]

    def solve(self, rhs, K=None):
        """The KKT system's solution ``z = [d, w_c, w_b]`` at the shift of the last
        :meth:`count` (``K`` that shifted matrix, (n, n) sparse, kept for later calls without
        it; ``rhs`` of length n + m + nb), or None where the last count gave None or the
        solution's residual on the whole system stays above :data:`RESIDUAL_TOL` (module
        docstring)."""
        if K is not None:
            self._K = sp.csr_matrix(K)
        K = getattr(self, "_K", None)
        if self._lu is None or K is None:
            return None
        n, m = K.shape[0], self.C.shape[0]
        rhs = np.asarray(rhs, dtype=float)
        def amax(M, axis):           # the largest absolute row (axis 1) or column sum
            return float(np.max(np.asarray(abs(M).sum(axis=axis)), initial=0.0))

        norm = max(amax(K, 1) + (amax(self.C, 1) if m else 0.0) + amax(self.J, 1),
                   amax(self.C, 0) if m else 0.0, amax(self.J, 0))

        def misfit(z):
            d, wc, wb = z[:n], z[n:n + m], z[n + m:]
            top = K @ d + self.J.T @ wb + (self.C.T @ wc if m else 0.0)
            return np.r_[top, self.C @ d if m else np.zeros(0), self.J @ d] - rhs

        def residual(z, mis):
            scale = max(norm * float(np.max(np.abs(z), initial=0.0))
                        + float(np.max(np.abs(rhs), initial=0.0)), 1e-300)
            return float(np.max(np.abs(mis), initial=0.0)) / scale

        z = self._solve_once(K, rhs)
        if not np.all(np.isfinite(z)):
            return None
        mis = misfit(z)
        res = residual(z, mis)
        self.last_residual = res
        for _ in range(REFINE_STEPS):
            if res <= RESIDUAL_TOL:
                break
            z_new = z - self._solve_once(K, mis)
            if not np.all(np.isfinite(z_new)):
                break
            mis_new = misfit(z_new)
            res_new = residual(z_new, mis_new)
            if not res_new < res:
                break
            z, mis, res = z_new, mis_new, res_new
        self.last_residual = res
        return z if res <= RESIDUAL_TOL else None


def reduced_count(K, A, C=None):
    """The number of negative eigenvalues of ``K`` on the null space of the dense rows ``A``
    and the local rows ``C`` (those of :func:`lisfem.solver.inertia.reduced_negative_count`,
    the same count) from one factorisation of ``Z^T K Z`` without the dense rows in it
    (module docstring), or None where it cannot be counted."""
    n = K.shape[0]
    C = sp.csr_matrix((0, n)) if C is None else C
    return ReducedKKT(K, None, A, C).count()


__all__ = ["ReducedKKT", "RESIDUAL_TOL", "reduced_count"]
