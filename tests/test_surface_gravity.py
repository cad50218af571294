"""A sessile drop with gravity in the surface model, its measures, and the stability tests of
issue 33 (docs/surface-model.md, "A drop on a plane with gravity" and "Stability").

Independent answers: the axisymmetric model's drop at the same parameters
(``lisfem.sessile_drop("axisymmetric", ...)`` solved with ``solve_with_error`` to about 1e-10,
computed here), the exact spherical cap at ``G = 0`` (:func:`lisfem.exact.reference.
cap_3d_exact`), and the sphere ``(36 pi)^(1/3)`` for the bubble.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lisfem
from lisfem.exact.catalogue import free_bubble, sessile_drop
from lisfem.exact.reference import cap_3d_exact
from lisfem.mesh.triangles import min_angle_deg
from lisfem.model.surface import Surface, SurfaceBody
from lisfem.solver import surface_driver

SPHERE = (36.0 * math.pi) ** (1.0 / 3.0)


def _axisymmetric(theta_deg, G):
    """The axisymmetric drop's extrapolated values and bars (to ~1e-10 in the energy)."""
    est = lisfem.solve_with_error(
        lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=math.radians(theta_deg),
                            gravity=G), accuracy=1e-10)
    assert est.target_met and est.solution.success
    names = ("energy", "pressure_drop", "apex_height", "contact_radius")
    return {n: (est.best(n), est.error(n)) for n in names}


def test_gravity_drop_builder_stages_and_errors():
    s = sessile_drop("surface", volume=1.0, theta_young=math.radians(45.0), gravity=2.0)
    assert s.gravity == 2.0 and s.bodies[0].density == 1.0
    assert s.metadata["gravity"] == 2.0 and s.parameters["density"] == 1.0
    labels = [lab for lab, _ in s.metadata["continuation"]]
    assert labels == ["90 deg, G = 0", "75 deg, G = 0", "60 deg, G = 0", "45 deg, G = 0",
                      "45 deg, G = 1"]
    assert [spec["gravity"] for _, spec in s.metadata["continuation"]] == [0.0] * 4 + [1.0]
    apex = s.landmarks["apex"]                  # the top face's centre
    assert s.vertices[apex, 2] == s.vertices[:, 2].max()
    assert np.allclose(s.vertices[apex, :2], 0.5 * s.vertices[apex, 2], rtol=1e-12)
    # without gravity: the stages are the angle's alone, no density
    s0 = sessile_drop("surface", theta_young=math.radians(60.0))
    assert s0.gravity == 0.0 and s0.bodies[0].density == 0.0
    assert [lab for lab, _ in s0.metadata["continuation"]] == ["90 deg", "75 deg"]
    with pytest.raises(ValueError, match="density"):
        sessile_drop("surface", gravity=0.5, density=-1.0)
    with pytest.raises(ValueError, match="gravity"):
        sessile_drop("surface", gravity=float("inf"))


def test_stage_surface_names_an_unknown_field():
    s = sessile_drop("surface")
    assert surface_driver.stage_surface(s, {"gravity": 0.25}).gravity == 0.25
    with pytest.raises(ValueError, match="'gravitty'.*not a field of Surface"):
        surface_driver.stage_surface(s, {"gravitty": 0.25})


def test_gravity_drop_coarse_level_by_continuation():
    """24 facets at 90 degrees, G = 0.5: the stage at G = 0, then G; a true minimum above the
    axisymmetric answer (a triangulated drop is an admissible shape, so its energy cannot be
    below the exact minimum). Newton straight at G = 0.5 reaches the same state (measured; the
    slow far-start test checks that at 45 degrees, G = 2)."""
    s = sessile_drop("surface", volume=1.0, gravity=0.5, resolution=0)
    sol = surface_driver.minimize(s)
    assert sol.success, sol.message
    lv = sol.levels[0]
    assert lv["negative_eigenvalues"] == 0 and [lab for lab, _ in lv["continuation"]] == \
        ["90 deg, G = 0"]
    # measured 4.095258437904766, 2.86e-2 above the axisymmetric 3.9815326291
    assert sol.energy > 3.98153263 and (sol.energy - 3.98153263) / 3.98153263 < 0.035


