"""Mesh control: refinement by length, weeding, coarsening, redistribution, edge crossings."""

import numpy as np
import pytest

import lisfem
from lisfem import mesh
from lisfem.mesh import tangle, topology
from lisfem.model.local_circles import redistribute_points
from lisfem.model.scene import Scene
from lisfem.model.builtin_terms import Body

d = np.radians


def loop_scene(points):
    """A closed loop through ``points`` (one body, no constraints)."""
    n = len(points)
    edges = np.c_[np.arange(n), (np.arange(n) + 1) % n]
    return Scene(model="string", vertices=points, edges=edges, tensions=1.0,
                 fixed=np.zeros(n, bool), vertex_constraints=[()] * n,
                 bodies=(Body("b", tuple(range(n)), (1,) * n, 1.0),))


def uneven_circle(n, seed=0, radius=1.0):
    t = np.sort(np.random.default_rng(seed).random(n)) * 2 * np.pi
    return radius * np.c_[np.cos(t), np.sin(t)]


def edge_lengths(scene):
    V = scene.vertices
    return np.linalg.norm(V[scene.edges[:, 1]] - V[scene.edges[:, 0]], axis=1)


def lis(res=16):
    return lisfem.lis_droplet(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
                              theta_og_cb=d(15), droplet_volume=1.0, oil_volume=0.002,
                              resolution=res)


def special_coords(scene):
    return {k: tuple(scene.vertices[v]) for k, v in scene.landmarks.items()}


def test_refine_long_splits_only_long_edges_on_the_circle():
    s = loop_scene(uneven_circle(40))
    L = edge_lengths(s)
    cut = float(np.median(L))
    r = mesh.refine_long(s, cut)
    assert r.n_edges == s.n_edges + int(np.sum(L > cut))
    assert np.allclose(np.linalg.norm(r.vertices, axis=1), 1.0, atol=1e-13)
    # every old vertex is still there, unchanged
    old = {tuple(p) for p in s.vertices}
    assert old <= {tuple(p) for p in r.vertices}
    # repeated application reaches the bound
    for _ in range(8):
        r = mesh.refine_long(r, cut)
    assert edge_lengths(r).max() <= cut
    with pytest.raises(ValueError, match="max_length"):
        mesh.refine_long(s, 0.0)


def test_delete_short_keeps_special_vertices_and_does_not_move_others():
    s = lis(32)
    # make a mix of lengths: refine the long edges of the droplet only
    s = mesh.refine_long(s, 0.5 * edge_lengths(s).max())
    min_len = 0.03
    w = mesh.delete_short(s, min_len)
    assert special_coords(w) == special_coords(s)
    assert {tuple(p) for p in w.vertices} <= {tuple(p) for p in s.vertices}
    spec = mesh.special_vertices(w)
    L = edge_lengths(w)
    both_special = spec[w.edges[:, 0]] & spec[w.edges[:, 1]]
    assert np.all((L >= min_len) | both_special)
    assert w.n_vertices < s.n_vertices
    # bodies stay consistent: same enclosed areas up to the removed slivers
    assert len(w.body("oil").edges) == sum(len(c.edges) for c in mesh.chains(w)
                                           if w.edge_interface[c.edges[0]] in (1, 2))


def test_coarsen_inverts_uniform_refinement():
    s = lis(8)
    r = mesh.refine(s)
    c = mesh.coarsen(r, 2)
    assert mesh.chain_edge_counts(c) == mesh.chain_edge_counts(s)
    assert np.allclose(np.sort(c.vertices, axis=0), np.sort(s.vertices, axis=0), atol=0)
    assert special_coords(c) == special_coords(s)
    c4 = mesh.coarsen(mesh.refine(r), 4)
    assert mesh.chain_edge_counts(c4) == mesh.chain_edge_counts(s)


def test_redistribute_evens_lengths_and_keeps_a_circle_exactly():
    s = loop_scene(uneven_circle(50, seed=3))
    r = mesh.redistribute(s)
    L = edge_lengths(r)
    assert np.ptp(L) < 1e-12
    assert np.allclose(np.linalg.norm(r.vertices, axis=1), 1.0, atol=1e-13)
    assert np.ptp(edge_lengths(s)) > 0.1 * L.mean()   # it did have something to do


