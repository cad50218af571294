"""Solves with the Gram matrix ``A A^T`` of a surface problem's rows (least-norm corrections
onto the rows, least-squares multipliers).

A level-set row touches one vertex, so the rows' Gram matrix is block diagonal, with one dense
row and column per body volume; its sparse LU (SuperLU through ``scipy.sparse.linalg.splu``:
a library factorisation rather than a hand-written block elimination) costs about its
non-zeros, where NumPy's dense ``lstsq`` costs rows^3 (it was 83% of the Newton solve of a
432-facet LIS droplet with every vertex held on a meridian plane, and 1,000 times the sparse
solve's cost at 1,728 facets: docs/surface-model.md "The fourth level with meridians"). Pure
kernel: no I/O, no solver state.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

#: the smallest ratio of SuperLU's pivots ``min |U_ii| / max |U_ii|`` for which
#: :func:`gram_solve` keeps the sparse solution; below it the rows are (nearly) dependent and
#: the dense least-squares solution (its rank cut-off) is used
PIVOT_RATIO = 1e-10
#: the fewest rows for which :func:`gram_solve` factorises sparsely (below it the dense Gram
#: matrix is small, its least-squares solve cheap, and the answers stay those of before)
SPARSE_ROWS = 64


def dense_gram(A) -> np.ndarray:
    """``A A^T`` as a dense array (a sparse product first: its cost follows the non-zeros)."""
    return np.asarray((A @ A.T).todense())


def gram_solve(A, F) -> np.ndarray:
    """``y`` with ``(A A^T) y = F``, ``A`` sparse (rows x unknowns), ``F`` (rows,) or
    (rows, k): the least-norm correction ``-A^T y`` of row residuals ``F``, or the
    least-squares multipliers ``y`` of a gradient ``g`` for ``F = A g``.

    SuperLU with minimum-degree ordering on ``G + G^T`` and diagonal pivots (``G`` is
    symmetric positive semi-definite). Below :data:`SPARSE_ROWS` rows, or where the
    factorisation is exactly singular, its pivots fall below :data:`PIVOT_RATIO` of the largest
    (dependent rows) or the solution is not finite, NumPy's dense least-squares solution (rank
    cut-off at machine precision) is returned instead, as before this kernel existed."""
    F = np.asarray(F, dtype=np.float64)
    if A.shape[0] >= SPARSE_ROWS:
        try:
            lu = spla.splu((A @ A.T).tocsc(), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError:                     # exactly singular
            lu = None
        if lu is not None:
            piv = np.abs(lu.U.diagonal())
            if piv.size and piv.min() > PIVOT_RATIO * piv.max():
                y = lu.solve(F)
                if np.all(np.isfinite(y)):
                    return y
    return np.linalg.lstsq(dense_gram(A), F, rcond=None)[0]


__all__ = ["gram_solve", "dense_gram", "PIVOT_RATIO", "SPARSE_ROWS"]
