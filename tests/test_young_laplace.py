"""The gravity references (lisfem.exact.young_laplace) against closed forms, the first law, and the
solver."""

import math

import pytest

import lisfem
from lisfem.exact import reference, young_laplace as yl

D100 = math.radians(100)


@pytest.mark.parametrize("model", ["axisymmetric", "string"])
def test_sessile_without_gravity_is_the_cap(model):
    s = yl.sessile_drop_gravity(model, volume=1.3, theta_young=D100, bond=0.0)
    cap = (reference.cap_3d_exact(1.3, D100) if model == "axisymmetric"
           else reference.cap_2d_exact(1.3, D100))
    assert s.pressure == pytest.approx(cap.pressure, rel=1e-9)
    assert s.height == pytest.approx(cap.height, rel=1e-9)
    assert s.energy == pytest.approx(cap.energy, rel=1e-9)


@pytest.mark.parametrize("model", ["axisymmetric", "string"])
def test_sessile_pressure_is_de_dv(model):
    """The multiplier from the apex curvature equals dE/dV of the shot energies (central
    differences): an independent check of the gravity energy and the pressure's reference
    level."""
    dv = 1e-4
    e = [yl.sessile_drop_gravity(model, volume=1.0 + k * dv, theta_young=D100, bond=2.0).energy
         for k in (-1, 1)]
    p = yl.sessile_drop_gravity(model, volume=1.0, theta_young=D100, bond=2.0).pressure
    assert (e[1] - e[0]) / (2 * dv) == pytest.approx(p, rel=1e-7)


def test_sessile_gravity_flattens_and_rejects_bad_input():
    a = yl.sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=D100, bond=0.0)
    b = yl.sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=D100, bond=4.0)
    assert b.height < 0.9 * a.height and b.contact_radius > a.contact_radius
    with pytest.raises(ValueError, match="theta_young"):
        yl.sessile_drop_gravity("string", volume=1.0, theta_young=4.0, bond=1.0)
    with pytest.raises(ValueError, match="bond"):
        yl.sessile_drop_gravity("string", volume=1.0, theta_young=1.0, bond=-1.0)


@pytest.mark.parametrize("model", ["axisymmetric", "string"])
def test_solver_matches_the_sessile_gravity_reference(model):
    """The FE sessile drop with gravity (its Richardson estimate) against the shooting."""
    from dataclasses import replace
    bond = 2.0
    s = lisfem.sessile_drop(model, volume=1.0, theta_young=D100, resolution=32)
    s = replace(s, bodies=(replace(s.bodies[0], density=1.0),), gravity=bond)
    est = lisfem.solve_with_error(s)
    ref = yl.sessile_drop_gravity(model, volume=1.0, theta_young=D100, bond=bond)
    p = est.estimates["pressure_drop"]
    assert abs(p.extrapolated - ref.pressure) <= max(3 * p.error, 1e-9)
    assert abs(p.value - ref.pressure) <= 3 * p.error + 1e-9
    # the half scene holds half the 2D energy
    e = est.estimates["energy"]
    whole = 2 if model == "string" else 1
    assert abs(whole * e.extrapolated - ref.energy) <= whole * 3 * e.error + 1e-9


def test_pendant_without_gravity_is_a_spherical_cap():
    br = yl.pendant_drop_branch("axisymmetric", bond=1e-10, height_max=1.5, steps=6)
    for s in br:
        h = s.height
        assert s.volume == pytest.approx(math.pi * h * (3 + h * h) / 6, rel=1e-8)
        assert s.pressure == pytest.approx(4 * h / (1 + h * h), rel=1e-8)


@pytest.mark.slow
def test_pendant_fold_is_the_largest_volume_and_pressure_is_de_dv():
    fold = yl.pendant_drop_fold("axisymmetric", bond=2.0)
    stable = yl.pendant_drop_exact("axisymmetric", bond=2.0, volume=0.9 * fold.volume)
    unstable = yl.pendant_drop_exact("axisymmetric", bond=2.0, volume=0.9 * fold.volume,
                                     branch="unstable")
    assert stable.height < fold.height < unstable.height
    assert stable.volume == pytest.approx(0.9 * fold.volume, rel=1e-10)
    dv = 1e-4 * fold.volume
    e = [yl.pendant_drop_exact("axisymmetric", bond=2.0, volume=0.9 * fold.volume + k * dv).energy
         for k in (-1, 1)]
    assert (e[1] - e[0]) / (2 * dv) == pytest.approx(stable.pressure, rel=1e-6)
    with pytest.raises(ValueError, match="largest"):
        yl.pendant_drop_exact("axisymmetric", bond=2.0, volume=1.01 * fold.volume)
