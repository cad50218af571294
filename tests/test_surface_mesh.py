"""Mesh control of the surface model (lisfem.mesh.triangles, lisfem.mesh.start_shapes): refine's
counts, topology and carried fields, projection of midpoints onto constraints against closed
forms (a plane's orthogonal projection, a sphere's radial one) and its facets against Surface
Evolver's; start shapes against their closed-form sizes, areas and volumes; equiangulation
against the empty-circumcircle property; averaging, collapses and thin-facet removal against
the volumes they keep and the validity of the surface they leave."""

import subprocess
from dataclasses import replace

import numpy as np
import pytest

from lisfem.mesh import start_shapes as shapes
from lisfem.mesh import triangles as tm
from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint

#: exact identities (no discretisation error: flat facets tiled, planes, radial projections) are
#: checked to this relative bound: about 45 units in the last place, above the round-off of the
#: sums of a few hundred terms on any machine (measured <= 1.5 eps) and far below any real defect
#: (a wrong split or flip changes a volume by 1e-4 or more here)
EXACT = 1e-14

TETRA = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
TETRA_TRI = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]        # outward normals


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
    np.testing.assert_allclose(n1[:F], n0 / 4, atol=EXACT * np.abs(n0).max())


@pytest.mark.parametrize("symmetric", [False, True])
def test_refine_keeps_flat_volumes_and_area(symmetric):
    """Flat facets, no constraint: the children tile each parent, so volumes and areas are
    unchanged up to round-off (measured <= 1 eps relative; bound EXACT)."""
    for s in (replace(shapes.crude_cube(1.5), symmetric_content=symmetric),
              replace(_perturbed_icosahedron(), symmetric_content=symmetric)):
        r = tm.refine(tm.refine(s))
        np.testing.assert_allclose(r.body_volumes(), s.body_volumes(), rtol=EXACT, atol=0)
        np.testing.assert_allclose(r.total_area(), s.total_area(), rtol=EXACT, atol=0)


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
    np.testing.assert_allclose(r.body_volumes(), s.body_volumes(), rtol=EXACT)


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
    (for a plane, one Newton step is exact; measured error <= 0.5 eps, bound EXACT)."""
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
        np.testing.assert_allclose(got, expect, atol=EXACT)
        assert abs(n @ got - 1.0) <= EXACT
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
    (measured: positions within 1 eps R, |f| <= 1.5 eps R^2; bounds EXACT); the edges made
    inside facets whose three edges are on the sphere carry it, so deeper levels stay on it."""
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
                                   atol=EXACT * R)
        f = np.sum(r.vertices ** 2, axis=1) - R * R
        assert np.abs(f).max() <= EXACT * R * R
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
        np.testing.assert_allclose(z, level if moved else 1.0, atol=EXACT)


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
    with pytest.raises(ValueError, match="edge indices outside"):
        tm.refine(s, edges=[s.n_edges])
    # two copies of one plane: dependent gradients (fine where the midpoints are on it already,
    # an error where they must move); a formula that is NaN there: not finite
    twice = (plane, SurfaceConstraint("p again", lambda x, y, z, xp: 2.0 * z - 2.0))
    ec2 = tuple((0, 1) if c else () for c in ec)
    r2 = tm.refine(replace(s, constraints=twice, edge_constraints=ec2))
    np.testing.assert_array_equal(r2.vertices[s.n_vertices + np.array(top), 2], 1.0)
    twice = (SurfaceConstraint("q", lambda x, y, z, xp: z - 1.5),
             SurfaceConstraint("q again", lambda x, y, z, xp: 2.0 * z - 3.0))
    with pytest.raises(ValueError, match=r"midpoint of edge \d+: the gradients .* dependent"):
        tm.refine(replace(s, constraints=twice, edge_constraints=ec2))
    nan = SurfaceConstraint("root", lambda x, y, z, xp: xp.sqrt(z - 5.0))
    with pytest.raises(ValueError, match=r"midpoint of edge \d+: .*'root'.* not finite"):
        tm.refine(replace(s, constraints=(nan,), edge_constraints=ec))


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
    np.testing.assert_allclose(r.body_volumes(), [1.0], rtol=EXACT)
    np.testing.assert_allclose(r.total_area(), 6.0, rtol=EXACT)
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
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 2.0, rtol=EXACT)
    edge = 4.0 * 2.0 / np.sqrt(10 + 2 * np.sqrt(5))     # edge of the icosahedron of radius 2
    np.testing.assert_allclose(tm.edge_lengths(s), edge, rtol=EXACT)
    np.testing.assert_allclose(s.body_volumes(), [5 / 12 * (3 + np.sqrt(5)) * edge ** 3],
                               rtol=EXACT)
    assert np.all(np.einsum("fi,fi->f", s.facet_normals(),
                            s.vertices[s.facet_vertices].mean(axis=1)) > 0)
    _check_oriented_manifold(s, closed=True)
    for level in (1, 2):
        t = shapes.icosphere(level, 2.0)
        assert t.n_vertices == 10 * 4 ** level + 2 and t.n_facets == 20 * 4 ** level
        np.testing.assert_allclose(np.linalg.norm(t.vertices, axis=1), 2.0, rtol=EXACT)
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
    np.testing.assert_allclose(s.body_volumes(), [8.0], rtol=EXACT)
    np.testing.assert_allclose(s.total_area(), 24.0, rtol=EXACT)
    out = np.einsum("fi,fi->f", s.facet_normals(),
                    s.vertices[s.facet_vertices].mean(axis=1) - 1.0)
    assert np.all(out > 0)
    _check_oriented_manifold(s, closed=True)
    assert s.bodies[0].signs == (1,) * 24