def ellipse_distance(P, a=2.0, b=1.0):
    F = (P[:, 0] / a) ** 2 + (P[:, 1] / b) ** 2 - 1
    G = np.hypot(2 * P[:, 0] / a ** 2, 2 * P[:, 1] / b ** 2)
    return float(np.max(np.abs(F / G)))


def test_redistribute_changes_a_smooth_curve_at_third_order():
    errs = []
    for n in (32, 64, 128):
        u = np.linspace(0, 1, n + 1)
        t = 0.2 + 2.5 * (u + 0.15 * np.sin(2 * np.pi * u))     # uneven spacing
        P = np.c_[2 * np.cos(t), np.sin(t)]
        Q = redistribute_points(P)
        assert np.array_equal(Q[[0, -1]], P[[0, -1]])
        L = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        L0 = np.linalg.norm(np.diff(P, axis=0), axis=1)
        # equal arc lengths on the interpolant: chords differ only at O(h^2)
        assert np.ptp(L) / L.mean() < 0.05 * np.ptp(L0) / L0.mean()
        assert np.ptp(L) / L.mean() < 2.0 / n ** 2
        errs.append(ellipse_distance(Q))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 2.7), orders


def test_redistribute_on_lis_scene_keeps_special_vertices():
    s = lis(16)
    r = mesh.redistribute(s, counts=[24, 24, 24])
    assert mesh.chain_edge_counts(r) == [24, 24, 24]
    assert special_coords(r) == special_coords(s)
    assert not mesh.edges_cross(r.vertices, r.edges)


def brute_force_pairs(X, E):
    pairs = set()
    for i in range(len(E)):
        for j in range(i + 1, len(E)):
            if set(E[i]) & set(E[j]):
                continue
            hit = tangle._segments_intersect(X[E[i, 0]][None], X[E[i, 1]][None],
                                           X[E[j, 0]][None], X[E[j, 1]][None])[0]
            if hit:
                pairs.add((i, j))
    return pairs


@pytest.mark.parametrize("limit", [0, 10 ** 9], ids=["grid-hash", "all-pairs"])
@pytest.mark.parametrize("seed", range(6))
def test_crossing_pairs_match_brute_force(seed, limit, monkeypatch):
    # patch the module that reads it (lisfem.mesh only re-exports): both candidate searches
    monkeypatch.setattr(tangle, "_ALL_PAIRS_LIMIT", limit)
    rng = np.random.default_rng(seed)
    n = 50
    # mixed scales: segments of very different sizes, some sharing vertices
    X = rng.random((n + 1, 2)) * np.where(rng.random((n + 1, 1)) < 0.5, 1.0, 0.02)
    E = np.c_[np.arange(n), np.arange(1, n + 1)]
    E = np.r_[E, rng.integers(0, n + 1, size=(20, 2))]
    E = E[E[:, 0] != E[:, 1]]
    got = {tuple(p) for p in mesh.crossing_pairs(X, E)}
    assert got == brute_force_pairs(X, E)
    assert mesh.edges_cross(X, E) == bool(got)


