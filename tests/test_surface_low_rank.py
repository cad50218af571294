"""The held centroid's dense Hessian block kept apart and bordered (lisfem.solver.low_rank):
the assembled matrix, the inertia count and the Newton step equal the dense path's.

Bounds: the two assemblies and the two factorisations are of the same matrix, so they differ
by round-off only; each bound is 300 eps relative (the suite's round-off-safe floor,
docs/accuracy.md), the measured differences quoted beside it. Inertia counts are integers,
compared exactly with a dense Bunch-Kaufman LDL^T of the whole matrix.
"""

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

import lisfem
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.exact.double_bubble import double_bubble
from lisfem.exact.tilted_drop import tilted_drop
from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilt_sweep_surface import SCENE, TOL
from lisfem.lis.tilted_surface import lis_droplet_tilted_surface, measure_tilted_surface
from lisfem.solver import low_rank as L
from lisfem.solver import tangential
from lisfem.solver.bordered import BorderedKKT
from lisfem.solver.inertia import dense_reduced_negative_count
from lisfem.solver.surface_driver import refine_level

EPS = np.finfo(float).eps
#: (tangential shift, Levenberg shift) pairs: from 3 negative eigenvalues down to 0
SHIFTS = [(0.0, 0.0), (0.003, 0.0), (0.01, 0.0), (0.0, 0.01), (0.03, 0.001), (0.1, 0.0),
          (1.0, 0.1), (3.0, 0.0), (0.0, 1.0), (3.0, 1.0)]


def _tilted(alpha_deg=20.0, low_rank=False):
    s = lis_droplet_tilted_surface(alpha=np.radians(alpha_deg), **dict(PAPER, **SCENE))
    return replace(s, metadata=dict(s.metadata, low_rank_centroids=low_rank))


def _state(surface, push=0.3):
    """A surface's problem at its start, least-squares multipliers moved by ``push`` (the
    centroid row's factor then is not small)."""
    prob = SurfaceProblem(surface)
    x = np.asarray(surface.vertices, float)
    _, nu, mu = tangential.kkt_residual(prob.linearize(x, np.zeros(len(prob.body_names))))
    return prob, x, nu + push, mu


def _linearized(surface, push):
    prob, x, nu, mu = _state(surface, push)
    full, split = prob.linearize(x, nu, mu), prob.linearize_low_rank(x, nu, mu)
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(x))
    return prob, x, full, split, keep


#: the scenes: a plain drop held on a tilted plate (51 unknowns, its start; fast) and the
#: tilted LIS drop's first level (183 unknowns; slow, its kernels' compilation), each with the
#: least-squares multipliers pushed (then 14 and 3 negative eigenvalues at zero shift)
SCENES = [pytest.param("drop", id="drop"),
          pytest.param("lis", id="lis", marks=pytest.mark.slow)]


@pytest.fixture(scope="module", params=SCENES)
def tilted(request):
    if request.param == "drop":
        drop = lisfem.sessile_drop("surface", volume=1.0, theta_young=np.radians(90.0),
                                   resolution=0)
        return _linearized(tilted_drop(drop, alpha=np.radians(20.0), gravity=1.0), 0.3)
    return _linearized(_tilted(), 0.3)


def test_split_hessian_is_the_whole(tilted):
    prob, x, full, split, _ = tilted
    assert split.low_rank is not None and L.size(split.low_rank) == 2   # one centroid: rank 2
    assert full.low_rank is None
    H, Hs = full.hess.toarray(), L.full_hessian(split.hess, split.low_rank).toarray()
    scale = np.abs(H).max()
    # measured (LIS drop) 8.9e-16 at a scale 3.5 (2.5e-16 relative)
    assert np.abs(H - Hs).max() <= 300 * EPS * scale
    # the sparse part has no dense block: 873 against 1,421 entries on 51 unknowns (the
    # drop), 3,573 against 22,365 on 183 (the LIS drop)
    assert split.hess.tocsr().nnz < 0.65 * full.hess.tocsr().nnz
    np.testing.assert_array_equal(split.grad, full.grad)


def test_inertia_counts_equal_the_dense_ldl(tilted):
    prob, x, full, split, keep = tilted
    Hk = full.hess.tocsr()[keep][:, keep]
    J, C = full.volume_jac[:, keep], full.cons_jac.tocsr()[:, keep]
    M = prob.tangential_projector(x)[keep][:, keep]
    lrk = L.restrict(split.low_rank, keep)
    Hs = split.hess.tocsr()[keep][:, keep]
    slow = L.step_inertia(Hs, M, J, C, C, lrk, fast=False)
    fast = L.step_inertia(Hs, M, J, C, C, lrk, fast=True)
    counts = []
    for t, lev in SHIFTS:
        K = Hk + t * M + lev * sp.identity(len(keep))
        dense = dense_reduced_negative_count(K, J, C)
        assert dense is not None
        # at zero shift SuperLU's symmetric mode may give no count (the drop: None), as on
        # the dense block; where it counts, the count is the whole Hessian's
        assert slow.count(t, lev) in ((dense,) if t or lev else (dense, None))
        assert fast.count(t, lev) in ((dense,) if t or lev else (dense, None))
        assert L.low_rank_negative_count(Hs + t * M + lev * sp.identity(len(keep)), lrk, J,
                                         C, dense=True) == dense
        counts.append(dense)
    assert counts[0] >= 3 and counts[-1] == 0      # the range of the shift search is seen


