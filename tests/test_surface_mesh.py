"""Mesh control of the surface model (lisfem.mesh.triangles, lisfem.mesh.start_shapes): refine's
counts, topology and carried fields, projection of midpoints onto constraints against closed
forms (a plane's orthogonal projection, a sphere's radial one), start shapes against their
closed-form sizes, areas and volumes."""

from dataclasses import replace

import numpy as np
import pytest

from lisfem.mesh import start_shapes as shapes
from lisfem.mesh import triangles as tm
from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint

EPS = np.finfo(float).eps


def _edge_uses(s: Surface):
    """For each edge the list of signs with which facets run it."""
    uses = [[] for _ in range(s.n_edges)]
    for row, sg in zip(s.facet_edges.tolist(), s.facet_signs.tolist()):
        for e, g in zip(row, sg):
            uses[e].append(g)
    return uses


def _check_oriented_manifold(s: Surface, closed: bool):
    """Every edge on 1 or 2 facets (2 when closed), run in opposite directions by the two."""
    for e, u in enumerate(_edge_uses(s)):
        assert len(u) in ((2,) if closed else (1, 2)), f"edge {e} on {len(u)} facets"
        if len(u) == 2:
            assert sorted(u) == [-1, 1], f"edge {e}: facets do not agree on orientation"


def _perturbed_icosahedron(seed=3, amount=0.15):
    s = shapes.icosahedron(1.0)
    rng = np.random.default_rng(seed)
    return s.with_vertices(s.vertices * (1 + amount * rng.uniform(-1, 1, (s.n_vertices, 1))))


def _cylinder():
    return shapes.surface_of_revolution([1.0, 1.2, 1.0], [0.0, 0.5, 1.0], 7, fixed_ends=True)


SHAPES = {"cube": lambda: shapes.crude_cube(1.5), "icosahedron": _perturbed_icosahedron,
          "open cube": shapes.open_cube, "cylinder": _cylinder}


@pytest.mark.parametrize("name", SHAPES)
def test_refine_counts_and_topology(name):
    s = SHAPES[name]()
    r = tm.refine(s)
    V, E, F = s.n_vertices, s.n_edges, s.n_facets
    assert (r.n_vertices, r.n_edges, r.n_facets) == (V + E, 2 * E + 3 * F, 4 * F)
    assert tm.euler_characteristic(r) == tm.euler_characteristic(s)
    closed = name in ("cube", "icosahedron")
    assert tm.euler_characteristic(s) == {"cube": 2, "icosahedron": 2, "open cube": 1,
                                          "cylinder": 0}[name]
    _check_oriented_manifold(r, closed)
    # old vertices stay where they were, with their indices; new ones are edge midpoints
    np.testing.assert_array_equal(r.vertices[:V], s.vertices)
    # each child facet's normal is a quarter of its parent's (flat facets, no projection)
    n0, n1 = s.facet_normals(), r.facet_normals()
    np.testing.assert_allclose(n1[:F], n0 / 4, atol=4 * EPS * np.abs(n0).max())


@pytest.mark.parametrize("symmetric", [False, True])
def test_refine_keeps_flat_volumes_and_area(symmetric):
    """Flat facets, no constraint: the children tile each parent, so volumes and areas are
    unchanged up to round-off (measured <= 1 eps relative; bound 8 eps)."""
    for s in (replace(shapes.crude_cube(1.5), symmetric_content=symmetric),
              replace(_perturbed_icosahedron(), symmetric_content=symmetric)):
        r = tm.refine(tm.refine(s))
        np.testing.assert_allclose(r.body_volumes(), s.body_volumes(), rtol=8 * EPS, atol=0)
        np.testing.assert_allclose(r.total_area(), s.total_area(), rtol=8 * EPS, atol=0)