def test_edges_cross_on_a_multiscale_mesh():
    n = 2000
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    big = np.c_[np.cos(t), np.sin(t)]
    small = np.c_[1.002 + 1e-3 * np.cos(t), 1e-3 * np.sin(t)]      # a tiny loop outside
    X = np.r_[big, small]
    loop = np.c_[np.arange(n), (np.arange(n) + 1) % n]
    E = np.r_[loop, loop + n]
    assert not mesh.edges_cross(X, E)
    X2 = X.copy()
    X2[n + n // 2] = [0.9, 0.0]     # pull one vertex of the tiny loop across the big one
    pairs = mesh.crossing_pairs(X2, E)
    assert len(pairs) > 0 and np.all(pairs[:, 0] < n) and np.all(pairs[:, 1] >= n)


def test_converged_lis_has_no_crossings_and_a_fold_is_found():
    s = lis(16)
    assert not mesh.edges_cross(s.vertices, s.edges)
    V = s.vertices.copy()
    T = s.landmarks["triple"]
    ow_next = s.edges[s.interface_edges("ow")[1], 0]   # second vertex of ow
    V[ow_next] = V[T] + [0.05, 0.02]                   # fold it over the og interface
    assert mesh.edges_cross(V, s.edges)


def test_valid_step_rejects_a_step_that_tangles():
    from lisfem.assembly.problem import Problem
    from lisfem.solver.line_search import valid_step as _valid_step

    s = lis(8)
    prob = Problem(s)
    old = np.asarray(s.vertices)
    e = s.edges
    old_len = np.linalg.norm(old[e[:, 1]] - old[e[:, 0]], axis=1)
    assert _valid_step(prob, old, old.copy(), old_len, False)
    new = old.copy()
    k = int(s.edges[s.interface_edges("og")[2], 0])
    c = s.landmarks["contact_ow"]
    new[k] = old[c] + [-0.02, 0.005]      # an og vertex jumps under the ow interface
    assert mesh.edges_cross(new, e)
    assert not _valid_step(prob, old, new, old_len, False)
    # from an already tangled start the check is off, so a solve can still untangle
    assert _valid_step(prob, new, new.copy(), old_len, True)


def _scenes_for_chains():
    yield lis(8)
    yield lisfem.lis_droplet("axisymmetric", theta_o=d(40), theta_w=d(160), theta_g=d(160),
                             theta_ow_cb=d(15), theta_og_cb=d(15), droplet_volume=1.0,
                             oil_volume=0.002, resolution=8)
    yield lisfem.free_bubble(resolution=12)
    yield lisfem.triple_junction()
    yield loop_scene(uneven_circle(9))


@pytest.mark.parametrize("op", ["refine", "refine_counts", "resample", "coarsen", "delete_short",
                                "redistribute", "refine_long"])
def test_chains_recorded_by_rebuild_match_a_fresh_walk(op):
    """rebuild() records the chains it creates (so chains() need not walk them again); the
    record must equal what walking the new mesh finds, for every mesh operation."""
    for s in _scenes_for_chains():
        counts = mesh.chain_edge_counts(s)
        new = {"refine": lambda: mesh.refine(s),
               "refine_counts": lambda: mesh.refine(s, [c + (c + 1) // 2 for c in counts]),
               "resample": lambda: mesh.resample(s, [max(1, c // 2) for c in counts]),
               "coarsen": lambda: mesh.coarsen(s, 2),
               "delete_short": lambda: mesh.delete_short(s, 0.5 * edge_lengths(s).mean()),
               "redistribute": lambda: mesh.redistribute(s),
               "refine_long": lambda: mesh.refine_long(s, edge_lengths(s).mean())}[op]()
        recorded = mesh.chains(new)
        assert recorded == topology._walk_chains(new)
        # and the cache keys on topology only: moved coordinates find the same chains
        moved = new.with_vertices(new.vertices * 1.01)
        assert mesh.chains(moved) == recorded


def test_refine_matches_the_index_stable_split():
    """The chain rebuild puts each new vertex where Surface Evolver's index-stable ``r``
    (:func:`mesh.split_edges`) does: one local-circle construction for both."""
    for s in _scenes_for_chains():
        out = mesh.refine(s)
        stable = mesh.split_edges(s)
        got = stable.vertices[s.n_vertices:]
        for ch_old, ch_new in zip(mesh.chains(s), mesh.chains(out)):
            Q = out.vertices[list(ch_new.vertices)]
            for i, e in enumerate(ch_old.edges):
                np.testing.assert_allclose(Q[2 * i + 1], got[e], rtol=0, atol=1e-14)


def test_with_vertices_checks_coordinates():
    s = lis(4)
    with pytest.raises(ValueError, match="shape"):
        s.with_vertices(s.vertices[:-1])
    bad = np.array(s.vertices)
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="vertex 3 has a non-finite"):
        s.with_vertices(bad)
    moved = s.with_vertices(s.vertices + 0.01)
    assert not moved.vertices.flags.writeable
    assert moved.landmarks == s.landmarks and moved.landmarks is not s.landmarks