def test_step_equals_the_dense_one(tilted):
    prob, x, full, split, keep = tilted
    Hk = full.hess.tocsr()[keep][:, keep]
    Hs = split.hess.tocsr()[keep][:, keep]
    J, C = full.volume_jac[:, keep], full.cons_jac.tocsr()[:, keep]
    M = prob.tangential_projector(x)[keep][:, keep]
    lrk = L.restrict(split.low_rank, keep)
    rhs = np.r_[-full.grad[keep], -full.cons, prob.targets - full.volumes]
    t, lev = 3.0, 1.0
    eye = sp.identity(len(keep))
    z_dense = BorderedKKT(Hk + t * M + lev * eye, C, J).solve(rhs)
    for fast in (False, True):
        inertia = L.step_inertia(Hs, M, J, C, C, lrk, fast=fast)
        neg = inertia.count(t, lev)
        assert neg == 0
        _, z = tangential._low_rank_step_solve(inertia, neg, Hs + t * M + lev * eye, C, J,
                                               rhs, lrk, Hs)
        # measured 4.6e-15 relative (BorderedKKT), 5e-15 (the inertia's factors)
        assert np.abs(z - z_dense).max() <= 300 * EPS * np.abs(z_dense).max()


@pytest.mark.slow
def test_centroid_distance_block_is_bordered_too():
    """The distance between two centroids (rank up to 8): the same whole matrix and count
    (slow: 50 s, its kernels' compilation)."""
    surface = double_bubble()
    prob, x, nu, mu = _state(surface, push=0.5)
    full, split = prob.linearize(x, nu, mu), prob.linearize_low_rank(x, nu, mu)
    assert split.low_rank is not None
    H, Hs = full.hess.toarray(), L.full_hessian(split.hess, split.low_rank).toarray()
    assert np.abs(H - Hs).max() <= 300 * EPS * np.abs(H).max()
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(x))
    J, C = full.volume_jac[:, keep], full.cons_jac.tocsr()[:, keep]
    lrk = L.restrict(split.low_rank, keep)
    Hs = split.hess.tocsr()[keep][:, keep]
    want = dense_reduced_negative_count(full.hess.tocsr()[keep][:, keep], J, C)
    assert want == 22
    # Haynsworth on the augmented matrix, both by Bunch-Kaufman (SuperLU's symmetric mode
    # gives no count at this start, None: the same as on the dense block)
    assert L.low_rank_negative_count(Hs, lrk, J, C, dense=True) == want
    assert L.low_rank_negative_count(Hs, lrk, J, C) in (None, want)


@pytest.mark.slow
def test_newton_levels_equal_the_dense_path():
    """Two levels of the tilted drop at 20 deg solved both ways: the same state (to Newton's
    tolerance TOL = 1e-10), and the low-rank path's inertia is counted (the dense path's is
    None: SuperLU leaves the symmetric permutation on the dense block)."""
    out = {}
    for on in (False, True):
        s, sols = _tilted(low_rank=on), []
        for k in range(2):
            if k:
                s = refine_level(sols[-1].scene)
            sol = lisfem.newton(s, tol=TOL)
            assert sol.success, sol.message
            sols.append(sol)
        out[on] = sols
    for a, b in zip(out[False], out[True]):
        assert b.levels[0]["negative_eigenvalues"] == 0
        # measured: 108 facets energy 2.7e-15, vertices 1.6e-10, measures 9.5e-12, pressures
        # 5.9e-11; 432 facets 8.9e-16, 2.3e-13, 1.5e-13, 1.7e-13 (both ends within TOL)
        assert abs(a.energy - b.energy) <= 1e-12 * abs(a.energy)
        assert np.abs(np.asarray(a.x) - np.asarray(b.x)).max() <= 5e-10
        ma, mb = measure_tilted_surface(a), measure_tilted_surface(b)
        assert max(abs(ma[k] - mb[k]) for k in ma) <= 5e-11
        assert max(abs(a.pressures[k] - b.pressures[k]) for k in a.pressures) <= 3e-10
        assert abs(a.min_reduced_eigenvalue - b.min_reduced_eigenvalue) \
            <= 1e-6 * abs(a.min_reduced_eigenvalue)
