"""One symmetric factorisation per Newton step of a surface: the inertia and the step from it.

A surface Newton step (:mod:`lisfem.solver.tangential`) needs two things of the shifted matrix
``K = H + t T + l I`` bordered by the level-set rows ``C`` (local: each touches one vertex) and
the dense rows ``J`` (body volumes, centroids, distances: few): the number of negative
eigenvalues of ``K`` on the rows' tangent space (the shift is raised until it is 0) and the
solution of

    [ K  C^T  J^T ] [ d   ]   [ r1 ]
    [ C  0    0   ] [ w_c ] = [ r2 ]
    [ J  0    0   ] [ w_b ]   [ r3 ]

Both come here from ONE sparse factorisation, the inertia's own: the level-set rows are removed
exactly by their block-diagonal null basis ``Z`` (:func:`lisfem.solver.inertia.local_null_basis`,
``Z^T Z = I``), and the reduced bordered matrix ``B = [[Z^T K Z, A^T], [A, 0]]`` (``A = J Z``)
is factored by :func:`lisfem.solver.inertia.bordered_factor` (SuperLU, symmetric mode, no row
pivoting: an ``L D L^T``). The count is therefore that of
:class:`~lisfem.solver.inertia.ShiftedInertia` bit for bit (the same matrix, summed in the same
order, the same factorisation): the shift chosen, and so the path of a solve, is main's.

(Session 12's version factored ``Z^T K Z`` alone and bordered the dense rows by their Schur
complement ``S = A (Z^T K Z)^-1 A^T``, Haynsworth's additivity. It is the same inertia in exact
arithmetic, but not in floating point where ``Z^T K Z`` is singular and only the dense rows
remove the null mode, e.g. a translation that a centroid row fixes, or a zero mode at round-off:
then ``S`` is of size ``1/eps`` and its other eigenvalues' signs are round-off. Measured: the
free double bubble's 44-facet level, eigenvalue -1.9e-16, was counted a saddle; that version
also changed the counts along hard solves' paths.)

Step: ``d = d_p + Z y`` with ``d_p = C^T (C C^T)^-1 r2`` (so ``C d = r2``), ``[y; w_b]`` from
``B [y; w_b] = [Z^T (r1 - K d_p); r3 - J d_p]`` with the same factors, and ``w_c`` the
least-squares solution of ``C^T w_c = r1 - K d - J^T w_b`` (exact: the reduced equations say
that vector lies in the rows' range). The factors have no pivoting for stability, so every
solution is checked on the WHOLE system: its residual must be below ``1e-12 (|K| |z| + |r|)``
(infinity norms, the test of :class:`lisfem.solver.bordered.BorderedKKT`) after at most two
steps of iterative refinement with the same factors; otherwise :meth:`ReducedKKT.solve`
returns None and the caller factors the KKT matrix by
:class:`~lisfem.solver.bordered.BorderedKKT` (partial pivoting), as main does at every step
(:data:`FALLBACKS` counts how often).

The library: SuperLU (scipy), as :mod:`lisfem.solver.inertia`; a pivoted symmetric-indefinite
``L D L^T`` (MUMPS, whose inertia is a by-product, or HSL's MA57) would need a compiled
dependency for a gain the residual check already secures (the step is refused, never wrong).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.gram import gram_solve
from lisfem.solver.inertia import ShiftedInertia, bordered_factor

#: the whole system's relative residual a solution must reach (that of BorderedKKT)
RESIDUAL_TOL = 1e-12
#: iterative refinement steps with the same factors
REFINE_STEPS = 2
#: ``{"solved": k, "refused": j, "level_retries": l}``: steps solved by the inertia's factors,
#: those refused (residual too large: the caller used BorderedKKT), and level solves made again
#: with BorderedKKT steps because the fast path's did not converge
#: (:func:`lisfem.solver.tangential.run`), since the process started
FALLBACKS = {"solved": 0, "refused": 0, "level_retries": 0}


class ReducedKKT(ShiftedInertia):
    """:class:`~lisfem.solver.inertia.ShiftedInertia` whose :meth:`count` keeps its
    factorisation, so that :meth:`try_solve` gives the step at the same shift (module
    docstring).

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
        self._lu = None
        self.n, self.m, self.nb = n, self.C.shape[0], self.J.shape[0]

    def count(self, t: float = 0.0, lev: float = 0.0):
        """The number of negative eigenvalues of ``H + t T + lev I`` on the rows' null space, or
        None: :meth:`ShiftedInertia.count <lisfem.solver.inertia.ShiftedInertia.count>`'s
        count (the same matrix and factorisation); the factors are kept for :meth:`try_solve`,
        and a shift counted before is not factored again."""
        self._lu = None
        if not self.ok:
            return None
        memo = self.__dict__.setdefault("_factored", {})
        if (t, lev) in memo:          # probed before (a shift search): its count and factors
            neg, self._lu = memo[(t, lev)]
            return neg
        neg, self._lu = bordered_factor(self.shifted(t, lev), self.A)
        # the factors are kept only where they can solve a step (a count of 0)
        memo[(t, lev)] = (neg, self._lu if neg == 0 else None)
        return neg

    def _reduced(self, f, h):
        """``(y, w_b)``: ``[[K_r, A^T], [A, 0]] [y; w_b] = [f; h]`` with the count's factors."""
        nr = self.H.shape[0]
        sol = self._lu.solve(np.r_[f, h])
        return sol[:nr], sol[nr:]

    def _rows_lstsq(self, v):
        """``(C C^T)^-1 v`` (the level-set rows' Gram matrix; :func:`lisfem.assembly.gram.
        gram_solve`, sparse for many rows, least squares)."""
        return gram_solve(self.C, v)

    def _solve_once(self, K, rhs):
        n, m = K.shape[0], self.C.shape[0]
        r1, r2, r3 = rhs[:n], rhs[n:n + m], rhs[n + m:]
        d_p = self.C.T @ self._rows_lstsq(r2) if m else np.zeros(n)
        y, wb = self._reduced(self.Zt @ (r1 - K @ d_p), r3 - self.J @ d_p)
        d = d_p + self.Z @ y
        rest = r1 - K @ d - self.J.T @ wb
        wc = self._rows_lstsq(self.C @ rest) if m else np.zeros(0)
        return np.r_[d, wc, wb]

    def solve(self, rhs):
        """:class:`~lisfem.solver.bordered.BorderedKKT`'s contract (the object a surface
        NewtonResult keeps as ``kkt``): :meth:`try_solve` with the matrix of the last call
        that gave it, else a BorderedKKT of that matrix (raises
        :class:`~lisfem.solver.bordered.SingularKKT`); never None."""
        z = self.try_solve(rhs)
        if z is not None:
            return z
        from lisfem.solver.bordered import BorderedKKT, SingularKKT
        K = getattr(self, "_K", None)
        if K is None:
            raise SingularKKT("no matrix was factored (the inertia was not counted)")
        return BorderedKKT(K, self.C, self.J).solve(rhs)

    def try_solve(self, rhs, K=None):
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
            FALLBACKS["refused"] += 1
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
        FALLBACKS["solved" if res <= RESIDUAL_TOL else "refused"] += 1
        return z if res <= RESIDUAL_TOL else None


__all__ = ["ReducedKKT", "RESIDUAL_TOL", "FALLBACKS"]
