"""The Newton/KKT linear system, solved as a sparse block bordered by the few volume rows.

The system at one Newton step is

    [ H + shift   C^T   J^T ] [ d   ]   [ -g   ]
    [ C           0     0   ] [ w_c ] = [ -c_c ]
    [ J           0     0   ] [ w_b ]   [ -c_b ]

with ``H`` the (sparse, banded) Hessian of the Lagrangian, ``C`` the sparse Jacobian of the
vertex level-set constraints, and ``J`` the dense Jacobian of the ``B`` body volumes (``B`` is
small). The new multipliers are ``-w``. The sparse block ``M = [[H, C^T], [C, 0]]`` is factored
once by SuperLU (``scipy.sparse.linalg.splu``, with partial pivoting: ``M`` is indefinite), and
the volume rows are eliminated through the ``B x B`` Schur complement ``S = J_ M^-1 J_^T``.
This keeps the cost linear in the number of vertices, where one sparse LU of the whole matrix
with its dense rows fills in (measured in docs/solver.md, "Newton on the KKT system"). That LU
is the fallback where the elimination cannot work: a motion held only by a dense row (a free
body's translation held by a centroid row, :mod:`lisfem.model.centroid`) leaves ``M`` singular
or nearly so; then the whole matrix is factored (when ``M`` or ``S`` is singular and the whole
matrix's condition estimate is below 1e14), or used for a solve whose bordered residual is
still above 1e-12 of ``|K| |z| + |r|`` (the size of a backward-stable solve's residual) after two
steps of iterative refinement with the same factors (where its own residual is smaller). The
refinement matters on fine meshes: their small eigenvalues made the elimination's residual
exceed a plain ``1e-12 |r|`` and the whole matrix (its dense rows fill in) was factored in
22 of 89 Newton solves of a 6,144-facet drop, 30 s each here.

Before factoring, the whole matrix is equilibrated symmetrically (Ruiz scaling of rows and
columns by their infinity norms), which removes the conditioning caused by edges of very
different lengths (a tiny ridge next to a large droplet). The ``shift`` (Levenberg term) is added
to the diagonal of the *scaled* H block, so it acts relative to each unknown's own stiffness.

The factorisation object :class:`BorderedKKT` is kept by the solver and returned with the
solution, so later steps (implicit differentiation of equilibria with respect to parameters)
can reuse it for new right-hand sides.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class SingularKKT(RuntimeError):
    """The KKT matrix could not be factored (singular to working precision)."""


def _ruiz(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, size: int,
          iters: int = 3) -> np.ndarray:
    """Symmetric Ruiz equilibration of the matrix given as triplets: ``D`` such that the rows
    and columns of ``D A D`` have infinity norms ~ 1."""
    a = np.abs(vals)
    d = np.ones(size)
    for _ in range(iters):
        r = np.zeros(size)
        np.maximum.at(r, rows, a * d[rows] * d[cols])
        r[r == 0] = 1.0
        d /= np.sqrt(r)
    return d


class BorderedKKT:
    """Factorisation of one KKT matrix; ``solve`` applies its inverse to new right-hand sides."""

    def __init__(self, H: sp.spmatrix, C: sp.spmatrix, J: np.ndarray, shift: float = 0.0):
        n, m, nb = H.shape[0], C.shape[0], J.shape[0]
        self.n, self.m, self.nb = n, m, nb
        # the whole symmetric matrix as triplets (no scipy block assembly: its overhead was 90%
        # of a small factorisation), for the equilibration; then the sparse block alone
        Hc, Cc = H.tocoo(), sp.coo_matrix(C)
        jr, jc = np.nonzero(J)
        rows = np.concatenate([Hc.row, n + Cc.row, Cc.col, n + m + jr, jc])
        cols = np.concatenate([Hc.col, Cc.col, n + Cc.row, jc, n + m + jr])
        vals = np.concatenate([Hc.data, Cc.data, Cc.data, J[jr, jc], J[jr, jc]])
        d = _ruiz(rows, cols, vals, n + m + nb)
        self.d = d
        dm = d[: n + m]
        blk = (rows < n + m) & (cols < n + m)
        r, c = rows[blk], cols[blk]
        v = vals[blk] * dm[r] * dm[c]
        if shift:
            r, c, v = np.r_[r, np.arange(n)], np.r_[c, np.arange(n)], np.r_[v, np.full(n, shift)]
        Ms = sp.csc_matrix((v, (r, c)), shape=(n + m, n + m))
        self._Ms = Ms
        self._whole = (rows, cols, vals, shift)     # the whole matrix, built on demand (_K)
        self._full_lu = None
        self._norm = None
        self.Js = None
        try:
            self._bordered(Ms, J, d, dm)
        except SingularKKT:
            if not nb or not self._full_factor():
                raise

    def _bordered(self, Ms, J, d, dm):
        """Factor the sparse block and the Schur complement of the border."""
        n, m, nb = self.n, self.m, self.nb
        try:
            self.lu = spla.splu(Ms, permc_spec="COLAMD",
                                options=dict(SymmetricMode=False))
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SingularKKT(str(exc)) from None
        diagU = self.lu.U.diagonal()
        if not np.all(np.isfinite(diagU)) or np.min(np.abs(diagU)) == 0:
            raise SingularKKT("zero pivot in the KKT factorisation")
        if nb:
            db = d[n + m:]
            Jb = np.zeros((nb, n + m))
            Jb[:, :n] = J
            self.Js = (Jb * dm[None, :]) * db[:, None]          # scaled border (nb, n+m)
            self.Y = self.lu.solve(np.ascontiguousarray(self.Js.T))  # M^-1 Js^T
            self.S = self.Js @ self.Y
            if not np.all(np.isfinite(self.S)):
                raise SingularKKT("non-finite Schur complement")
            cond = np.linalg.cond(self.S)
            if not np.isfinite(cond) or cond > 1e14:
                raise SingularKKT(f"volume rows are dependent (Schur condition {cond:.2e})")

    def _K(self):
        """The whole scaled matrix (CSC), for the fallback."""
        rows, cols, vals, shift = self._whole
        n, N = self.n, self.n + self.m + self.nb
        fv = vals * self.d[rows] * self.d[cols]
        if shift:
            rows, cols, fv = (np.r_[rows, np.arange(n)], np.r_[cols, np.arange(n)],
                              np.r_[fv, np.full(n, shift)])
        return sp.csc_matrix((fv, (rows, cols)), shape=(N, N))

    def _full_factor(self) -> bool:
        """Factor the whole scaled matrix (the fallback when the sparse block alone is
        singular but the border holds its null motion); False if it is singular too (its
        1-norm condition estimate, Higham's ``onenormest`` of the inverse, above 1e14)."""
        K = self._K()
        try:
            lu = spla.splu(K, permc_spec="COLAMD", options=dict(SymmetricMode=False))
        except RuntimeError:
            return False
        diagU = lu.U.diagonal()
        if not np.all(np.isfinite(diagU)) or np.min(np.abs(diagU)) == 0:
            return False
        N = K.shape[0]
        inv = spla.LinearOperator((N, N), matvec=lu.solve, rmatvec=lambda x: lu.solve(x, "T"),
                                  dtype=float)
        cond = spla.onenormest(inv) * spla.norm(K, 1)
        if not np.isfinite(cond) or cond > 1e14:
            return False
        self._full_lu = lu
        self.lu = None
        return True

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve the unscaled system ``K z = rhs`` (``rhs`` of length n + m + nb)."""
        n, m, nb = self.n, self.m, self.nb
        d = self.d
        r = rhs * d
        if self.lu is None:                  # the whole matrix is factored (_full_factor)
            return self._full_lu.solve(r) * d
        if nb:
            z = self._checked(self._eliminate(r), r)
        else:
            z = self.lu.solve(r[: n + m])
        return z * d

    def _eliminate(self, r):
        """The scaled system's solution by the block elimination (sparse LU of ``M``, then the
        ``nb x nb`` Schur complement of the border)."""
        nm = self.n + self.m
        y0 = self.lu.solve(r[:nm])
        wb = np.linalg.solve(self.S, self.Js @ y0 - r[nm:])
        return np.r_[y0 - self.Y @ wb, wb]

    def _checked(self, z, r):
        """``z``, or the whole matrix's LU solution where that has a smaller residual.

        The bordered elimination needs the sparse block ``M`` well conditioned; a motion that
        only a dense row holds (a free body's translation held by a centroid row,
        :mod:`lisfem.model.centroid`) leaves ``M`` nearly singular and the elimination loses
        the digits ``cond(M)`` costs. Then the whole (scaled) matrix is factored by SuperLU once
        (the dense rows fill in, so it is the fallback, not the rule)."""
        nm = self.n + self.m
        if self._norm is None:               # the scaled matrix's infinity norm (once)
            self._norm = max(float(abs(self._Ms).sum(axis=1).max()),
                             float(np.abs(self.Js).sum(axis=1).max(initial=0.0)),
                             float(np.abs(self.Js).sum(axis=0).max(initial=0.0)))

        def misfit(x):                       # K x - r from the blocks (M, the border)
            y, w = x[:nm], x[nm:]
            return np.r_[self._Ms @ y + self.Js.T @ w, self.Js @ y] - r

        def residual(x, mis):
            # |mis| = |K x - r| relative to |K| |x| + |r|, the size a backward-stable solve's
            # residual has: an ill-conditioned but well-posed system (a fine mesh's small
            # eigenvalues) is solved to that, while an elimination through a nearly singular M
            # misses it by the digits cond(M) costs
            scale = max(self._norm * float(np.max(np.abs(x))) + float(np.max(np.abs(r))),
                        1e-300)
            return float(np.max(np.abs(mis))) / scale

        mis = misfit(z)
        res = residual(z, mis)
        for _ in range(2):                   # iterative refinement with the same factors
            if res <= 1e-12:
                return z
            z_new = z - self._eliminate(mis)
            if not np.all(np.isfinite(z_new)):
                break
            mis_new = misfit(z_new)
            res_new = residual(z_new, mis_new)
            if not res_new < res:
                break
            z, mis, res = z_new, mis_new, res_new
        if res <= 1e-12:
            return z
        if self._full_lu is None:
            try:
                self._full_lu = spla.splu(self._K(), permc_spec="COLAMD",
                                          options=dict(SymmetricMode=False))
            except RuntimeError:
                self._full_lu = False
        if self._full_lu is False:
            return z
        z2 = self._full_lu.solve(r)
        if not np.all(np.isfinite(z2)):
            return z
        return z2 if residual(z2, misfit(z2)) < res else z
