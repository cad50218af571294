"""The contact angle of a triangulated surface from the discrete force balance at the contact
vertices (lisfem.exact.surface_contact_angle), against exact answers: the spherical cap at 45
degrees (reference.cap_3d_exact), the half cap of a drop against a wall
(reference.wall_cap_exact: the floor line at its Young angle), and the pinned drop on the level
plate (the axisymmetric Young-Laplace drop through the pinned radius). The first-order facet
angle (surface_measure.contact_angles) is the contrast; the accuracy loop's bars on the
levels' angles cover the exact angle.
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.exact import surface_builders as sb
from lisfem.exact.surface_contact_angle import (contact_angle_measures, contact_line_vertices,
                                                force_contact_angles)
from lisfem.exact.surface_measure import mean_contact_angle
from lisfem.solver import surface_driver

d = math.radians


@pytest.fixture(scope="module")
def cap45():
    """The drop on a plane at 45 degrees, 24, 96, 384 facets (true minima)."""
    sol = surface_driver.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                                      theta_young=d(45.0)), refinements=2)
    assert sol.success, sol.message
    return sol


def test_the_cap_at_45_degrees_converges_at_order_2(cap45):
    """The mean force angle's errors (measured 2.546, 0.6192, 0.1542 deg) fall by 4.11 and 4.02
    per refinement; the facet angle's (-4.489, -2.381, -1.319 deg) by 1.89 and 1.80 only. At
    384 facets the force angle is 8.6 times closer."""
    force = [math.degrees(contact_angle_measures(s, "z = 0")["theta_contact"]) - 45.0
             for s in cap45.level_solutions]
    facet = [math.degrees(mean_contact_angle(s.scene, "z = 0")) - 45.0
             for s in cap45.level_solutions]
    assert all(e > 0 for e in force) and all(e < 0 for e in facet)
    assert 3.9 < force[0] / force[1] < 4.3 and 3.9 < force[1] / force[2] < 4.15
    assert 1.7 < facet[0] / facet[1] < 2.0 and 1.7 < facet[1] / facet[2] < 1.9
    assert 7.0 < -facet[2] / force[2] < 10.0


def test_the_contact_line_is_walked_in_order(cap45):
    """The 384-facet drop's 32 contact vertices form one loop: each next to the one before,
    every one inner; a vertex not on the line is refused by number."""
    sol = cap45.level_solutions[-1]
    v, nb = contact_line_vertices(sol.scene, "z = 0")
    assert len(v) == 32
    for i in range(len(v)):
        assert v[i - 1] in nb[i] and v[(i + 1) % len(v)] in nb[i]
    r = force_contact_angles(sol, "z = 0", vertices=v[:3])
    assert list(r["vertices"]) == list(v[:3]) and r["angles"].shape == (3,)
    apex = int(sol.scene.landmarks["apex"])
    with pytest.raises(ValueError, match=rf"vertices \[{apex}\] are not inner contact"):
        force_contact_angles(sol, "z = 0", vertices=[apex])
    with pytest.raises(ValueError, match="no constraint 'floor'"):
        force_contact_angles(sol, "floor")


def test_the_sessile_drop_measures_carry_the_angle(cap45):
    """lisfem.exact.measure.measure_sessile of the surface drop: theta_contact is the mean force angle, the spread
    its max - min over the contact vertices (measured 0.661 and 0.240 deg at 96 and 384 facets,
    0.081 at 1,536: ratios 2.75 and 2.98, below 4; the pinned drop's is first order), set by
    the crude cube's corners."""
    from lisfem.exact.measure import measure_sessile
    m = [measure_sessile(s) for s in cap45.level_solutions[1:]]
    for mi, s in zip(m, cap45.level_solutions[1:]):
        assert mi.theta_contact == contact_angle_measures(s, "z = 0")["theta_contact"]
    spread = [math.degrees(mi.theta_contact_spread) for mi in m]
    assert 0.62 < spread[0] < 0.70 and 0.225 < spread[1] < 0.255


def test_a_wall_is_refused():
    """On the wall x = 0 the volume's gradient normal to it is not the pressure's share of the
    facets (the field z dx dy): the measure refuses rather than answer O(h) off (measured:
    -49 deg off at 352 facets before the check)."""
    sol = surface_driver.newton(sb.corner_drop(1.0, resolution=0, theta_floor=d(75),
                                               theta_wall=d(60)))
    assert sol.success, sol.message
    with pytest.raises(ValueError, match="'x = 0' is not a horizontal plane"):
        force_contact_angles(sol, "x = 0")
    r = force_contact_angles(sol, "z = 0")          # the floor's line: its 5 inner vertices
    assert len(r["angles"]) == 5


@pytest.mark.slow
def test_the_floor_line_of_a_drop_against_a_wall():
    """The floor at 75 degrees against the wall x >= 0 at 90 (the exact half cap meets the
    floor at 75): 22, 88, 352 facets; the mean force angle over the open floor line (its ends
    on the wall left out) is off by the measured 0.2506, 0.06237, 0.01599 deg (ratios 4.02,
    3.90). About 25 s."""
    sol = lisfem.minimize(sb.corner_drop(1.0, resolution=2, theta_floor=d(75)))
    assert sol.success, sol.message
    err = [math.degrees(contact_angle_measures(s, "z = 0")["theta_contact"]) - 75.0
           for s in sol.level_solutions]
    assert all(e > 0 for e in err)
    assert 3.8 < err[0] / err[1] < 4.2 and 3.7 < err[1] / err[2] < 4.1


@pytest.mark.slow
def test_the_pinned_drop_on_the_level_plate_has_honest_bars():
    """The pinned drop of docs/forces.md on the level plate (96 to 6,144 facets) against the
    Young-Laplace drop through its pinned radius 0.832199 (87.585493 deg): the mean force
    angle is off by the measured 2.374, 0.5916, 0.1471, 0.03654 deg (ratios 4.01, 4.02, 4.03)
    and the angle at the uphill vertex by 1.794, 0.290, 0.0811, 0.0214; the loop's bars (the
    finest values': the h^2 extrapolants converge at order 1.2-1.8, not 4, so they are not
    used) cover the exact angle at 1.26 and 1.16 times the true error. About 2 minutes."""
    from dataclasses import replace

    from scipy.optimize import brentq

    from lisfem.exact.tilted_drop import pinned_angles, pinned_tilted_drop, tilted_drop
    from lisfem.exact.young_laplace import sessile_drop_gravity
    base = lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                               theta_young=d(90.0), resolution=1))
    level = lisfem.newton(tilted_drop(base.scene, alpha=0.0, gravity=1.0))
    sc = pinned_tilted_drop(level.scene, alpha=0.0, gravity=1.0)
    R = sc.metadata["pinned_radius"]
    exact = brentq(lambda t: sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=t,
                                                  bond=1.0).contact_radius - R, 0.5, 2.5,
                   xtol=1e-14)
    est = lisfem.solve_with_error(replace(sc, metadata=dict(sc.metadata, refinements=3)),
                                  measure=pinned_angles)
    assert est.solution.success and len(est.solution.levels) == 4
    for name, lo, hi in (("theta_contact", 1.1, 1.45), ("theta_uphill", 1.0, 1.35),
                         ("theta_downhill", 1.0, 1.35)):
        true = abs(est.best(name) - exact)
        assert lo * true <= est.error(name) <= hi * true, (name, true, est.error(name))
    errs = [math.degrees(pinned_angles(s)["theta_contact"] - exact)
            for s in est.solution.level_solutions]
    ratios = [errs[k] / errs[k + 1] for k in range(3)]
    assert all(3.95 < r < 4.1 for r in ratios), ratios
    up = [pinned_angles(s) for s in est.solution.level_solutions]
    # on the level plate uphill and downhill agree far within the discretisation error
    assert all(abs(u["theta_uphill"] - u["theta_downhill"]) < 1e-3 * abs(u["theta_uphill"] - exact)
               for u in up)
    assert np.all(np.diff([u["theta_contact_spread"] for u in up]) < 0)