def test_open_cube_is_mounds_start():
    s = shapes.open_cube(1.0, angle_deg=60.0)
    assert (s.n_vertices, s.n_edges, s.n_facets) == (13, 32, 20)
    np.testing.assert_allclose(s.body_volumes(), [1.0], rtol=EXACT)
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
    np.testing.assert_allclose(total, k * 1.0, rtol=EXACT)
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


# --- equiangulation ---------------------------------------------------------------------------


def _perturbed_square(n=8, seed=0, amount=0.4):
    """The unit square as an n x n grid cut by one diagonal each, interior vertices moved in the
    plane by up to ``amount`` spacings, side vertices along their side."""
    h = 1.0 / n
    ij = [(i, j) for j in range(n + 1) for i in range(n + 1)]
    v = np.array([(i * h, j * h, 0.0) for i, j in ij])
    rng = np.random.default_rng(seed)
    d = amount * h * rng.uniform(-1, 1, (len(v), 2))
    for k, (i, j) in enumerate(ij):
        v[k, 0] += d[k, 0] if 0 < i < n else 0.0
        v[k, 1] += d[k, 1] if 0 < j < n else 0.0
    idx = np.arange(len(v)).reshape(n + 1, n + 1)
    tri = []
    for j in range(n):
        for i in range(n):
            a, b, c, e = idx[j, i], idx[j, i + 1], idx[j + 1, i + 1], idx[j + 1, i]
            tri += [(a, b, c), (a, c, e)]
    return Surface.from_triangles(v, tri)