def test_refine_carries_fields():
    s = shapes.crude_cube(1.0)
    rng = np.random.default_rng(1)
    tension = rng.uniform(0.5, 2.0, s.n_facets)
    iface = rng.integers(0, 2, s.n_facets)
    efixed = np.zeros(s.n_edges, bool)
    efixed[[0, 5]] = True
    ffixed = np.zeros(s.n_facets, bool)
    ffixed[3] = True
    fnr = np.zeros(s.n_facets, bool)
    fnr[7] = True
    half = tuple(range(0, s.n_facets, 2))
    s = replace(s, facet_tension=tension, facet_interface=iface, interface_names=("a", "b"),
                edge_fixed=efixed, facet_fixed=ffixed, facet_no_refine=fnr,
                fixed=np.arange(s.n_vertices) == 2, landmarks={"corner": 2},
                bodies=s.bodies + (SurfaceBody("half", half, (-1,) * len(half), target=0.3),))
    r = tm.refine(s)
    parent = _parents(s, r)
    np.testing.assert_array_equal(r.facet_tension, tension[parent])
    np.testing.assert_array_equal(r.facet_interface, iface[parent])
    np.testing.assert_array_equal(r.facet_fixed, ffixed[parent])
    np.testing.assert_array_equal(r.facet_no_refine, fnr[parent])
    assert r.landmarks == {"corner": 2} and r.fixed[2] and r.fixed.sum() == 1 + efixed.sum()
    # the midpoints of the fixed edges are fixed; the split halves of a fixed edge are fixed
    mids = s.n_vertices + np.flatnonzero(np.ones(s.n_edges, bool))
    np.testing.assert_array_equal(r.fixed[mids], efixed)
    np.testing.assert_array_equal(r.edge_fixed[:s.n_edges], efixed)
    np.testing.assert_array_equal(r.edge_fixed[s.n_edges:2 * s.n_edges], efixed)
    # edges inside facet 3 are fixed, inside facet 7 no_refine, none else
    inner = slice(2 * s.n_edges, None)
    assert r.edge_fixed[inner].sum() == 3 and r.edge_no_refine[inner].sum() == 3
    # every body: each facet replaced by its four children, with the parent's sign
    for b0, b1 in zip(s.bodies, r.bodies):
        assert (b0.name, b0.target) == (b1.name, b1.target)
        assert len(b1.facets) == 4 * len(b0.facets) == len(set(b1.facets))
        sign0 = dict(zip(b0.facets, b0.signs))
        assert all(sign0[parent[f]] == g for f, g in zip(b1.facets, b1.signs))
    np.testing.assert_allclose(r.body_volumes(), s.body_volumes(), rtol=8 * EPS)


def _parents(s: Surface, r: Surface):
    """The parent of each facet of ``r``: the facet of ``s`` whose plane and triangle hold it
    (found geometrically, independently of refine's bookkeeping)."""
    c = r.vertices[r.facet_vertices].mean(axis=1)
    p = s.vertices[s.facet_vertices]
    out = np.empty(r.n_facets, np.int64)
    for i, x in enumerate(c):
        # barycentric coordinates of the child's centroid in every parent
        a, b = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        d = x - p[:, 0]
        n = np.cross(a, b)
        nn = np.einsum("fi,fi->f", n, n)
        u = np.einsum("fi,fi->f", np.cross(d, b), n) / nn
        v = np.einsum("fi,fi->f", np.cross(a, d), n) / nn
        off = np.abs(np.einsum("fi,fi->f", d, n)) / np.sqrt(nn)
        inside = (u > 0) & (v > 0) & (u + v < 1) & (off < 1e-12)
        assert inside.sum() == 1
        out[i] = int(np.flatnonzero(inside)[0])
    return out


