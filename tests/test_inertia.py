"""The block null-space basis of level-set rows (lisfem/solver/inertia.local_null_basis),
checked against its definition: C Z = 0, orthonormal columns, the right dimension."""

import numpy as np
import pytest
import scipy.sparse as sp

from lisfem.solver.inertia import local_null_basis


def _rows(rng, nv, couple: bool):
    """Level-set rows on random vertices (one or two per vertex), and with ``couple`` one row
    that joins two vertices' coordinates (a group of six unknowns with its own rows)."""
    rows, cols, vals, r = [], [], [], 0
    for v in rng.choice(nv, size=nv // 2, replace=False):
        for _ in range(int(rng.integers(1, 3))):
            rows += [r] * 3
            cols += [3 * v, 3 * v + 1, 3 * v + 2]
            vals += list(rng.standard_normal(3))
            r += 1
    if couple:
        rows += [r] * 6
        cols += list(range(6, 12))
        vals += list(rng.standard_normal(6))
        r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, 3 * nv))


@pytest.mark.parametrize("seed,couple", [(1, False), (2, True), (3, True)])
def test_local_null_basis_is_an_orthonormal_null_space(seed, couple):
    rng = np.random.default_rng(seed)
    nv = 30
    C = _rows(rng, nv, couple)
    Z = local_null_basis(C, 3 * nv)
    dense = C.toarray()
    rank = np.linalg.matrix_rank(dense)
    assert Z.shape == (3 * nv, 3 * nv - rank)
    assert np.abs(dense @ Z.toarray()).max() < 1e-13
    assert np.abs((Z.T @ Z).toarray() - np.eye(Z.shape[1])).max() < 1e-13


def test_local_null_basis_refuses_dependent_rows_and_large_groups():
    """A vertex with two equal rows (rank deficient) and rows joining more than max_group
    unknowns both give None (the caller then falls back to an eigenvalue estimate)."""
    C = sp.csr_matrix(np.array([[1.0, 2.0, 3.0, 0, 0, 0], [1.0, 2.0, 3.0, 0, 0, 0]]))
    assert local_null_basis(C, 6) is None
    assert local_null_basis(sp.csr_matrix(np.ones((1, 6))), 6, max_group=3) is None


def test_local_null_basis_grouping_kept_per_pattern_serves_new_values():
    """The grouping of the rows is kept per sparsity pattern (``inertia._null_plan``) and each
    call makes its own SVDs: new values on a kept pattern, a new pattern of the same shape and
    number of entries, and a pattern whose first values were rank deficient (None) each give
    the null space of their own rows. Measured: |C Z| and |Z^T Z - I| up to 5.1e-16 (the
    bound 2e-14 is n eps for the 90 unknowns, round-off's own scale, not the last digits')."""
    rng = np.random.default_rng(7)
    nv = 30
    C = _rows(rng, nv, True)
    first = local_null_basis(C, 3 * nv)
    moved = C.copy()
    moved.data = rng.standard_normal(len(moved.data))            # the same pattern
    other = _rows(np.random.default_rng(8), nv, True)          # another pattern
    dep = sp.csr_matrix(np.array([[1.0, 2.0, 3.0, 0, 0, 0], [1.0, 2.0, 3.0, 0, 0, 0]]))
    indep = dep.copy()
    indep.data = np.array([1.0, 2.0, 3.0, -2.0, 0.5, 1.0])
    assert local_null_basis(dep, 6) is None
    for rows, n in ((moved, 3 * nv), (other, 3 * nv), (C, 3 * nv), (indep, 6)):
        Z = local_null_basis(rows, n)
        dense = rows.toarray()
        assert Z.shape == (n, n - np.linalg.matrix_rank(dense))
        assert np.abs(dense @ Z.toarray()).max() < 2e-14
        assert np.abs((Z.T @ Z).toarray() - np.eye(Z.shape[1])).max() < 2e-14
    assert np.abs(local_null_basis(C, 3 * nv).toarray() - first.toarray()).max() == 0.0