def _empty_circumcircles(s: Surface):
    """Every vertex is outside (or on, to 1e-9) every facet's circumcircle (planar, z = 0): the
    Delaunay property itself, checked apart from the angle criterion equiangulate uses."""
    p = s.vertices[:, :2]
    for a, b, c in s.facet_vertices:
        A, B, C = p[a], p[b], p[c]
        d = 2 * (A[0] * (B[1] - C[1]) + B[0] * (C[1] - A[1]) + C[0] * (A[1] - B[1]))
        ux = ((A @ A) * (B[1] - C[1]) + (B @ B) * (C[1] - A[1]) + (C @ C) * (A[1] - B[1])) / d
        uy = ((A @ A) * (C[0] - B[0]) + (B @ B) * (A[0] - C[0]) + (C @ C) * (B[0] - A[0])) / d
        r = np.hypot(*(A - (ux, uy)))
        dist = np.hypot(p[:, 0] - ux, p[:, 1] - uy)
        assert np.all(dist >= r * (1 - 1e-9)), f"facet {(a, b, c)}: a vertex in its circumcircle"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_equiangulate_reaches_delaunay_on_a_plane(seed):
    s = _perturbed_square(seed=seed)
    assert tm.delaunay_defects(s)          # the perturbed grid is not Delaunay
    r, flips = tm.equiangulate(s)
    assert flips > 0 and tm.delaunay_defects(r) == []
    _empty_circumcircles(r)
    assert (r.n_vertices, r.n_edges, r.n_facets) == (s.n_vertices, s.n_edges, s.n_facets)
    _check_oriented_manifold(r, closed=False)
    assert np.all(r.facet_normals()[:, 2] > 0)             # no facet folded over
    np.testing.assert_allclose(r.total_area(), 1.0, rtol=EXACT)
    assert tm.equiangulate(r)[1] == 0                       # idempotent
    assert min(tm.facet_angles(r).min(axis=1)) >= min(tm.facet_angles(s).min(axis=1))


def _locked_cube(seed=4):
    """The crude cube refined twice, its vertices inside each face moved within the face, the
    edges along the cube's 12 edges fixed (so every allowed flip is coplanar)."""
    s = tm.refine(tm.refine(shapes.crude_cube(1.0)))
    v = s.vertices.copy()
    rng = np.random.default_rng(seed)
    on_side = np.isclose(v, 0.0) | np.isclose(v, 1.0)
    inside = on_side.sum(axis=1) == 1
    move = 0.04 * rng.uniform(-1, 1, v.shape)
    v[inside] += np.where(on_side[inside], 0.0, move[inside])
    rim = (on_side.sum(axis=1) >= 2)[s.edges].all(axis=1)
    return replace(s.with_vertices(v), edge_fixed=rim), rim


def test_equiangulate_cube_keeps_volume_and_locked_edges():
    s, rim = _locked_cube()
    r, flips = tm.equiangulate(s)
    assert flips > 0
    np.testing.assert_array_equal(r.edges[rim], s.edges[rim])
    np.testing.assert_allclose(r.body_volumes(), [1.0], rtol=EXACT)
    np.testing.assert_allclose(r.total_area(), 6.0, rtol=EXACT)
    _check_oriented_manifold(r, closed=True)
    free = [e for e in tm.delaunay_defects(r) if not r.edge_fixed[e]]
    assert free == []
    # constrained and no_refine edges are not flipped either
    c = SurfaceConstraint("any", lambda x, y, z, xp: z)
    for kw in ({"edge_no_refine": np.ones(s.n_edges, bool)},
               {"constraints": (c,), "edge_constraints": ((0,),) * s.n_edges}):
        assert tm.equiangulate(replace(s, **kw))[1] == 0


