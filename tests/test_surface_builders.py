"""The surface model's ring builders (lisfem.exact.surface_builders): the bridge between two
rings and the pendant drop, as triangulated surfaces.

Checked against what does not come from the surface solver: the rings' geometry (the circle,
the lid's content ``H`` times the ring polygon's area, both in closed form), the exact
catenoid (:func:`lisfem.exact.reference.catenoid_bridge`: its area, pressure 0, observed order
2 of the area's error, the error bar covering the exact area) and, cross-model, the
axisymmetric model's converged bridge at the same volume (within both error bars).
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.exact import catalogue, reference
from lisfem.mesh.triangles import refine
from lisfem.model.validation import InputError

NECK = 0.8                              # the thick (stable) catenoid through rings of radius 1
CAT = reference.catenoid_bridge(NECK)   # separation 1.10904, volume 2.62289, area 6.55722


def polygon_area(n, radius=1.0):
    return 0.5 * n * radius * radius * math.sin(2 * math.pi / n)


def ring_vertices(s):
    return np.flatnonzero(np.array([bool(c) for c in s.vertex_constraints]))


def lid_content(s):
    """``integral z dx dy`` over the lid's facets (flat facets: mean z times projected area)."""
    p = s.vertices[s.facet_vertices[s.facet_fixed]]
    nz = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] / 2
    return float(np.sum(p[:, :, 2].mean(axis=1) * nz))


def test_bridge_start_rings_lid_and_volume():
    s = catalogue.liquid_bridge("surface", volume=2.0, separation=1.5, radius=1.2)
    n = 8
    ring = ring_vertices(s)
    assert len(ring) == 3 * n                                   # bottom, top, the lid's top
    assert np.all(s.fixed[ring])
    rr = np.hypot(s.vertices[ring, 0], s.vertices[ring, 1])
    assert np.allclose(rr, 1.2, rtol=0, atol=1e-12)
    lid = np.flatnonzero(s.facet_fixed)
    assert len(lid) == n and np.all(s.facet_tension[lid] == 0)
    assert np.all(s.fixed[np.unique(s.facet_vertices[lid])])
    assert lid_content(s) == pytest.approx(1.5 * polygon_area(n, 1.2), rel=1e-12)
    # a straight tube of the n-gon's cross-section: content = H * polygon area (lid: the same)
    assert s.body_volumes()[0] == pytest.approx(1.5 * polygon_area(n, 1.2), rel=1e-12)
    assert s.bodies[0].target == 2.0 and s.metadata["refinements"] == 3


def test_bridge_refinement_puts_ring_midpoints_on_the_circle():
    s = catalogue.liquid_bridge("surface", volume=2.0, separation=1.0)
    for level in range(1, 3):
        s = refine(s)
        n = 8 * 2 ** level
        ring = ring_vertices(s)
        assert len(ring) == 3 * n and np.all(s.fixed[ring])
        rr = np.hypot(s.vertices[ring, 0], s.vertices[ring, 1])
        assert np.max(np.abs(rr - 1.0)) < 1e-12
        z = s.vertices[ring, 2]
        assert np.all((np.abs(z) < 1e-12) | (np.abs(z - 1.0) < 1e-12))
        # the lid stays flat and holds H times the refined ring polygon's area
        assert lid_content(s) == pytest.approx(1.0 * polygon_area(n), rel=1e-12)


def test_surface_builders_refuse_bad_input():
    with pytest.raises(InputError, match="separation"):
        catalogue.liquid_bridge("surface", volume=1.0, separation=-1.0)
    with pytest.raises(InputError, match="volume"):
        catalogue.liquid_bridge("surface", volume=0.0, separation=1.0)
    with pytest.raises(InputError, match="n_azimuth"):
        from lisfem.exact.surface_builders import liquid_bridge
        liquid_bridge(volume=1.0, separation=1.0, n_azimuth=2)
    with pytest.raises(ValueError, match="linear"):
        catalogue.liquid_bridge("surface", volume=1.0, separation=1.0, element="arc")
    with pytest.raises(InputError, match="Bond"):
        catalogue.pendant_drop("surface", bond=-1.0)


def test_pendant_start_is_the_cap_through_the_ring():
    s = catalogue.pendant_drop("surface", bond=0.5, volume=1.0)
    ring = ring_vertices(s)
    assert len(ring) == 8 and np.all(s.fixed[ring])
    assert np.allclose(s.vertices[ring, 2], 0.0, atol=1e-12)
    assert s.vertices[s.landmarks["apex"], 2] < 0
    assert s.gravity == 0.5 and s.bodies[0].density == 1.0
    # the coarse polyhedron inscribed in the cap holds less than the cap
    assert 0.5 < s.body_volumes()[0] < 1.0


