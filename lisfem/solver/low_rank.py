"""A Hessian that is sparse plus low rank, kept sparse by bordering: ``H + U diag(lam) U^T``.

A held centroid's row ``c = M / V`` (:class:`~lisfem.model.surface_centroid.SurfaceCentroid`)
has the Hessian ``d2c = hM / V - M hV / V^2 + u S u^T`` with ``u = [gM, gV]`` (two gradients
over every unknown of the body) and ``S = [[0, -1/V^2], [-1/V^2, 2 M / V^3]]``: sparse facet
blocks plus a rank-2 term, which assembled as it stands is a dense block on the body's unknowns
(a fill SuperLU factorises as dense). :meth:`lisfem.assembly.surface_problem.SurfaceProblem.
linearize_low_rank` returns the sparse part as ``lin.hess`` and the rest as
``lin.low_rank = (U, lam)`` (``U`` (n, r) dense columns, ``lam`` (r,), the eigenvalues of each
term's small ``S`` times the row's factor ``-nu``). Here the term enters as ``r`` extra unknowns
``y`` (:func:`augment`)::

    [ H    V ] [x]   [b]          V = U sqrt(|lam| tau),  D = diag(-sign(lam) tau)
    [ V^T  D ] [y] = [0]   so     (H - V D^-1 V^T) x = (H + U diag(lam) U^T) x = b,

``tau`` the mean absolute diagonal of ``H`` (the extra pivots of the size of the others). The
bordered matrix is sparse but for ``r`` dense columns, which a fill-reducing ordering puts last.

**The inertia stays exact.** ``D`` is nonsingular and its Schur complement in the augmented
matrix is the whole Hessian, so by Haynsworth's inertia additivity
``In(augmented) = In(D) + In(H + U diag(lam) U^T)``; ``D`` has one negative entry per positive
``lam``. The rows (volumes ``J``, level sets ``C``) do not touch ``y`` (zero columns), so the
same holds for the reduced bordered matrices of :mod:`lisfem.solver.inertia`: the count of the
whole Hessian on the rows' tangent space is the augmented matrix's count minus
:func:`offset` (the number of positive ``lam``). Shifts (the tangential projector, the
Levenberg identity) act on ``x`` only (:func:`pad_square`, :func:`x_identity`). The pivots'
signs are read from SuperLU's unpivoted symmetric factorisation (as there) only where it is
backward stable (:func:`checked_count`): a tiny pivot on the way gives any signs (measured: 15
for 14 on a drop's start under ``--perturb``, growth 1e27), and then the count is None.

Hand-written rather than a library's: Woodbury on the sparse factor would need ``S^-1`` and a
nonsingular sparse part, and gives no inertia; bordering is a few lines on the existing
factorisations.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from lisfem.solver.inertia import (BACKWARD_TOL, ShiftedInertia, bordered_factor,
                                   dense_reduced_negative_count, local_null_basis)
from lisfem.solver.reduced_kkt import ReducedKKT

__all__ = ["restrict", "augment", "offset", "pad_square", "pad_columns",
           "x_identity", "diagonal", "full_hessian", "hessian_operator",
           "low_rank_negative_count", "low_rank_min_eigenvalue", "size"]


def restrict(low_rank, keep):
    """The term on the unknowns ``keep`` (the gauge's pins removed)."""
    if low_rank is None:
        return None
    U, lam = low_rank
    return U[keep], lam


def pivot_scale(H) -> float:
    """``tau``: the mean absolute diagonal of ``H`` (1 where it is 0 or not finite)."""
    d = np.abs(sp.csr_matrix(H).diagonal())
    t = float(d.mean()) if len(d) else 1.0
    return t if t > 0 and np.isfinite(t) else 1.0


def augment(H, low_rank, tau: float | None = None) -> sp.csc_matrix:
    """The augmented matrix ``[[H, V], [V^T, D]]`` (module docstring), CSC, ``(n + r, n + r)``;
    ``H`` itself (CSC) without a term."""
    H = sp.csr_matrix(H)
    if low_rank is None or not len(low_rank[1]):
        return H.tocsc()
    U, lam = low_rank
    tau = pivot_scale(H) if tau is None else float(tau)
    V = U * np.sqrt(np.abs(lam) * tau)[None, :]
    D = sp.diags(-np.sign(lam) * tau)
    return sp.bmat([[H, sp.csr_matrix(V)], [sp.csr_matrix(V.T), D]], format="csc")


def offset(low_rank) -> int:
    """What the augmented matrix's negative count exceeds the whole Hessian's by: the number
    of positive ``lam`` (the negative entries of ``D``)."""
    return 0 if low_rank is None else int(np.count_nonzero(np.asarray(low_rank[1]) > 0))


def size(low_rank) -> int:
    """``r``: the extra unknowns."""
    return 0 if low_rank is None else len(low_rank[1])


def pad_square(M, r: int):
    """``M`` (n, n) or None with ``r`` zero rows and columns appended (a shift acting on ``x``
    only)."""
    if M is None or r == 0:
        return M
    return sp.block_diag([sp.csr_matrix(M), sp.csr_matrix((r, r))], format="csr")


def pad_columns(A, r: int):
    """Rows ``A`` (k, n), dense or sparse, with ``r`` zero columns (the rows do not touch
    ``y``)."""
    if r == 0:
        return A
    if sp.issparse(A):
        return sp.hstack([A, sp.csr_matrix((A.shape[0], r))], format="csr")
    A = np.atleast_2d(np.asarray(A, float))
    return np.hstack([A, np.zeros((A.shape[0], r))])


def x_identity(n: int, r: int) -> sp.csr_matrix:
    """The identity on ``x``, zero on ``y``: the Levenberg shift of the augmented matrix."""
    return sp.diags(np.r_[np.ones(n), np.zeros(r)], format="csr")


def diagonal(low_rank, n: int) -> np.ndarray:
    """The diagonal of ``U diag(lam) U^T``."""
    if low_rank is None:
        return np.zeros(n)
    U, lam = low_rank
    return (U * U) @ lam


def full_hessian(H, low_rank) -> sp.csr_matrix:
    """``H + U diag(lam) U^T`` assembled (dense on the term's support): the reference the
    tests compare with, and what code that needs the whole matrix gets."""
    H = sp.csr_matrix(H)
    if low_rank is None:
        return H
    U, lam = low_rank
    nz = np.flatnonzero(np.any(U != 0, axis=1))
    Us = U[nz]
    block = (Us * lam[None, :]) @ Us.T
    extra = sp.coo_matrix((block.ravel(), (np.repeat(nz, len(nz)), np.tile(nz, len(nz)))),
                          shape=H.shape)
    return (H + extra).tocsr()


def hessian_operator(H, low_rank) -> spla.LinearOperator:
    """``v -> (H + U diag(lam) U^T) v`` without assembling it."""
    H = sp.csr_matrix(H)
    if low_rank is None:
        return spla.aslinearoperator(H)
    U, lam = low_rank
    return spla.LinearOperator(H.shape, dtype=float,
                               matvec=lambda v: H @ np.ravel(v) + U @ (lam * (U.T @ np.ravel(v))))


def low_rank_negative_count(H, low_rank, A, C=None, dense: bool = False):
    """:func:`lisfem.solver.inertia.reduced_negative_count` of the whole Hessian
    ``H + U diag(lam) U^T`` on the null space of the rows ``A`` (dense) and ``C`` (sparse local
    rows), from the augmented matrix (module docstring): its count minus :func:`offset`; None
    where that count is None. ``dense``: the augmented matrix's count by
    :func:`lisfem.solver.inertia.dense_reduced_negative_count` (Bunch-Kaufman, always an
    inertia; cubic cost) instead of SuperLU's symmetric mode."""
    r = size(low_rank)
    Ka = augment(H, low_rank)
    Ca = None if C is None else pad_columns(sp.csr_matrix(C), r)
    Aa = pad_columns(A, r)
    if dense:
        neg = dense_reduced_negative_count(Ka, Aa, Ca)
    else:
        if Ca is not None and Ca.shape[0]:
            Z = local_null_basis(Ca, Ka.shape[0])
            if Z is None:
                return None
            Ka = (Z.T @ Ka @ Z).tocsc()
            Aa = np.asarray(Aa) @ Z
        neg = checked_count(Ka, Aa)
    if neg is None:
        return None
    neg -= offset(low_rank)
    return neg if neg >= 0 else None


def low_rank_min_eigenvalue(lin, k: int = 3):
    """:func:`lisfem.solver.stability.reduced_min_eigenvalue` of a linearization with a term
    ``lin.low_rank``: up to :data:`~lisfem.solver.stability.DENSE_LIMIT` unknowns on the
    assembled whole Hessian (:func:`full_hessian`); above, the ``k`` eigenvalues nearest zero
    by shift-invert Lanczos, each application one solve with the augmented bordered matrix
    (``x`` of ``[[H, V, A^T], [V^T, D, 0], [A, 0, 0]] [x; y; w] = [v; 0; 0]`` is
    ``Z (Z^T K Z)^-1 Z^T v`` for the whole ``K``); None where it cannot be computed."""
    from dataclasses import replace

    from lisfem.solver.bordered import BorderedKKT, SingularKKT
    from lisfem.solver.stability import (DENSE_LIMIT, nearest_zero_by_lanczos,
                                         reduced_min_eigenvalue)

    lr = getattr(lin, "low_rank", None)
    n = lin.hess.shape[0]
    if lr is None or n <= DENSE_LIMIT:
        return reduced_min_eigenvalue(replace(lin, hess=full_hessian(lin.hess, lr).tocoo(),
                                              low_rank=None))
    r = size(lr)
    m = lin.cons_jac.shape[0] + lin.volume_jac.shape[0]
    if n - m < k + 2:
        return None
    try:
        K = BorderedKKT(augment(lin.hess, lr), pad_columns(sp.csr_matrix(lin.cons_jac), r),
                        pad_columns(lin.volume_jac, r))
    except SingularKKT:
        return None
    return nearest_zero_by_lanczos(K, n, r + m, k)


def checked_count(K, A):
    """``bordered_factor(K, A)``'s count, which is read only where the factorisation is
    backward stable (:func:`lisfem.solver.inertia.backward_stable`: the solve of ``B x = b``,
    ``B = [[K, A^T], [A, 0]]``, has a relative residual of at most
    :data:`~lisfem.solver.inertia.BACKWARD_TOL`), else None (an unpivoted ``L D L^T`` through a
    tiny pivot gives any signs)."""
    return bordered_factor(K, A)[0]


def _checked(K, A):
    return bordered_factor(K, A)


def _x_only(inertia, n: int, r: int):
    """Make ``inertia``'s Levenberg identity act on ``x`` only (its reduced ``Z^T Dx Z``)."""
    if not inertia.ok:
        return
    Dx = x_identity(n, r)
    Z = getattr(inertia, "Z", None)
    inertia.I = Dx.tocsc() if Z is None else (Z.T.tocsr() @ Dx @ Z).tocsc()


def step_inertia(H, T, J, C, Cn, low_rank, fast: bool = True):
    """The inertia counter of a surface Newton step on the augmented matrix of the sparse
    Hessian ``H`` (n, n) and its term ``low_rank`` (:func:`augment`; ``T`` the tangential
    projector, ``J`` the dense rows, ``C`` the step's level-set rows, ``Cn`` the inertia's, all
    over ``x`` and padded here): a :class:`LowRankReducedKKT` where ``fast`` and the two row
    sets are the same (it also solves the step), else a :class:`LowRankShiftedInertia`, as
    :func:`lisfem.solver.tangential.run` chooses for a plain Hessian. Its ``count`` is the whole
    Hessian's (the offset removed); ``K`` of a step is :func:`augmented_step_matrix`."""
    n, r = H.shape[0], size(low_rank)
    Ha = augment(H, low_rank)
    Ta, Ja = pad_square(T, r), pad_columns(J, r)
    Ca, Cna = pad_columns(sp.csr_matrix(C), r), pad_columns(sp.csr_matrix(Cn), r)
    if fast and Cn.shape[0] == C.shape[0]:
        return LowRankReducedKKT(Ha, Ta, Ja, Ca, n, r, offset(low_rank))
    return LowRankShiftedInertia(Ha, Ta, Ja, Cna, n, r, offset(low_rank))


def augmented_step_matrix(K, low_rank, H) -> sp.csc_matrix:
    """The step's augmented matrix of the shifted sparse matrix ``K`` (``H + t T + l I``, the
    shifts on ``x``): :func:`augment` with the ``tau`` of the unshifted ``H``
    (:func:`pivot_scale`), so that it is the matrix whose inertia :func:`step_inertia`'s count
    read."""
    return augment(K, low_rank, tau=pivot_scale(H))


class LowRankShiftedInertia(ShiftedInertia):
    """:class:`~lisfem.solver.inertia.ShiftedInertia` of the augmented matrix (``n``
    unknowns ``x``, ``r`` extra): the shift ``lev`` on ``x`` only, the count minus
    ``off`` (:func:`offset`): the whole Hessian's count (module docstring)."""

    def __init__(self, H, T, A, C, n, r, off):
        super().__init__(H, T, A, C)
        self.n_x, self.r, self.off = n, r, off
        _x_only(self, n, r)

    def count(self, t: float = 0.0, lev: float = 0.0):
        """The whole Hessian's count (:func:`checked_count` of the augmented matrix minus
        ``off``), or None."""
        if not self.ok:
            return None
        neg = checked_count(self.shifted(t, lev), self.A)
        if neg is None:
            return None
        neg -= self.off
        return neg if neg >= 0 else None


class LowRankReducedKKT(ReducedKKT):
    """:class:`~lisfem.solver.reduced_kkt.ReducedKKT` of the augmented matrix, as
    :class:`LowRankShiftedInertia` counts; its :meth:`try_solve` solves the augmented
    system (the caller strips ``y``)."""

    def __init__(self, H, T, J, C, n, r, off):
        super().__init__(H, T, J, C)
        self.n_x, self.r, self.off = n, r, off
        _x_only(self, n, r)

    def count(self, t: float = 0.0, lev: float = 0.0):
        """As :meth:`LowRankShiftedInertia.count`; the factors are kept for ``try_solve``."""
        self._lu = None
        if not self.ok:
            return None
        neg, self._lu = _checked(self.shifted(t, lev), self.A)
        if neg is None:
            return None
        neg -= self.off
        if neg < 0:
            self._lu = None
            return None
        return neg


__all__ += ["step_inertia", "augmented_step_matrix", "LowRankShiftedInertia",
            "LowRankReducedKKT", "pivot_scale", "checked_count", "BACKWARD_TOL"]