def test_equiangulate_between_bodies():
    """Two unit cubes sharing the face x = 1 (a wall in both bodies, opposite signs): edges on
    the wall's rim are on three facets and facets on the wall are in other bodies than their
    neighbours, so no flip crosses them; with the boxes' edges fixed every flip is coplanar and
    the volumes stay 1 and 1."""
    a, ta = shapes._quads_to_triangles(1.0, shapes._FACES.values())
    b = a + [1.0, 0.0, 0.0]
    v = np.concatenate([a, b])
    tb = ta + len(a)
    # merge b's vertices that coincide with a's
    key = {tuple(x): i for i, x in enumerate(a.tolist())}
    remap = np.array([key.get(tuple(x), len(a) + i) for i, x in enumerate(b.tolist())])
    tb = remap[tb - len(a)]
    # drop b's copy of the shared face (its "left" face, x = 1), oriented into body b
    left = list(shapes._FACES).index("left")
    keep_b = [k for k in range(len(tb)) if k // 4 != left]
    tri = np.concatenate([ta, tb[keep_b]])
    used = np.unique(tri)
    new = -np.ones(len(v), np.int64)
    new[used] = np.arange(len(used))
    right = list(shapes._FACES).index("right")
    wall = list(range(4 * right, 4 * right + 4))
    body_a = SurfaceBody("a", range(len(ta)), (1,) * len(ta))
    rest = list(range(len(ta), len(tri)))
    body_b = SurfaceBody("b", wall + rest, [-1] * 4 + [1] * len(rest))
    s = Surface.from_triangles(v[used], new[tri], bodies=(body_a, body_b))
    np.testing.assert_allclose(s.body_volumes(), [1.0, 1.0], rtol=EXACT)
    s = tm.refine(tm.refine(s))
    rng = np.random.default_rng(7)
    x = s.vertices.copy()
    face = (np.isclose(x, 0) | np.isclose(x, 1) | np.isclose(x, 2))
    inside = face.sum(axis=1) == 1
    x[inside] += np.where(face[inside], 0.0, 0.04 * rng.uniform(-1, 1, (inside.sum(), 3)))
    rim = (face.sum(axis=1) >= 2)[s.edges].all(axis=1)      # the boxes' edges: fixed
    s = replace(s.with_vertices(x), edge_fixed=rim)
    r, flips = tm.equiangulate(s)
    assert flips > 0
    np.testing.assert_allclose(r.body_volumes(), [1.0, 1.0], rtol=EXACT)
    triple = np.array([len(u) == 3 for u in tm.edge_facets(s)])
    assert triple.sum() == 4 * 4
    np.testing.assert_array_equal(r.edges[triple], s.edges[triple])
    for b0, b1 in zip(s.bodies, r.bodies):
        assert b0.facets == b1.facets and b0.signs == b1.signs


def test_equiangulate_keeps_edges_between_body_sets():
    """A second body holding the facets with centroid x < 0.5: the edges between its facets and
    the others are not flipped (some of them fail the Delaunay test, so the rule is what keeps
    them), and both bodies' lists stay valid."""
    s, _ = _locked_cube()
    c = s.vertices[s.facet_vertices].mean(axis=1)
    half = tuple(np.flatnonzero(c[:, 0] < 0.5).tolist())
    s = replace(s, bodies=s.bodies + (SurfaceBody("half", half, (1,) * len(half)),))
    member = np.zeros(s.n_facets, bool)
    member[list(half)] = True
    border = [e for e, u in enumerate(tm.edge_facets(s))
              if len(u) == 2 and member[u[0][0]] != member[u[1][0]] and not s.edge_fixed[e]]
    r, flips = tm.equiangulate(s)
    assert flips > 0
    np.testing.assert_array_equal(r.edges[border], s.edges[border])
    assert set(border) & set(tm.delaunay_defects(r))
    np.testing.assert_allclose(r.body_volumes()[0], 1.0, rtol=EXACT)
    assert r.bodies[1].facets == half


# --- vertex averaging and short edges ---------------------------------------------------------


def _rough_sphere(level=2, seed=5, amount=0.3):
    """An icosphere with every vertex moved along the sphere by up to ``amount`` spacings."""
    s = shapes.icosphere(level)
    rng = np.random.default_rng(seed)
    h = tm.edge_lengths(s).mean()
    x = s.vertices + amount * h * rng.uniform(-1, 1, s.vertices.shape)
    return s.with_vertices(x / np.linalg.norm(x, axis=1, keepdims=True))


def test_average_vertices_keeps_volumes_and_improves_quality():
    """Volumes exactly (round-off: measured 0 to 1 eps relative, bound EXACT over 5 passes);
    mean facet quality 0.882 -> 0.994 and the smallest angle 17.9 -> 52.7 degrees (measured;
    bounds 0.98 and 45)."""
    s = _rough_sphere()
    r = s
    for _ in range(5):
        r = tm.average_vertices(r)
    np.testing.assert_allclose(r.body_volumes(), s.body_volumes(), rtol=EXACT)
    assert tm.facet_quality(s).mean() < 0.9 and tm.min_angle_deg(s) < 20.0
    assert tm.facet_quality(r).mean() > 0.98 and tm.min_angle_deg(r) > 45.0
    np.testing.assert_array_equal(r.facet_edges, s.facet_edges)


def test_average_vertices_keeps_constrained_fixed_and_border_vertices():
    o = tm.refine(tm.refine(shapes.open_cube()))
    rng = np.random.default_rng(2)
    x = o.vertices + 0.03 * rng.uniform(-1, 1, o.vertices.shape)
    on = np.array([bool(c) for c in o.vertex_constraints])
    x[on, 2] = 0.0
    top = np.flatnonzero(np.isclose(o.vertices[:, 2], 1.0))[:3]
    fixed = np.zeros(o.n_vertices, bool)
    fixed[top] = True
    o = replace(o.with_vertices(x), fixed=fixed)
    r = tm.average_vertices(o)
    np.testing.assert_array_equal(r.vertices[on], o.vertices[on])
    np.testing.assert_array_equal(r.vertices[fixed], o.vertices[fixed])
    moved = np.any(r.vertices != o.vertices, axis=1)
    assert moved.sum() > 0.5 * (~on & ~fixed).sum()
    np.testing.assert_allclose(r.body_volumes(), o.body_volumes(), rtol=EXACT)
    # a vertex on the border between two interfaces does not move either
    iface = (o.vertices[o.facet_vertices].mean(axis=1)[:, 0] < 0.5).astype(int)
    two = replace(o, facet_interface=iface, interface_names=("a", "b"))
    border = np.zeros(o.n_vertices, bool)
    for e, u in enumerate(tm.edge_facets(two)):
        if len(u) == 2 and iface[u[0][0]] != iface[u[1][0]]:
            border[two.edges[e]] = True
    r2 = tm.average_vertices(two)
    assert border.sum() > 0
    np.testing.assert_array_equal(r2.vertices[border], o.vertices[border])


def _short_edged_sphere():
    """An icosphere (level 2) with 6 vertices pulled to 10 % of the way to a neighbour, the
    edges chosen far apart (no two share a facet's vertex)."""
    s = shapes.icosphere(2)
    x = s.vertices.copy()
    taken: set = set()
    chosen = 0
    for a, b in s.edges.tolist():
        near = {w for f in s.facet_vertices if a in f or b in f for w in f}
        if chosen < 6 and not near & taken:
            taken |= near
            x[a] = x[b] + 0.1 * (x[a] - x[b])
            chosen += 1
    return s.with_vertices(x)


def test_delete_short_edges_keeps_a_valid_closed_surface():
    s = _short_edged_sphere()
    h = tm.edge_lengths(s)
    assert np.count_nonzero(h < 0.05) == 6
    r, n = tm.delete_short_edges(s, 0.05)
    assert n == 6
    assert (r.n_vertices, r.n_edges, r.n_facets) == (s.n_vertices - n, s.n_edges - 3 * n,
                                                     s.n_facets - 2 * n)
    assert tm.euler_characteristic(r) == 2
    _check_oriented_manifold(r, closed=True)
    assert tm.edge_lengths(r).min() >= 0.05
    assert sorted(r.bodies[0].facets) == list(range(r.n_facets))
    assert r.body_volumes()[0] > 0.9 * s.body_volumes()[0]
    # a fixed end stays where it is; both ends fixed: not collapsed
    a, b = s.edges[0]
    fx = np.zeros(s.n_vertices, bool)
    fx[a] = True
    r1, _ = tm.delete_short_edges(replace(s, fixed=fx, landmarks={"pin": int(a), "gone": int(b)}),
                                  0.05)
    pin = r1.landmarks["pin"]
    np.testing.assert_array_equal(r1.vertices[pin], s.vertices[a])
    assert r1.fixed[pin] and r1.fixed.sum() == 1 and r1.landmarks["gone"] == pin
    fx[b] = True
    r2, _ = tm.delete_short_edges(replace(s, fixed=fx), 0.05)
    assert np.all(np.any(np.all(np.isclose(r2.vertices[:, None], s.vertices[[a, b]]), axis=2),
                         axis=0))
    with pytest.raises(ValueError, match="length must be positive"):
        tm.delete_short_edges(s, 0.0)


def test_delete_short_edges_refuses_non_manifold_collapses():
    """Collapsing everything on an icosahedron stops at a valid closed surface (a tetrahedron
    cannot lose an edge): never a non-manifold edge, a duplicate or a folded facet."""
    s = shapes.icosahedron(1.0)
    r, n = tm.delete_short_edges(s, 10.0)
    assert n == 8 and r.n_vertices == 4
    assert tm.euler_characteristic(r) == 2
    _check_oriented_manifold(r, closed=True)
    assert len({frozenset(t) for t in r.facet_vertices.tolist()}) == r.n_facets
    t = Surface.from_triangles(TETRA, TETRA_TRI)
    assert tm.delete_short_edges(t, 10.0)[1] == 0



def test_remove_thin_facets():
    """The six short edges of the sphere above make twelve thin facets (area 0.0036 against a
    mean of 0.038): six collapses remove them all, each the thin facet's shortest edge, so the
    result is the one delete_short_edges gives."""
    s = _short_edged_sphere()
    bound = 0.2 * s.facet_areas().mean()
    assert np.count_nonzero(s.facet_areas() < bound) == 12
    r, n = tm.remove_thin_facets(s, bound)
    assert n == 6 and r.facet_areas().min() >= bound
    assert tm.euler_characteristic(r) == 2
    _check_oriented_manifold(r, closed=True)
    t, _ = tm.delete_short_edges(s, 0.05)
    assert _oriented_set(r.vertices[r.facet_vertices]) == _oriented_set(t.vertices[t.facet_vertices])
    assert tm.remove_thin_facets(r, bound)[1] == 0
    with pytest.raises(ValueError, match="area must be positive"):
        tm.remove_thin_facets(s, -1.0)


def test_delete_short_edges_on_a_contact_line():
    """Short edges of the open cube's contact line (z = 0): the merged vertex stays on the
    constraint, the contact line stays a closed loop of constrained edges."""
    o = tm.refine(shapes.open_cube())
    x = o.vertices.copy()
    line = [e for e, c in enumerate(o.edge_constraints) if c]
    a, b = o.edges[line[0]]
    x[a] = x[b] + 0.05 * (x[a] - x[b])
    o = o.with_vertices(x)
    r, n = tm.delete_short_edges(o, 0.1)
    assert n >= 1
    _check_oriented_manifold(r, closed=False)
    on = [v for v, c in enumerate(r.vertex_constraints) if c]
    np.testing.assert_array_equal(r.vertices[on, 2], 0.0)
    line_r = [e for e, c in enumerate(r.edge_constraints) if c]
    assert len(line_r) == len(line) - 1
    ends = np.bincount(r.edges[line_r].ravel(), minlength=r.n_vertices)
    assert set(ends[on]) == {2}


# --- against Surface Evolver ------------------------------------------------------------------

_FACETS_CMD = ('foreach facet ff do printf "F %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g '
               '%.17g\\n", ff.vertex[1].x, ff.vertex[1].y, ff.vertex[1].z, ff.vertex[2].x, '
               'ff.vertex[2].y, ff.vertex[2].z, ff.vertex[3].x, ff.vertex[3].y, ff.vertex[3].z;')

_DROP_FE = """constraint 1
formula: z = 0

vertices
1 0 0 0 constraint 1
2 1 0 0 constraint 1
3 1 1 0 constraint 1
4 0 1 0 constraint 1
5 0 0 1
6 1 0 1
7 1 1 1
8 0 1 1

edges
1 1 2 constraint 1
2 2 3 constraint 1
3 3 4 constraint 1
4 4 1 constraint 1
5 5 6
6 6 7
7 7 8
8 8 5
9 1 5
10 2 6
11 3 7
12 4 8

faces
1 1 10 -5 -9
2 2 11 -6 -10
3 3 12 -7 -11
4 4 9 -8 -12
5 5 6 7 8

bodies
1 1 2 3 4 5 volume 1
"""

_TET_V = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.2, 0.4, 1.5]]
_TET_E = [[0, 1], [1, 2], [2, 0], [0, 3], [1, 3], [2, 3]]
_TET_F = [[-3, -2, -1], [1, 5, -4], [2, 6, -5], [3, 4, -6]]      # Surface Evolver's numbering