@pytest.mark.slow
@pytest.mark.parametrize("theta, G", [(90.0, 0.5), (45.0, 2.0), (90.0, 0.0)])
def test_gravity_drop_against_axisymmetric(theta, G):
    """Four levels (24 to 1,536 facets), Richardson in h^2: energy, pressure and wetted radius
    within the sum of both bars of the axisymmetric drop's values, each bar above the true
    error and within a few times it, the bar at the extrapolants' own order 3.5-3.7
    (surface_levels.extrapolant_order_bar; measured at 90 deg G = 0.5, 45 deg G = 2, 90 deg G =
    0: energy 2.97, 3.16, 2.96; pressure 2.99, 3.67, 2.96; wetted radius 3.69, 2.95, 3.78 times,
    where the order-2 bar of the extrapolants gave 4.0-6.9). The apex height's levels are not in
    the asymptotic range (its error falls faster than h^2 here, then changes sign at 6,144
    facets at 90 deg: a small h^2 term), so its bar is the finest level's change (measured 10.5,
    7.1 and 11.2 times the true error). At G = 0 also the exact cap."""
    ref = _axisymmetric(theta, G)
    if G == 0.0:
        cap = cap_3d_exact(1.0, math.radians(theta))
        for name, exact in (("energy", cap.energy), ("pressure_drop", cap.pressure)):
            assert abs(ref[name][0] - exact) <= ref[name][1] + 1e-12 * abs(exact)
    est = lisfem.solve_with_error(sessile_drop("surface", volume=1.0,
                                               theta_young=math.radians(theta), gravity=G))
    sol = est.solution
    assert sol.success and len(sol.levels) == 4
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    for name, ax, lo, hi in (("energy", "energy", 2.0, 4.5),
                             ("pressure_1", "pressure_drop", 2.0, 5.0),
                             ("contact_radius", "contact_radius", 2.0, 5.5),
                             ("apex_height", "apex_height", 5.0, 14.0)):
        true = abs(est.best(name) - ref[ax][0])
        bar = est.error(name)
        assert true <= bar + ref[ax][1], (name, true, bar)
        assert true > 10 * ref[ax][1]            # the reference is far more accurate
        assert lo * true < bar < hi * true, (name, bar, true)
    assert abs(est.best("enclosed_volume") - 1.0) < 1e-9


@pytest.mark.slow
def test_far_angle_with_gravity_is_right_or_honestly_not_converged():
    """45 degrees and G = 2 straight from the 90-degree cube, no continuation (24 and 96
    facets): either true minima equal to the continuation path's (measured: the same states,
    2.219022231678 and 2.184889117776), or reported as not converged."""
    s = sessile_drop("surface", volume=1.0, theta_young=math.radians(45.0), gravity=2.0,
                     resolution=0)
    sol = surface_driver.minimize(s, continuation=())
    if not sol.success:
        assert sol.status != 0 and sol.message
        return
    assert sol.levels[0]["negative_eigenvalues"] == 0
    ref = surface_driver.minimize(s)
    assert ref.success
    assert abs(sol.energy - ref.energy) < 1e-10 * ref.energy
    assert ref.energy > 2.173943840354262               # the axisymmetric answer, below


def _flip_worst(s: Surface, count: int) -> Surface:
    """``s`` with ``count`` disjoint edges flipped, those whose flip makes the thinnest
    facets (the smallest sum of opposite angles first): skinny facets that break Delaunay."""
    v = s.vertices
    tri = [list(t) for t in s.facet_vertices.tolist()]
    where = {(t[k], t[(k + 1) % 3]): f for f, t in enumerate(tri) for k in range(3)}

    def angle(p, q, r):
        a, b = v[q] - v[p], v[r] - v[p]
        return math.acos(float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b)))

    cand = []
    for f, t in enumerate(tri):
        for k in range(3):
            a, b, c = t[k], t[(k + 1) % 3], t[(k + 2) % 3]
            g = where[(b, a)]
            if g > f:
                d = next(x for x in tri[g] if x not in (a, b))
                cand.append((angle(c, a, b) + angle(d, a, b), f, g, a, b, c, d))
    used, touched, n = set(), set(), 0
    for _, f, g, a, b, c, d in sorted(cand):
        if {f, g} & used or {a, b, c, d} & touched:
            continue
        tri[f], tri[g] = [a, d, c], [d, b, c]        # the other diagonal, same orientation
        used |= {f, g}
        touched |= {a, b, c, d}
        n += 1
        if n == count:
            break
    assert n == count
    b = s.bodies[0]
    return Surface.from_triangles(v, tri, facet_tension=s.facet_tension, bodies=(
        SurfaceBody(b.name, tuple(range(len(tri))), (1,) * len(tri), target=b.target),))


