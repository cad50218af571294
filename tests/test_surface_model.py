"""The surface model's data (lisfem.model.surface): validation, derived topology and the NumPy
geometry, against closed forms (a tetrahedron's volume and areas, a cube's volume in both
content fields)."""

import numpy as np
import pytest

from lisfem.model.surface import Surface, SurfaceBody

TETRA = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
# outward normals by the right-hand rule
TETRA_TRI = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]


def _tetra(**kw):
    return Surface.from_triangles(TETRA + 0.25, TETRA_TRI,
                                  bodies=(SurfaceBody("b", range(4), (1,) * 4, target=1 / 6),), **kw)


def test_tetrahedron_closed_forms():
    s = _tetra()
    assert (s.n_vertices, s.n_edges, s.n_facets) == (4, 6, 4)
    np.testing.assert_array_equal(s.facet_vertices, TETRA_TRI)
    areas = np.sort(s.facet_areas())
    np.testing.assert_allclose(areas, [0.5, 0.5, 0.5, np.sqrt(3) / 2], rtol=1e-15)
    np.testing.assert_allclose(s.body_volumes(), [1 / 6], rtol=1e-14)
    sym = _tetra(symmetric_content=True)
    np.testing.assert_allclose(sym.body_volumes(), [1 / 6], rtol=1e-14)


def test_cube_volume_both_fields():
    v = np.array([[x, y, z] for z in (0, 2) for y in (0, 1) for x in (0, 1)], float) - 0.3
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    tri = [t for a, b, c, d in quads for t in ([a, b, c], [a, c, d])]
    for sym in (False, True):
        s = Surface.from_triangles(v, tri, symmetric_content=sym,
                                   bodies=(SurfaceBody("b", range(12), (1,) * 12),))
        np.testing.assert_allclose(s.body_volumes(), [2.0], rtol=1e-14)
        np.testing.assert_allclose(s.total_area(), 10.0, rtol=1e-14)


def test_validation_names_the_fault():
    s = _tetra()
    with pytest.raises(ValueError, match="closed loop"):
        Surface(s.vertices, s.edges, s.facet_edges, -s.facet_signs * np.array([1, 1, -1]))
    with pytest.raises(ValueError, match="outside"):
        Surface(s.vertices, s.edges + 4, s.facet_edges, s.facet_signs)
    with pytest.raises(ValueError, match="finite"):
        Surface(s.vertices * np.nan, s.edges, s.facet_edges, s.facet_signs)
    with pytest.raises(ValueError, match="signs"):
        SurfaceBody("b", (0, 1), (1,))


def test_facet_formulas_numpy_and_jax_agree_with_closed_forms():
    from lisfem.model import facets
    from lisfem.runtime.kernels import jnp
    rng = np.random.default_rng(0)
    p = rng.normal(size=(3, 3))
    # area: half the cross product's norm; moment: integral z^2/2 n_z dA by the edge-midpoint
    # rule (exact for quadratics, an independent formula)
    n = 0.5 * np.cross(p[1] - p[0], p[2] - p[0])
    assert facets.area(*p) == pytest.approx(np.linalg.norm(n), rel=1e-15)
    mids = np.array([(p[0] + p[1]) / 2, (p[1] + p[2]) / 2, (p[2] + p[0]) / 2])
    assert facets.moment(*p) == pytest.approx(np.mean(mids[:, 2] ** 2 / 2) * n[2], rel=1e-13)
    for f in (facets.area, facets.content, facets.symmetric_content, facets.moment):
        assert float(f(*(jnp.asarray(q) for q in p))) == pytest.approx(float(f(*p)), rel=1e-14)
    # the edge integral of w = (-y, 0, 0) around the unit square's boundary is its area
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    w = lambda x, y, zz, xp: (-y, 0.0 * x, 0.0 * x)  # noqa: E731
    loop = sum(facets.edge_vector_integral(w, sq[i], sq[(i + 1) % 4]) for i in range(4))
    assert loop == pytest.approx(1.0, rel=1e-15)