def test_refine_midpoints_onto_tilted_plane():
    """Midpoints of edges on a plane go to the orthogonal projection of the chord's midpoint
    (for a plane, one Newton step is exact; measured error <= 0.5 eps, bound 4 eps)."""
    s = shapes.crude_cube(1.0)
    plane = SurfaceConstraint("tilted", lambda x, y, z, xp: x + 2 * y + 3 * z - 1.0)
    top = [e for e in range(s.n_edges) if np.all(s.vertices[s.edges[e], 2] == 1.0)]
    ec = tuple((0,) if e in top else () for e in range(s.n_edges))
    r = tm.refine(replace(s, constraints=(plane,), edge_constraints=ec))
    n = np.array([1.0, 2.0, 3.0])
    for e in top:
        m = s.vertices[s.edges[e]].mean(axis=0)
        expect = m - (n @ m - 1.0) * n / (n @ n)
        got = r.vertices[s.n_vertices + e]
        np.testing.assert_allclose(got, expect, atol=4 * EPS)
        assert abs(n @ got - 1.0) <= 4 * EPS
        assert r.vertex_constraints[s.n_vertices + e] == (0,)
        assert r.edge_constraints[e] == r.edge_constraints[s.n_edges + e] == (0,)
    # a free edge's midpoint is the midpoint, unconstrained
    free = next(e for e in range(s.n_edges) if e not in top)
    np.testing.assert_array_equal(r.vertices[s.n_vertices + free],
                                  s.vertices[s.edges[free]].mean(axis=0))
    assert r.vertex_constraints[s.n_vertices + free] == ()


def test_refine_onto_sphere_constraint():
    """An icosahedron on the sphere constraint |x| = 2 refined three times: every new vertex is
    the radial projection of its edge's midpoint (the gradient is radial), |f| at round-off
    (measured: positions within 1 eps R, |f| <= 1.5 eps R^2; bounds 6 eps); the edges made inside facets whose
    three edges are on the sphere carry it, so deeper levels stay on it."""
    R = 2.0
    sph = SurfaceConstraint("sphere", lambda x, y, z, xp: x * x + y * y + z * z - R * R)
    s = shapes.icosahedron(R)
    s = replace(s, constraints=(sph,), vertex_constraints=((0,),) * s.n_vertices,
                edge_constraints=((0,),) * s.n_edges)
    for _ in range(3):
        r = tm.refine(s)
        m = 0.5 * (s.vertices[s.edges[:, 0]] + s.vertices[s.edges[:, 1]])
        np.testing.assert_allclose(r.vertices[s.n_vertices:],
                                   R * m / np.linalg.norm(m, axis=1, keepdims=True),
                                   atol=6 * EPS * R)
        f = np.sum(r.vertices ** 2, axis=1) - R * R
        assert np.abs(f).max() <= 6 * EPS * R * R
        assert all(c == (0,) for c in r.edge_constraints)
        s = r


def test_refine_wall_only_when_violated():
    """A one-sided wall z >= 0.9 on the top face's edges: the midpoints of the cube's top face
    stay (they satisfy it); with z >= 1.1 they are moved onto z = 1.1."""
    s = shapes.crude_cube(1.0)
    top = [e for e in range(s.n_edges) if np.all(s.vertices[s.edges[e], 2] == 1.0)]
    ec = tuple((0,) if e in top else () for e in range(s.n_edges))
    for level, moved in ((0.9, False), (1.1, True)):
        wall = SurfaceConstraint("wall", lambda x, y, z, xp, h=level: z - h, side=1)
        r = tm.refine(replace(s, constraints=(wall,), edge_constraints=ec))
        z = r.vertices[s.n_vertices + np.array(top), 2]
        np.testing.assert_allclose(z, level if moved else 1.0, atol=4 * EPS)


