"""One factorisation per surface Newton step (lisfem/solver/reduced_kkt.ReducedKKT): its
inertia count against the eigenvalues of the reduced Hessian computed densely (an independent
null-space basis by SVD), its step against a dense solve of the whole KKT system, and its
refusal (None, so the caller factors with pivoting) where the unpivoted factors are not
accurate."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from lisfem.solver.inertia import ShiftedInertia, reduced_negative_count
from lisfem.solver.reduced_kkt import RESIDUAL_TOL, ReducedKKT


def _system(seed, nv=40, nb=1):
    """A banded symmetric indefinite H (3 nv unknowns), a positive semidefinite T, level-set
    rows of single vertices (one per constrained vertex) and ``nb`` dense volume rows."""
    rng = np.random.default_rng(seed)
    n = 3 * nv
    B = sp.random(n, n, density=0.04, random_state=seed, format="csr")
    H = (B + B.T + sp.diags(rng.uniform(-0.5, 3.0, n))).tocsr()
    G = sp.random(n, n, density=0.02, random_state=seed + 7, format="csr")
    T = (G @ G.T).tocsr()
    verts = rng.choice(nv, size=nv // 4, replace=False)
    rows = np.repeat(np.arange(len(verts)), 3)
    cols = (3 * verts[:, None] + np.arange(3)).ravel()
    C = sp.csr_matrix((rng.standard_normal(len(cols)), (rows, cols)), shape=(len(verts), n))
    J = rng.standard_normal((nb, n))
    return H, T, J, C


def _dense_count(K, J, C):
    N = sla.null_space(np.vstack([J, C.toarray()]))
    return int(np.count_nonzero(np.linalg.eigvalsh(N.T @ K.toarray() @ N) < 0))


@pytest.mark.parametrize("seed,nb", [(1, 1), (2, 1), (3, 2), (4, 0)])
@pytest.mark.parametrize("t,lev", [(0.0, 0.0), (0.5, 0.0), (2.0, 1.0)])
def test_count_is_the_reduced_inertia(seed, nb, t, lev):
    H, T, J, C = _system(seed, nb=nb)
    K = (H + t * T + lev * sp.identity(H.shape[0])).tocsr()
    r = ReducedKKT(H, T, J, C)
    neg = r.count(t, lev)
    assert neg == _dense_count(K, J, C)
    assert neg == reduced_negative_count(K, J, C) == ShiftedInertia(H, T, J, C).count(t, lev)


@pytest.mark.parametrize("seed,nb", [(1, 1), (2, 1), (3, 2), (4, 0)])
def test_solve_is_the_kkt_solution(seed, nb):
    H, T, J, C = _system(seed, nb=nb)
    t, lev = 0.5, 0.2
    n, m = H.shape[0], C.shape[0]
    K = (H + t * T + lev * sp.identity(n)).tocsr()
    rhs = np.random.default_rng(seed + 100).standard_normal(n + m + nb)
    r = ReducedKKT(H, T, J, C)
    assert r.count(t, lev) is not None
    z = r.try_solve(rhs, K)
    Cd = C.toarray()
    full = np.block([[K.toarray(), Cd.T, J.T], [Cd, np.zeros((m, m + nb))],
                     [J, np.zeros((nb, m + nb))]])
    ref = np.linalg.solve(full, rhs)
    assert z is not None and r.last_residual <= RESIDUAL_TOL
    # the backward error on the whole system, recomputed densely (the test ReducedKKT makes)
    back = np.max(np.abs(full @ z - rhs)) / (np.abs(full).sum(axis=1).max()
                                              * np.max(np.abs(z)) + np.max(np.abs(rhs)))
    assert back <= RESIDUAL_TOL
    # forward error (measured: 6e-14 to 4.5e-13 relative, at condition numbers 1.5e4-3.4e4;
    # that of a dense LU is the same size)
    assert np.max(np.abs(z - ref)) <= 2e-12 * np.max(np.abs(ref))
    assert np.array_equal(r.solve(rhs), z)          # the matrix is kept for later solves
    assert np.array_equal(r.try_solve(rhs), z)


def test_a_solve_is_refused_where_the_residual_misses_the_test(monkeypatch):
    """The refusal path: with a residual test no solution can pass, solve says None (the
    caller then factors with pivoting, below)."""
    from lisfem.solver import reduced_kkt

    H, T, J, C = _system(1)
    r = ReducedKKT(H, T, J, C)
    assert r.count(0.5, 0.2) is not None
    K = (H + 0.5 * T + 0.2 * sp.identity(H.shape[0])).tocsr()
    monkeypatch.setattr(reduced_kkt, "RESIDUAL_TOL", -1.0)
    rhs = np.ones(H.shape[0] + C.shape[0] + 1)
    assert r.try_solve(rhs, K) is None
    # solve (the contract of BorderedKKT, kept by a NewtonResult) factors with pivoting then
    from lisfem.solver.bordered import BorderedKKT
    assert np.array_equal(r.solve(rhs), BorderedKKT(K, C, J).solve(rhs))


def _drop_levels(monkeypatch, mode):
    import math

    import lisfem
    from lisfem.solver import reduced_kkt, surface_driver, tangential

    with monkeypatch.context() as m:
        if mode == "bordered":           # the step by BorderedKKT, as before
            m.setattr(tangential, "ONE_FACTORISATION", False)
        elif mode == "refused":          # every reduced solve refused: the fallback
            m.setattr(reduced_kkt, "RESIDUAL_TOL", -1.0)
        sol = surface_driver.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                                          theta_young=math.pi / 2),
                                      refinements=1)
    assert sol.success
    return sol


@pytest.mark.slow
def test_one_factorisation_reaches_the_same_true_minima(monkeypatch):
    """The drop's levels (24 and 96 facets) by the one-factorisation step, by BorderedKKT at
    every step, and by the fallback when every reduced solve is refused: the same steps, the
    same energies, each level a true minimum by inertia."""
    one = _drop_levels(monkeypatch, "one")
    for other in (_drop_levels(monkeypatch, "bordered"), _drop_levels(monkeypatch, "refused")):
        for a, b in zip(one.levels, other.levels, strict=True):
            assert a["facets"] == b["facets"] and a["nit"] == b["nit"]
            assert a["negative_eigenvalues"] == 0 == b["negative_eigenvalues"]
            # both converged below a residual of 1e-10 on one mesh (measured: equal to 1e-15
            # relative; the bound is the facet sum's round-off, as in
            # test_surface_newton_schedule)
            assert abs(a["energy"] / b["energy"] - 1.0) < 1e-12


@pytest.mark.slow
def test_a_level_the_fast_path_loses_is_solved_again_on_the_default_path(monkeypatch):
    """tangential.run's retry: where the one-factorisation solve does not converge (here every
    factored step is reversed, so no step descends and the line search fails), the level is
    solved again from the same start with BorderedKKT steps, and the result is that path's
    exactly: the same steps, the same energy bit for bit, as with ONE_FACTORISATION False."""
    import math

    import lisfem
    from lisfem.solver import reduced_kkt, surface_driver, tangential

    def drop():
        return lisfem.sessile_drop("surface", volume=1.0, theta_young=math.pi / 2)

    with monkeypatch.context() as m:
        m.setattr(tangential, "ONE_FACTORISATION", False)
        ref = surface_driver.newton(drop())
    true_solve = reduced_kkt.ReducedKKT.try_solve

    def reversed_solve(self, rhs, K=None):
        z = true_solve(self, rhs, K)
        return None if z is None else -z

    monkeypatch.setattr(reduced_kkt.ReducedKKT, "try_solve", reversed_solve)
    before = reduced_kkt.FALLBACKS["level_retries"]
    sol = surface_driver.newton(drop())
    assert reduced_kkt.FALLBACKS["level_retries"] == before + 1
    assert ref.success and sol.success
    assert sol.nit == ref.nit and sol.energy == ref.energy
    assert [h["residual"] for h in sol.history] == [h["residual"] for h in ref.history]


def _one_by_one(inertia, mu, lev, schedule):
    """The shift search of session 14: each shift of the schedule in order, the first whose
    count is not positive (0, or None: no inertia)."""
    return next((t for t in schedule if not inertia.count(mu + t, lev)), schedule[-1])


@pytest.mark.parametrize("seed", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("tx,resume", [(0.0, 0.0), (0.0, 0.37), (0.02, 0.0)])
def test_bisected_shift_search_is_the_one_by_one_search(seed, tx, resume):
    """tangential.first_convex_shift on the tangential schedule against trying every shift in
    order: the same shift (the count cannot grow with the shift: T is positive semidefinite),
    with at most 2 + log2(len) factorisations where the one-by-one search needs one per shift
    up to it. A shift counted twice is factored once (the memo)."""
    from lisfem.solver.tangential import _tangential_schedule, first_convex_shift

    H, _, J, C = _system(seed)
    n = H.shape[0]
    # T = I - n n^T / 2 per vertex (positive definite, so that a large shift makes every
    # count 0; the solver's projector I - n n^T is semidefinite)
    nrm = np.random.default_rng(seed).standard_normal((n // 3, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    T = sp.block_diag([np.eye(3) - 0.5 * np.outer(v, v) for v in nrm], format="csr")
    H = (H - 2.0 * sp.identity(n)).tocsr()            # indefinite: several negative modes
    scale = float(np.abs(H.diagonal()).mean())
    schedule = _tangential_schedule(tx, resume, scale)
    assert len(schedule) >= 5 and schedule[-1] >= 1e2 * scale > schedule[-2]
    ref = ShiftedInertia(H, T, J, C)
    want = _one_by_one(ref, 0.01, 0.0, schedule)
    r = ReducedKKT(H, T, J, C)
    got = first_convex_shift(r, 0.01, 0.0, schedule)
    assert got == want
    probes = len(r._factored)
    assert probes <= 2 + int(np.ceil(np.log2(len(schedule))))
    if schedule.index(want) >= 6:          # measured: shift 8 or 9 of 11, 4-5 factorisations
        assert probes < schedule.index(want)
    # the caller's count of the chosen shift comes from the memo, with its factors
    neg = r.count(0.01 + got, 0.0)
    assert len(r._factored) == probes and neg == ref.count(0.01 + got, 0.0)
    if neg == 0:
        K = (H + (0.01 + got) * T).tocsr()
        rhs = np.ones(n + C.shape[0] + J.shape[0])
        fresh = ReducedKKT(H, T, J, C)
        assert fresh.count(0.01 + got, 0.0) == 0
        assert np.array_equal(r.try_solve(rhs, K), fresh.try_solve(rhs, K))


class _Scripted:
    """An inertia whose counts along a schedule 0, 1, 2, ... are given."""

    def __init__(self, counts):
        self.counts, self.asked = counts, []

    def count(self, t, lev=0.0):
        self.asked.append(int(t))
        return self.counts[int(t)]


@pytest.mark.parametrize("counts", [
    [3, 3, 3, 2, 2, 1, 1, 1, 0, 0, 0], [2, 0, 0, 0, 0, 0], [4, 3, 2, 1, 1, 1, 1, 1, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0], [5, 0], [2, 2, 2, None, 1, 0, 0, 0],
    [2, 2, None, None, 0, 0, 0, 0, 0]])
def test_shift_search_on_scripted_counts(counts):
    """The search's answer on given count sequences: the first 0 of a non-increasing one (the
    last shift where there is none); where a probe has no count (None) the search goes on one
    by one from the lowest shift it has not ruled out, and stops at the first None or 0."""
    from lisfem.solver.tangential import first_convex_shift

    schedule = [float(k) for k in range(len(counts))]
    got = first_convex_shift(_Scripted(counts), 0.0, 0.0, schedule)
    if None not in counts:
        assert got == next((k for k, c in enumerate(counts) if c == 0), len(counts) - 1)
    else:
        assert counts[int(got)] in (0, None)
        assert all(c for c in counts[:int(got)] if c is not None)
