"""The true-minimum test by inertia: how many negative eigenvalues a Hessian has on the tangent
space of its constraint rows, counted from a symmetric factorisation of the bordered matrix.

For ``K`` (n x n, symmetric) and ``m`` rows ``A`` (m x n, full row rank) the bordered matrix
``B = [[K, A^T], [A, 0]]`` has, by Sylvester's law of inertia, ``n_- + m`` negative eigenvalues,
where ``n_-`` is the number of negative eigenvalues of the reduced matrix ``Z^T K Z`` (``Z`` a
basis of the null space of ``A``). The negative eigenvalues of ``B`` are counted as the negative
pivots of ``P B P^T = L D U`` computed by SuperLU (scipy) in symmetric mode without row pivoting
(``diag_pivot_thresh=0``) and with the same permutation on rows and columns: then ``U = D L^T``
and ``D`` has the inertia of ``B``. If SuperLU did not keep a symmetric permutation, or a pivot
is zero or not finite, or the factors are not backward stable (:func:`backward_stable`: an
unpivoted factorisation through a tiny pivot), the count is not an inertia and
:func:`reduced_negative_count` returns None (the caller falls back to an eigenvalue estimate).

Level-set rows (each touches the few coordinates of one vertex) make SuperLU leave the
symmetric permutation (measured on a drop's contact line), so :func:`reduced_negative_count`
removes them first, exactly: the unknowns split into the groups that rows connect (a
constrained vertex's coordinates), each group's null-space basis of its rows comes from a small
SVD, ``Z_c`` is block diagonal, and ``Z_c^T K Z_c`` is bordered by the remaining (global) rows
``J Z_c`` only. Sylvester's law then applies to that smaller matrix.

Why this and not an eigenvalue estimate: shift-invert Lanczos nearest zero
(:func:`lisfem.solver.stability.reduced_min_eigenvalue` above its dense limit) misses a negative
eigenvalue larger in magnitude than three positive ones, which is how saddles of a drop's
contact line were once reported as minima (docs/surface-model.md, Table 6, diagnosis items 1
and 3). The count uses SuperLU (a well-kept library) rather than a hand-written LDL^T: its
symmetric mode is exactly an unpivoted LDL^T with a fill-reducing symmetric ordering.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def bordered_matrix(K, A) -> sp.csc_matrix:
    """``[[K, A^T], [A, 0]]`` (CSC) for ``K`` (n, n) and rows ``A`` (m, n) (dense or sparse)."""
    K = sp.coo_matrix(K)
    A = sp.coo_matrix(A) if sp.issparse(A) else sp.coo_matrix(np.atleast_2d(np.asarray(A)))
    if A.shape[0] == 0:
        return K.tocsc()
    n, m = K.shape[0], A.shape[0]
    # from triplets (scipy's bmat costs more than a small matrix's factorisation)
    rows = np.concatenate([K.row, n + A.row, A.col])
    cols = np.concatenate([K.col, A.col, n + A.row])
    vals = np.concatenate([K.data, A.data, A.data])
    return sp.csc_matrix((vals, (rows, cols)), shape=(n + m, n + m))


#: the groupings of the last few row patterns (:func:`local_null_basis`): pattern key ->
#: (indptr, indices, plan)
_NULL_PLANS: OrderedDict = OrderedDict()
#: how many row patterns :data:`_NULL_PLANS` keeps (a Newton level has one or two)
NULL_PLANS_KEPT = 8


def _null_plan(C, n: int, max_group: int):
    """The part of :func:`local_null_basis` that depends on the rows' pattern only (``C``
    canonical CSR): ``None`` where a group is too large or has more rows than unknowns, else
    ``(identity, shapes, ncols)``, ``identity`` the ``(rows, cols)`` of the unit columns of
    the unknowns no row touches, ``shapes`` per group shape ``(ng, nr)`` the places of the
    rows' entries in the stacked local blocks and the blocks' global rows and columns. Found
    once per pattern and kept (:data:`_NULL_PLANS`; a Newton level's rows keep theirs)."""
    from scipy.sparse.csgraph import connected_components

    key = (n, max_group, C.shape, hash(C.indptr.tobytes()), hash(C.indices.tobytes()))
    hit = _NULL_PLANS.get(key)
    if hit is not None and np.array_equal(hit[0], C.indptr) and np.array_equal(hit[1], C.indices):
        _NULL_PLANS.move_to_end(key)
        return hit[2]
    m = C.shape[0]
    crow = np.repeat(np.arange(m), np.diff(C.indptr))        # the entries' rows (CSR order)
    ccol = C.indices.astype(np.int64)
    # unknowns joined through a common row (each row's first unknown to the others)
    first = np.full(m, -1, dtype=np.int64)
    order = np.lexsort((ccol, crow))
    rows, cols = crow[order], ccol[order]
    start = np.r_[True, rows[1:] != rows[:-1]]
    first[rows[start]] = cols[start]
    link = sp.coo_matrix((np.ones(len(rows)), (first[rows], cols)), shape=(n, n))
    ncomp, label = connected_components(link, directed=False)
    row_group = label[first]
    members = np.argsort(label, kind="stable")                # unknowns, group by group
    size = np.bincount(label, minlength=ncomp)                # unknowns per group
    bounds = np.r_[0, np.cumsum(size)]
    pos = np.empty(n, dtype=np.int64)                         # an unknown's place in its group
    pos[members] = np.arange(n) - bounds[label[members]]
    row_order = np.argsort(row_group, kind="stable")          # rows, group by group
    nrows = np.bincount(row_group, minlength=ncomp)           # rows per group
    rbounds = np.r_[0, np.cumsum(nrows)]
    rpos = np.empty(len(row_group), dtype=np.int64)
    rpos[row_order] = np.arange(len(row_group)) - rbounds[row_group[row_order]]
    plan = None
    k_of = size - nrows                                       # null-space columns per group
    if not (np.any(size[nrows > 0] > max_group) or np.any(k_of < 0)):
        col0 = np.r_[0, np.cumsum(k_of)]                      # each group's first column
        idx = np.flatnonzero(nrows[label] == 0)               # unknowns no row touches
        identity = (idx, col0[label[idx]] + pos[idx])
        shapes = []
        for ng, nr in sorted({(int(size[g]), int(nrows[g])) for g in np.flatnonzero(nrows > 0)}):
            groups = np.flatnonzero((size == ng) & (nrows == nr))
            slot = np.full(ncomp, -1, dtype=np.int64)
            slot[groups] = np.arange(len(groups))
            sel = np.flatnonzero(slot[row_group[crow]] >= 0)
            places = (slot[row_group[crow[sel]]], rpos[crow[sel]], pos[ccol[sel]])
            k = ng - nr
            gidx = members[bounds[groups][:, None] + np.arange(ng)]     # (G, ng)
            shapes.append((ng, nr, len(groups), sel, places,
                           np.repeat(gidx, k, axis=1).ravel(),
                           np.tile(col0[groups][:, None] + np.arange(k), (1, ng)).ravel()))
        plan = (identity, shapes, int(col0[-1]))
    _NULL_PLANS[key] = (C.indptr.copy(), C.indices.copy(), plan)
    while len(_NULL_PLANS) > NULL_PLANS_KEPT:
        _NULL_PLANS.popitem(last=False)
    return plan


def local_null_basis(C, n: int, max_group: int = 30):
    """``Z`` (n, n - rank) sparse, block diagonal: an orthonormal basis of the null space of the
    rows ``C`` (sparse, m x n) when the rows only couple small groups of unknowns (at most
    ``max_group``; level-set rows of single vertices); None otherwise or when a group's rows are
    not of full rank. Unknowns that no row touches keep a unit column each; the groups' SVDs
    are batched by their shape (NumPy's stacked ``svd``), so the cost does not grow with a
    Python loop over the groups. The grouping depends on the rows' pattern only and is found
    once per pattern (:func:`_null_plan`); each call makes the groups' SVDs."""
    C = sp.csr_matrix(C)
    if C.shape[0] == 0:
        return sp.identity(n, format="csc")
    if not C.has_canonical_format:
        C = C.copy()
        C.sum_duplicates()
    plan = _null_plan(C, n, max_group)
    if plan is None:
        return None
    (id_rows, id_cols), shapes, ncols = plan
    blocks_r, blocks_c, blocks_v = [], [], []
    if len(id_rows):
        blocks_r.append(id_rows)
        blocks_c.append(id_cols)
        blocks_v.append(np.ones(len(id_rows)))
    for ng, nr, ngroups, sel, places, br, bc in shapes:
        local = np.zeros((ngroups, nr, ng))
        np.add.at(local, places, C.data[sel])
        _, sv, vt = np.linalg.svd(local)                      # sv (G, nr), vt (G, ng, ng)
        if np.any(sv.min(axis=1) <= 1e-12 * sv.max(axis=1)):
            return None
        Zg = vt[:, nr:, :].transpose(0, 2, 1)                 # (G, ng, k): null-space columns
        blocks_r.append(br)
        blocks_c.append(bc)
        blocks_v.append(Zg.reshape(ngroups, -1))
    blocks_v = [np.ravel(v) for v in blocks_v]
    return sp.csc_matrix((np.concatenate(blocks_v),
                          (np.concatenate(blocks_r), np.concatenate(blocks_c))),
                         shape=(n, ncols))


def reduced_negative_count(K, A, C=None):
    """The number of negative eigenvalues of ``K`` on the null space of the rows ``A`` and
    ``C`` (module docstring; ``C`` optional sparse local rows, removed by
    :func:`local_null_basis`), or None when the factorisation cannot give an inertia (no
    symmetric permutation kept, a zero or non-finite pivot, a singular matrix, rows not of full
    rank)."""
    if C is not None and C.shape[0]:
        Z = local_null_basis(C, K.shape[0])
        if Z is None:
            return None
        K = (Z.T @ sp.csc_matrix(K) @ Z).tocsc()
        A = np.asarray(A) @ Z if not sp.issparse(A) else (A @ Z)
    return _bordered_count(K, A)


def _block_inertia(d):
    """``(negative, zero)`` counts of the block diagonal ``d`` (1x1 and 2x2 blocks, as
    ``scipy.linalg.ldl`` returns it)."""
    n, i, neg, zero = d.shape[0], 0, 0, 0
    while i < n:
        if i + 1 < n and d[i + 1, i] != 0.0:
            a, b, c = d[i, i], d[i + 1, i], d[i + 1, i + 1]
            det = a * c - b * b
            if det < 0:
                neg += 1
            elif det == 0:
                zero += 1
                neg += int(a + c < 0)
            else:
                neg += 2 * int(a + c < 0)
            i += 2
        else:
            neg += int(d[i, i] < 0)
            zero += int(d[i, i] == 0 or not np.isfinite(d[i, i]))
            i += 1
    return neg, zero


def dense_reduced_negative_count(K, A, C=None):
    """:func:`reduced_negative_count` by a dense Bunch-Kaufman ``L D L^T`` (LAPACK ``sytrf``
    through ``scipy.linalg.ldl``: symmetric pivoting always keeps the inertia, where SuperLU may
    leave the symmetric permutation, e.g. on the 3D LIS droplet's meshes), for up to a few
    thousand unknowns (cubic cost). The level-set rows ``C`` are removed first as there
    (:func:`local_null_basis`); None when that fails or a pivot block is singular."""
    import scipy.linalg as sla

    K = sp.csc_matrix(K)
    if C is not None and C.shape[0]:
        Z = local_null_basis(C, K.shape[0])
        if Z is None:
            return None
        K = Z.T @ K @ Z
        A = np.asarray(A) @ Z if not sp.issparse(A) else (A @ Z)
    B = bordered_matrix(sp.csc_matrix(K), A).toarray()
    m = B.shape[0] - K.shape[0]
    if not np.all(np.isfinite(B)):
        return None
    _, d, _ = sla.ldl(B, lower=True, hermitian=True, check_finite=False)
    neg, zero = _block_inertia(d)
    if zero:
        return None
    neg -= m
    return neg if neg >= 0 else None


class ShiftedInertia:
    """:func:`reduced_negative_count` of ``H + t T + l I`` for several shifts ``(t, l)`` on the
    same rows (a Newton step's shift search): the local rows' null basis ``Z`` and the reduced
    blocks ``Z^T H Z``, ``Z^T T Z``, ``Z^T Z`` and ``A Z`` are computed once, so each count is
    one sum of sparse matrices and one factorisation. The counts are those of
    :func:`reduced_negative_count` on the shifted matrix (the same reduced matrix, summed in
    another order: equal up to round-off)."""

    def __init__(self, H, T, A, C=None):
        n = H.shape[0]
        self.Z = None
        self.ok = True
        H = sp.csc_matrix(H)
        T = None if T is None else sp.csc_matrix(T)
        if C is not None and C.shape[0]:
            Z = local_null_basis(C, n)
            if Z is None:
                self.ok = False
                return
            self.Z = Z
            self.Zt = Zt = Z.T.tocsr()
            self.H = (Zt @ H @ Z).tocsc()
            self.T = None if T is None else (Zt @ T @ Z).tocsc()
            self.I = (Zt @ Z).tocsc()
            self.A = np.asarray(A) @ Z if not sp.issparse(A) else (A @ Z)
        else:
            self.H, self.T, self.I, self.A = H, T, sp.identity(n, format="csc"), A

    def shifted(self, t: float = 0.0, lev: float = 0.0):
        """``H + t T + lev I`` (sparse), the matrix whose inertia :meth:`count` reads."""
        K = self.H
        if t and self.T is not None:
            K = K + t * self.T
        if lev:
            K = K + lev * self.I
        return K

    def count(self, t: float = 0.0, lev: float = 0.0):
        """The number of negative eigenvalues of ``H + t T + lev I`` on the rows' null space
        (None where :func:`reduced_negative_count` would give None). A shift counted before is
        not factored again (its count is kept: a shift search may probe it first; the blocks
        must not be changed after the first count)."""
        if not self.ok:
            return None
        memo = self.__dict__.setdefault("_counts", {})
        if (t, lev) not in memo:
            memo[(t, lev)] = _bordered_count(self.shifted(t, lev), self.A)
        return memo[(t, lev)]


def _bordered_count(K, A):
    """The inertia count of ``[[K, A^T], [A, 0]]`` minus the rows (module docstring)."""
    return bordered_factor(K, A)[0]


#: the fill-reducing orderings found for the last few sparsity patterns factored
#: (:func:`bordered_factor`): pattern key -> (inverse permutation, permuted pattern, data map)
_ORDERINGS: OrderedDict = OrderedDict()
#: how many patterns :data:`_ORDERINGS` keeps (a Newton level factors one or two)
ORDERINGS_KEPT = 8


class _PermutedLU:
    """SuperLU factors of ``B[q][:, q]`` (natural order) that solve with ``B`` itself."""

    def __init__(self, lu, q):
        self.lu, self.q, self.U = lu, q, lu.U

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        x = np.empty_like(b)
        x[self.q] = self.lu.solve(b[self.q])
        return x


def _ordered_splu(B):
    """``(lu, symmetric)``: SuperLU's symmetric-mode unpivoted factors of ``B`` (CSC) in the
    multiple minimum degree ordering of ``B + B^T``, and whether it kept one permutation on
    rows and columns. The ordering depends on the pattern only, so it is found once per
    pattern (SuperLU's own, from the first factorisation) and later matrices of that pattern
    are permuted into it and factored in their natural order: the same elimination order and
    fill, without computing the ordering again (measured on mound.fe's 1,536-facet level,
    2,337 unknowns: 16.7 ms -> 12.9 ms a factorisation; the pivots agree to 1e-13 relative,
    the summation order inside the supernodes being SuperLU's)."""
    key = (B.shape[0], B.nnz, hash(B.indptr.tobytes()), hash(B.indices.tobytes()))
    hit = _ORDERINGS.get(key)
    if hit is not None and np.array_equal(hit[1], B.indptr) and np.array_equal(hit[2], B.indices):
        _ORDERINGS.move_to_end(key)
        q, _, _, indptr, indices, take = hit
        Bq = sp.csc_matrix((B.data[take], indices, indptr), shape=B.shape)
        lu = spla.splu(Bq, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
        return _PermutedLU(lu, q), bool(np.array_equal(lu.perm_r, lu.perm_c))
    lu = spla.splu(B, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    symmetric = bool(np.array_equal(lu.perm_r, lu.perm_c))
    if symmetric:
        q = np.argsort(lu.perm_c)
        # where each entry of B goes in B[q][:, q] (its data as 1-based indices, exact)
        marks = sp.csc_matrix((np.arange(1.0, B.nnz + 1.0), B.indices, B.indptr),
                              shape=B.shape)[q][:, q].tocsc()
        marks.sort_indices()
        _ORDERINGS[key] = (q, B.indptr.copy(), B.indices.copy(), marks.indptr, marks.indices,
                           marks.data.astype(np.int64) - 1)
        while len(_ORDERINGS) > ORDERINGS_KEPT:
            _ORDERINGS.popitem(last=False)
    return lu, symmetric


def bordered_factor(K, A):
    """``(count, lu)``: :func:`_bordered_count`'s count (None where it gives None) and the
    SuperLU factors of the bordered matrix it was read from (None with a None count), so that
    a caller can also solve with the very factorisation that gave the inertia
    (:mod:`lisfem.solver.reduced_kkt`; ``lu.solve(b)`` solves with the bordered matrix)."""
    B = bordered_matrix(K, A)
    B.sort_indices()
    m = B.shape[0] - K.shape[0]
    try:
        lu, symmetric = _ordered_splu(B)
    except RuntimeError:            # exactly singular in this ordering
        return None, None
    if not symmetric:
        return None, None
    d = lu.U.diagonal()
    if len(d) != B.shape[0] or not np.all(np.isfinite(d)) or np.any(d == 0.0):
        return None, None
    neg = int(np.count_nonzero(d < 0)) - m
    if neg < 0 or not backward_stable(B, lu):
        return None, None
    return neg, lu


#: the largest relative residual of a solve with the factors at which their pivots' signs are
#: read as an inertia (:func:`backward_stable`)
BACKWARD_TOL = 1e-10


def backward_stable(B, lu) -> bool:
    """Whether the unpivoted factors ``lu`` of ``B`` are backward stable: the solve of ``B x =
    b`` (``b`` fixed pseudo-random) has a relative residual ``|B x - b| / (|B| |x| + |b|)``
    (infinity norms) of at most :data:`BACKWARD_TOL`, so that the pivots' signs are the inertia
    of a matrix that close to ``B``. An unpivoted ``L D L^T`` through a tiny pivot can give any
    signs (measured by session 15 on a tilted LIS drop under a 1e-13 perturbation: 15
    negative eigenvalues counted where there are 14); such a count is refused (None), as for a
    zero pivot. Costs one solve and one product with ``B``."""
    b = np.random.default_rng(20261225).standard_normal(B.shape[0])
    x = lu.solve(b)
    if not np.all(np.isfinite(x)):
        return False
    # |B|'s largest row sum (in CSC the entries' rows are the indices)
    Bc = sp.csc_matrix(B)
    rowsum = np.bincount(Bc.indices, weights=np.abs(Bc.data), minlength=B.shape[0])
    scale = float(rowsum.max()) * float(np.max(np.abs(x))) + float(np.max(np.abs(b)))
    return float(np.max(np.abs(B @ x - b))) <= BACKWARD_TOL * scale


__all__ = ["bordered_matrix", "bordered_factor", "backward_stable", "BACKWARD_TOL",
           "local_null_basis", "reduced_negative_count", "ShiftedInertia",
           "dense_reduced_negative_count"]