def test_refine_user_projection_and_errors():
    s = shapes.crude_cube(1.0)
    plane = SurfaceConstraint("p", lambda x, y, z, xp: z - 1.0)
    ec = tuple((0,) if np.all(s.vertices[e, 2] == 1.0) else () for e in s.edges)
    calls = []

    def project(p, cons):
        calls.append(cons)
        return p + np.array([0.0, 0.0, 0.25])

    r = tm.refine(replace(s, constraints=(plane,), edge_constraints=ec), project=project)
    assert len(calls) == sum(1 for c in ec if c) == 8 and set(calls) == {(0,)}
    top = [e for e, c in enumerate(ec) if c]
    np.testing.assert_allclose(r.vertices[s.n_vertices + np.array(top), 2], 1.25)
    # a constraint without a point on the edge's line is a clear error naming the edge
    bad = SurfaceConstraint("nowhere", lambda x, y, z, xp: x * x + y * y + z * z + 1.0)
    with pytest.raises(ValueError, match=r"midpoint of edge \d+: .*'nowhere'"):
        tm.refine(replace(s, constraints=(bad,), edge_constraints=ec))
    with pytest.raises(ValueError, match="edge mask"):
        tm.refine(s, edges=np.ones(3, bool))


def test_refine_no_refine_and_selection():
    """no_refine edges are not split; facets are split into 2 or 3 where 1 or 2 of their edges
    are: F' = F + (number of split edge-uses), loops closed, orientation, volume kept."""
    s = shapes.crude_cube(1.0)
    nr = np.zeros(s.n_edges, bool)
    nr[[0, 1, 7, 20]] = True
    s = replace(s, edge_no_refine=nr)
    r = tm.refine(s)
    uses = np.count_nonzero(~nr[s.facet_edges])
    assert r.n_vertices == s.n_vertices + np.count_nonzero(~nr)
    assert r.n_facets == s.n_facets + uses
    assert tm.euler_characteristic(r) == 2
    _check_oriented_manifold(r, closed=True)
    assert not r.edge_no_refine[s.n_edges:].any() and r.edge_no_refine[:s.n_edges].sum() == 4
    np.testing.assert_allclose(r.body_volumes(), [1.0], rtol=8 * EPS)
    np.testing.assert_allclose(r.total_area(), 6.0, rtol=8 * EPS)
    # mound.fe's re := {refine edges where on_constraint 1}: only the contact line
    o = shapes.open_cube()
    on = np.array([bool(c) for c in o.edge_constraints])
    ro = tm.refine(o, edges=np.flatnonzero(on))
    assert ro.n_vertices == o.n_vertices + 4 and ro.n_facets == o.n_facets + 4
    assert sum(1 for c in ro.edge_constraints if c) == 8
    assert sum(1 for c in ro.vertex_constraints if c) == 8
    _check_oriented_manifold(ro, closed=False)


def test_icosahedron_and_icosphere():
    s = shapes.icosahedron(2.0)
    assert (s.n_vertices, s.n_edges, s.n_facets) == (12, 30, 20)
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 2.0, rtol=4 * EPS)
    edge = 4.0 * 2.0 / np.sqrt(10 + 2 * np.sqrt(5))     # edge of the icosahedron of radius 2
    np.testing.assert_allclose(tm.edge_lengths(s), edge, rtol=8 * EPS)
    np.testing.assert_allclose(s.body_volumes(), [5 / 12 * (3 + np.sqrt(5)) * edge ** 3],
                               rtol=8 * EPS)
    assert np.all(np.einsum("fi,fi->f", s.facet_normals(),
                            s.vertices[s.facet_vertices].mean(axis=1)) > 0)
    _check_oriented_manifold(s, closed=True)
    for level in (1, 2):
        t = shapes.icosphere(level, 2.0)
        assert t.n_vertices == 10 * 4 ** level + 2 and t.n_facets == 20 * 4 ** level
        np.testing.assert_allclose(np.linalg.norm(t.vertices, axis=1), 2.0, rtol=4 * EPS)
        _check_oriented_manifold(t, closed=True)
    with pytest.raises(ValueError, match="level"):
        shapes.icosphere(-1)


def test_icosphere_area_converges_with_order_2():
    """Area error 4 pi R^2 - A at levels 1..5; observed orders log2(e_L / e_L+1): measured
    1.929, 1.982, 1.995, 1.9989 (the last within 0.0012 of 2; bound 0.005)."""
    R = 1.5
    err = [4 * np.pi * R * R - shapes.icosphere(k, R).total_area() for k in range(1, 6)]
    assert all(e > 0 for e in err)
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(np.diff(orders) > 0)
    assert abs(orders[-1] - 2.0) < 0.005