@pytest.mark.slow
def test_catenoid_area_order_two_and_error_bar():
    """The bridge at the catenoid's volume: levels of 40 .. 2,560 facets (lid included),
    measured E/A - 1 = -1.56e-2, -4.80e-3, -1.25e-3, -3.15e-4 (order 1.99 on the last pair);
    solve_with_error 6.5571954 +- 9.4e-5, the exact 6.5572214 (true error 2.6e-5: the bar 3.61
    times it, the extrapolants' order 4.23; 7.5 times before the order-4 bar,
    accuracy.surface_levels.ORDER_ABOVE_MARGIN), pressure -4.0e-5 +- 4.5e-4 (exact 0); the
    same numbers under LISFEM_PERTURB=1e-13:1."""
    s = catalogue.liquid_bridge("surface", volume=CAT.volume, separation=CAT.separation)
    est = lisfem.solve_with_error(s)
    sol = est.solution
    assert sol.success, sol.message
    err = [lv["energy"] / CAT.area - 1 for lv in sol.levels]
    assert len(err) == 4 and all(e < 0 for e in err)        # inscribed rings: below the exact
    order = math.log2(err[-2] / err[-1])
    assert abs(order - 2.0) < 0.05                           # measured 1.986
    assert all(lv["min_reduced_eigenvalue"] > 0 for lv in sol.levels)
    best, bar = est.best("energy"), est.error("energy")
    true = abs(best - CAT.area)
    assert 3.0 * true < bar < 4.3 * true                     # measured: bar 3.61 x the error
    assert abs(est.best("pressure_bridge")) <= est.error("pressure_bridge")
    assert est.error("pressure_bridge") < 2e-3               # measured 4.5e-4


@pytest.mark.slow
def test_bridge_cross_model_against_axisymmetric():
    """The bridge at volume 2.4 (pressure -0.18) between the catenoid's rings: the surface
    model's extrapolated area 6.5783251 +- 6.3e-5 and pressure -0.1815995 +- 8.1e-5 against the
    axisymmetric model's 6.578344063 +- 6.6e-10 and -0.1815769 +- 3.8e-10 (differences
    1.9e-5 and 2.3e-5: the bars 3.32 and 3.58 times them, the extrapolants' orders 4.12 and
    3.83; 7 and 6.5 times before the order-4 bar)."""
    V, H = 2.4, CAT.separation
    ax = lisfem.solve_with_error(catalogue.liquid_bridge("axisymmetric", volume=V,
                                                         separation=H), accuracy=1e-8)
    su = lisfem.solve_with_error(catalogue.liquid_bridge("surface", volume=V, separation=H))
    assert ax.solution.success and su.solution.success, su.solution.message
    for name in ("energy", "pressure_bridge"):
        diff = abs(su.best(name) - ax.best(name))
        bars = su.error(name) + ax.error(name)
        assert diff <= bars, (name, diff, bars)
        assert 2.7 * diff < bars < 4.3 * diff                # measured: 3.32 and 3.58 x


@pytest.mark.slow
def test_pendant_drop_cross_model_against_axisymmetric():
    """The pendant drop at bond 0.5, volume 1 (gravity, the ring pinned): levels of 40 ..
    2,560 facets, 8-9 Newton iterations each, no flips, E/E_axi - 1 = -2.59e-2 .. -5.08e-4
    (order 1.99 on the last pair); the surface model's 4.0746574 +- 8.1e-5 and pressure
    1.5338395 +- 3.1e-5 against the axisymmetric 4.074684079 +- 9.2e-10 and 1.533848240 +-
    1.6e-9 (differences 2.7e-5 and 8.7e-6: the bars 3.03 and 3.50 times them, the
    extrapolants' orders 4.01 and 3.72; 6.3 times the energy's before the order-4 bar)."""
    B, V = 0.5, 1.0
    ax = lisfem.solve_with_error(catalogue.pendant_drop("axisymmetric", bond=B, volume=V),
                                 accuracy=1e-8)
    su = lisfem.solve_with_error(catalogue.pendant_drop("surface", bond=B, volume=V))
    assert ax.solution.success and su.solution.success, su.solution.message
    levels = su.solution.levels
    assert all(lv["min_reduced_eigenvalue"] > 0 for lv in levels)
    err = [lv["energy"] / ax.best("energy") - 1 for lv in levels]
    assert abs(math.log2(err[-2] / err[-1]) - 2.0) < 0.05     # measured 1.986
    for name in ("energy", "pressure_drop"):
        diff = abs(su.best(name) - ax.best(name))
        bars = su.error(name) + ax.error(name)
        assert diff <= bars, (name, diff, bars)
        assert 2.5 * diff < bars < 4.3 * diff                # measured: 3.03 and 3.50 x