@pytest.mark.parametrize("seed", [4, 5])
def test_shifted_inertia_counts_the_reduced_matrix_by_its_eigenvalues(seed):
    """ShiftedInertia (one reduction, several shifts) against the dense definition: the number
    of negative eigenvalues of Z^T (H + t T + l I) Z on the null space of the border J Z."""
    from lisfem.solver.inertia import ShiftedInertia, reduced_negative_count

    rng = np.random.default_rng(seed)
    nv = 20
    n = 3 * nv
    C = _rows(rng, nv, couple=False)
    # sparse like a mesh's Hessian (each unknown coupled to a few neighbours; the dense border
    # row is then eliminated last), indefinite: a few shifts make it convex
    X = sp.random(n, n, density=0.08, random_state=seed).toarray() + np.diag(
        rng.uniform(-1.0, 1.0, n))
    H = sp.csr_matrix(0.5 * (X + X.T))
    nrm = rng.standard_normal((nv, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    T = sp.block_diag([np.eye(3) - np.outer(v, v) for v in nrm], format="csr")   # like I - n n^T
    J = rng.standard_normal((1, n))
    model = ShiftedInertia(H, T, J, C)
    Z = local_null_basis(C, n).toarray()
    B = (J @ Z)
    Q = np.linalg.svd(B)[2][1:].T                       # null space of J Z
    seen = set()
    for t, lev in [(0.0, 0.0), (2.0, 0.0), (0.0, 3.0), (5.0, 6.0), (0.0, 40.0)]:
        K = H.toarray() + t * T.toarray() + lev * np.eye(n)
        w = np.linalg.eigvalsh(Q.T @ Z.T @ K @ Z @ Q)
        assert np.min(np.abs(w)) > 1e-8                 # no eigenvalue near 0: a sharp count
        expected = int(np.count_nonzero(w < 0))
        got = model.count(t, lev)
        # the same answer as the reduction of the shifted matrix, None included (an unpivoted
        # factorisation of an indefinite matrix may not give an inertia: then both say so)
        assert got == reduced_negative_count(sp.csr_matrix(K), J, C)
        if got is not None:
            assert got == expected
            seen.add(expected)
    assert 0 in seen and len(seen) > 1                  # both convex and indefinite cases


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_bordered_factor_reuses_its_ordering_with_the_same_counts_and_solves(seed):
    """bordered_factor keeps the fill-reducing ordering of a sparsity pattern: a second matrix
    of that pattern (other values) is factored in it without SuperLU's ordering, with the count
    of the dense definition (eigenvalues of the reduced matrix on the rows' null space) and a
    solve whose backward error is round-off (measured 2e-16..7.4e-15)."""
    import scipy.linalg as sla

    from lisfem.solver import inertia

    rng = np.random.default_rng(seed)
    n = 90
    R = sp.random(n, n, density=0.05, random_state=seed, format="csr")
    pattern = (R + R.T + sp.identity(n)).tocsr()
    A = rng.standard_normal((2, n))
    inertia._ORDERINGS.clear()
    for k, shift in enumerate((3.0, 0.5, -0.2)):    # the same pattern; counts 8 to 48
        K = pattern.copy()
        K.data = rng.standard_normal(K.nnz)
        K = (K + K.T).tocsr() * 0.5 + shift * sp.identity(n, format="csr")
        K = K.tocsr()
        K.data[K.data == 0] = 1e-3            # no cancellation: the pattern stays the same
        neg, lu = inertia.bordered_factor(K, A)
        N = sla.null_space(A)
        want = int(np.count_nonzero(np.linalg.eigvalsh(N.T @ K.toarray() @ N) < 0))
        assert neg == want
        B = inertia.bordered_matrix(K, A).toarray()
        b = rng.standard_normal(n + 2)
        x = lu.solve(b)
        assert np.abs(B @ x - b).max() <= 3e-14 * (np.abs(B).sum(axis=1).max()
                                                    * np.abs(x).max() + np.abs(b).max())
        assert isinstance(lu, inertia._PermutedLU) == (k > 0)     # ordered once
    assert len(inertia._ORDERINGS) == 1          # one pattern, its ordering found once


def test_a_count_through_a_tiny_pivot_is_refused():
    """An unpivoted ``L D L^T`` of ``[[1e-17, 1], [1, 1]]`` in its natural order has the pivots
    1e-17 and -1e17: factors grown by 1e17, whose signs need not be an inertia (they can give
    any count). The solve's backward error exposes it (``backward_stable`` False); in the
    other order the factors are stable. ``bordered_factor`` (whatever ordering SuperLU picks)
    gives either None or the true count, 1 (eigenvalues 1.618 and -0.618)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    from lisfem.solver.inertia import backward_stable, bordered_factor
    K = sp.csc_matrix(np.array([[1e-17, 1.0], [1.0, 1.0]]))
    opts = dict(diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    tiny_first = spla.splu(K, permc_spec="NATURAL", **opts)
    assert abs(tiny_first.U.diagonal()[0]) < 1e-16
    assert not backward_stable(K, tiny_first)
    P = sp.csc_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))
    swapped = (P @ K @ P).tocsc()                        # [[1, 1], [1, 1e-17]]
    assert backward_stable(swapped, spla.splu(swapped, permc_spec="NATURAL", **opts))
    for M in (K, swapped):
        count, _ = bordered_factor(M, sp.csr_matrix((0, 2)))
        assert count in (None, 1)