def test_crude_cube():
    s = shapes.crude_cube(2.0)
    assert (s.n_vertices, s.n_edges, s.n_facets) == (14, 36, 24)
    np.testing.assert_allclose(s.body_volumes(), [8.0], rtol=4 * EPS)
    np.testing.assert_allclose(s.total_area(), 24.0, rtol=4 * EPS)
    out = np.einsum("fi,fi->f", s.facet_normals(),
                    s.vertices[s.facet_vertices].mean(axis=1) - 1.0)
    assert np.all(out > 0)
    _check_oriented_manifold(s, closed=True)
    assert s.bodies[0].signs == (1,) * 24


def test_open_cube_is_mounds_start():
    s = shapes.open_cube(1.0, angle_deg=60.0)
    assert (s.n_vertices, s.n_edges, s.n_facets) == (13, 32, 20)
    np.testing.assert_allclose(s.body_volumes(), [1.0], rtol=4 * EPS)
    assert s.bodies[0].target == 1.0 and s.bodies[0].density == 1.0
    on = [i for i, c in enumerate(s.vertex_constraints) if c == (0,)]
    assert sorted(on) == [0, 1, 2, 3]
    bottom = [e for e, c in enumerate(s.edge_constraints) if c == (0,)]
    assert len(bottom) == 4
    # the contact line runs counter-clockwise seen from above: the constraint energy
    # sum over its edges of integral w . dl (w linear: midpoint rule exact) is k * area
    k = -np.cos(np.radians(60.0))
    w = s.constraints[0].energy
    total = 0.0
    for e in bottom:
        a, b = s.vertices[s.edges[e]]
        total += np.dot(np.array(w(*(0.5 * (a + b)), np)), b - a)
    np.testing.assert_allclose(total, k * 1.0, rtol=4 * EPS)
    _check_oriented_manifold(s, closed=False)


def test_surface_of_revolution():
    R = 1.0
    t = np.linspace(-np.pi / 2, np.pi / 2, 17)
    r, z = R * np.cos(t), R * np.sin(t)
    r[[0, -1]] = 0.0
    s = shapes.surface_of_revolution(r, z, 32)
    assert tm.euler_characteristic(s) == 2 and len(s.bodies) == 1
    assert s.n_vertices == 15 * 32 + 2 and s.landmarks == {"axis_start": 0,
                                                           "axis_end": s.n_vertices - 1}
    _check_oriented_manifold(s, closed=True)
    assert 0 < s.body_volumes()[0] < 4 / 3 * np.pi
    c = _cylinder()
    assert tm.euler_characteristic(c) == 0 and not c.bodies
    assert c.fixed.sum() == 14 and c.edge_fixed.sum() == 14
    _check_oriented_manifold(c, closed=False)
    with pytest.raises(ValueError, match="only the curve's ends"):
        shapes.surface_of_revolution([0.0, 1.0, 0.0, 1.0, 0.0], [0, 1, 2, 3, 4], 8)
    with pytest.raises(ValueError, match="r\\[1\\] < 0"):
        shapes.surface_of_revolution([1.0, -1.0], [0.0, 1.0], 8)


def test_surface_of_revolution_volume_converges():
    """The revolved sphere's volume error falls by about 4 per halving of both spacings
    (order 2); measured ratios 3.92, 3.98 (bound 4 +- 0.1)."""
    R = 1.0
    errs = []
    for m in (8, 16, 32):
        t = np.linspace(-np.pi / 2, np.pi / 2, m + 1)
        r, z = R * np.cos(t), R * np.sin(t)
        r[[0, -1]] = 0.0
        errs.append(4 / 3 * np.pi - shapes.surface_of_revolution(r, z, 2 * m).body_volumes()[0])
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    np.testing.assert_allclose(ratios, 4.0, atol=0.1)