def _tet_fe():
    v = "\n".join(f"{i + 1} {x} {y} {z}" for i, (x, y, z) in enumerate(_TET_V))
    e = "\n".join(f"{i + 1} {a + 1} {b + 1}" for i, (a, b) in enumerate(_TET_E))
    f = "\n".join(f"{i + 1} " + " ".join(map(str, r)) for i, r in enumerate(_TET_F))
    return f"vertices\n{v}\n\nedges\n{e}\n\nfaces\n{f}\n\nbodies\n1 1 2 3 4\n"


def _tet_surface():
    fe = [[abs(k) - 1 for k in r] for r in _TET_F]
    fs = [[1 if k > 0 else -1 for k in r] for r in _TET_F]
    return Surface(vertices=_TET_V, edges=_TET_E, facet_edges=fe, facet_signs=fs,
                   bodies=(SurfaceBody("1", range(4), (1,) * 4),))


def _oriented_set(triples):
    """Facets as point triples, each rotated to start at its smallest point (orientation kept),
    coordinates rounded to 1e-12 (they are exact dyadic rationals or sums of the inputs)."""
    out = set()
    for t in triples:
        t = [tuple(np.round(np.asarray(p, float), 12) + 0.0) for p in t]
        k = min(range(3), key=lambda i: t[i])
        out.add(tuple(t[k:] + t[:k]))
    return out