def _repaired(refinements, count):
    good = surface_driver.minimize(free_bubble("surface", volume=1.0), refinements=refinements)
    assert good.success
    bad = _flip_worst(good.scene, count)
    assert min_angle_deg(bad) < 10.0 < 45.0 < min_angle_deg(good.scene)
    return good, bad, surface_driver.minimize(bad, refinements=0)


@pytest.mark.slow
def test_equiangulation_repairs_skinny_facets():
    """The 96-facet bubble's minimum with 8 edges flipped into skinny non-Delaunay facets
    (smallest angle 8.1 degrees): the solve, the flips (8, measured) and the solve after them
    end at the minimum of the unspoilt mesh (measured: 0 relative), a true minimum."""
    good, bad, sol = _repaired(1, 8)
    assert sol.success, sol.message
    lv = sol.levels[0]
    assert lv["flips"] >= 8 and lv["negative_eigenvalues"] == 0 and lv["min_angle"] > 45.0
    assert abs(sol.energy - good.energy) < 1e-10 * good.energy
    assert 0.0 < (sol.energy - SPHERE) / SPHERE < 0.014       # measured 1.364e-2


@pytest.mark.slow
def test_skinny_facets_without_equiangulation_are_honestly_not_converged():
    """The 384-facet bubble with 30 edges flipped (smallest angle 3.2 degrees): with
    equiangulation the unspoilt minimum again (measured 30 flips, 2e-16 relative); without, the
    tangential freedom folds the thin facets and the solve is reported as not converged
    (measured: the iteration limit, smallest angle 0.0 degrees), never as a minimum."""
    good, bad, sol = _repaired(2, 30)
    assert sol.success and sol.levels[0]["negative_eigenvalues"] == 0
    assert abs(sol.energy - good.energy) < 1e-10 * good.energy
    plain = surface_driver.minimize(bad, refinements=0, equiangulate=False)
    if plain.success:             # a minimum of the spoilt mesh: true, and above the sphere's
        assert plain.levels[0]["negative_eigenvalues"] == 0 and plain.energy > good.energy
    else:
        assert plain.status != 0 and plain.message


#: docs/surface-model.md table 5: the icosphere's levels (20 to 20,480 facets) at volume 1
ICOSPHERE = (5.148348556200, 4.911527707950, 4.854566513587, 4.840603233961, 4.837131321796,
             4.836264635054)


def test_second_richardson_step_on_the_icosphere_levels():
    """The second step (h^2 extrapolants extrapolated again at order 4) from five levels on:
    at six levels 1.6e-9 relative from the sphere, the bar 1.8 times that and below 1e-8
    relative; with four levels the first step alone (5.6 times its error, measured)."""
    from lisfem.accuracy.extrapolation import best_levels
    from lisfem.accuracy.surface_levels import surface_best_levels

    lm = [dict(energy=e) for e in ICOSPHERE]
    ed = [2 ** k for k in range(len(lm))]
    for n, (lo, hi) in ((5, (1.0, 2.5)), (6, (1.0, 2.5))):
        best, err, asym = surface_best_levels(lm[:n], ed[:n], noise=1e-10)
        true = abs(best["energy"] - SPHERE)
        assert asym["energy"] and lo * true < err["energy"] < hi * true   # 1.55, 1.84
    assert err["energy"] < 1e-8 * SPHERE and true < 2e-9 * SPHERE
    one = best_levels(lm, ed, noise=1e-10)
    assert one[1]["energy"] > 4e-8 * SPHERE                # the first step alone: 1.5e-7
    four = surface_best_levels(lm[:4], ed[:4], noise=1e-10)
    assert four == best_levels(lm[:4], ed[:4], noise=1e-10)