def _evolver_facets(tmp_path, name, text, commands):
    path = tmp_path / name
    path.write_text(text)
    out = subprocess.run(["evolver", "-p1", str(path)], input=commands + "\n" + _FACETS_CMD
                         + "\nq\n", capture_output=True, text=True, timeout=120).stdout
    rows = [np.array(line.split()[1:], float).reshape(3, 3) for line in out.splitlines()
            if line.startswith("F ")]
    assert rows, f"Surface Evolver printed no facets:\n{out[-2000:]}"
    return _oriented_set(rows)


@pytest.mark.evolver
def test_refine_matches_surface_evolver(tmp_path):
    """The same facets, with the same orientation, as Surface Evolver's `r` and `refine edges
    where ...`: mound's drop (contact line first, then everything: splits 1 -> 2 and 1 -> 4) and
    a tetrahedron with each pair of one facet's edges refined (1 -> 3 and twice 1 -> 2)."""
    o = shapes.open_cube()
    on = np.flatnonzero([bool(c) for c in o.edge_constraints])
    ours = tm.refine(tm.refine(o, edges=on))
    se = _evolver_facets(tmp_path, "drop.fe", _DROP_FE,
                         "refine edges where on_constraint 1;\nr;")
    assert _oriented_set(ours.vertices[ours.facet_vertices]) == se
    t = _tet_surface()
    for pair in ((0, 1), (1, 2), (0, 2)):
        ours = tm.refine(t, edges=list(pair))
        se = _evolver_facets(tmp_path, "tet.fe", _tet_fe(),
                             f"refine edges where id == {pair[0] + 1} or id == {pair[1] + 1};")
        assert ours.n_facets == 8
        assert _oriented_set(ours.vertices[ours.facet_vertices]) == se, pair


def _revolved_polygon(r, z, n):
    """Area and volume of the curve revolved into n-gon frustums: each band between rings of
    radii r1, r2 a distance dz apart is n isosceles trapezoids (parallel sides 2 r sin(pi/n),
    height sqrt(dz^2 + (r2 - r1)^2 cos^2(pi/n))) bounding a frustum of n-gon sections
    (areas (n/2) r^2 sin(2 pi/n))."""
    r, z = np.asarray(r, float), np.asarray(z, float)
    r1, r2, dz = r[:-1], r[1:], np.diff(z)
    c, sn = np.cos(np.pi / n), np.sin(np.pi / n)
    area = np.sum(n * (r1 + r2) * sn * np.sqrt(dz ** 2 + (r2 - r1) ** 2 * c ** 2))
    volume = np.sum(dz / 3 * 0.5 * n * np.sin(2 * np.pi / n) * (r1 ** 2 + r1 * r2 + r2 ** 2))
    return area, volume


@pytest.mark.parametrize("n", [5, 12, 33])
def test_surface_of_revolution_is_the_revolved_polygon(n):
    """The triangles between two rings are planar trapezoids cut in two, so the revolved mesh's
    area and volume are those of the n-gon frustums exactly (closed form above)."""
    t = np.linspace(-np.pi / 2, np.pi / 2, 11)
    r, z = 1.3 * np.cos(t) * (1 + 0.2 * np.sin(3 * t)), 1.3 * np.sin(t)
    r[[0, -1]] = 0.0
    s = shapes.surface_of_revolution(r, z, n)
    area, volume = _revolved_polygon(r, z, n)
    np.testing.assert_allclose(s.total_area(), area, rtol=EXACT)
    np.testing.assert_allclose(s.body_volumes(), [volume], rtol=EXACT)
    zc = np.linspace(-0.5, 0.5, 7)
    c = shapes.surface_of_revolution(np.cosh(zc), zc, n)
    np.testing.assert_allclose(c.total_area(), _revolved_polygon(np.cosh(zc), zc, n)[0],
                               rtol=EXACT)


def test_refine_skinny():
    """The perturbed square's facets below 25 degrees have their longest edge split: the only
    new vertices are those edges' midpoints, the area is kept exactly."""
    s = _perturbed_square(seed=1)
    ang = np.degrees(tm.facet_angles(s))
    skinny = ang.min(axis=1) < 25.0
    assert skinny.sum() > 3
    p = s.vertices[s.facet_vertices]
    sides = np.stack([np.linalg.norm(p[:, (k + 1) % 3] - p[:, k], axis=1) for k in range(3)], 1)
    longest = {int(s.facet_edges[f, np.argmax(sides[f])]) for f in np.flatnonzero(skinny)}
    r = tm.refine_skinny(s, 25.0)
    assert r.n_vertices == s.n_vertices + len(longest)
    mids = 0.5 * (s.vertices[s.edges[sorted(longest), 0]] + s.vertices[s.edges[sorted(longest), 1]])
    np.testing.assert_array_equal(r.vertices[s.n_vertices:], mids)
    np.testing.assert_allclose(r.total_area(), 1.0, rtol=EXACT)
    _check_oriented_manifold(r, closed=False)
    assert tm.refine_skinny(s, 1.0).n_vertices == s.n_vertices      # nothing below 1 degree
    with pytest.raises(ValueError, match="min_angle_deg"):
        tm.refine_skinny(s, 75.0)
