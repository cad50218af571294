"""The catalogue drops' measures (lisfem.exact.measure, the kinds of lisfem.exact.kind): each
against an exact construction, in both models, with the error bar of solve_with_error covering
the exact value; the JSON block, the summary, the sweep columns and the sensitivities.

Exact references: the spherical cap / circular segment (lisfem.exact.reference) without
gravity, the Young-Laplace shooting (lisfem.exact.young_laplace) with gravity and for the
pendant drop (its diameters by lisfem.exact.young_laplace.pendant_shape), the circle and the
sphere for the bubble.
"""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

import lisfem
from lisfem.exact import reference, young_laplace
from lisfem.exact.measure import (end_tangent, kind_name, measure_pendant,
                                  measure_sessile, cubic_at, cubic_peak)
from lisfem.model import kinds

MODELS = ("string", "axisymmetric")


def covers(est, name, exact, *, pinned=False, loose=3.0):
    """The error bar covers the exact value; on a pinned mesh (the finest level's value and
    error) it is also no more than ``loose`` times the true error (an honest, not a vacuous,
    bar: measured ratios 1.0-1.3 for these second-order quantities)."""
    value, error = ((est.value(name), est.finest_error(name)) if pinned
                    else (est.best(name), est.error(name)))
    true = abs(value - exact)
    assert true <= error, f"{name}: {value!r} is {true:.3g} from {exact!r}, error bar {error:.3g}"
    if pinned:
        assert error <= loose * true, f"{name}: error bar {error:.3g} vs true error {true:.3g}"


def central(measure, x0, h=1e-3):
    """The fourth-order central difference of ``measure(x)`` (a dict of re-solved measures)
    at ``x0``: truncation O(h^4) ~ 1e-12 and round-off noise ~ 1e-13 / h, both far below the
    agreement asserted (the plain two-point difference at h = 1e-5 has ~1e-8 of noise under
    --perturb)."""
    f = {k: measure(x0 + k * h) for k in (-2, -1, 1, 2)}
    return {q: (8 * (f[1][q] - f[-1][q]) - (f[2][q] - f[-2][q])) / (12 * h) for q in f[1]
            if isinstance(f[1][q], float)}


# --- the formulas --------------------------------------------------------------------------

def test_the_local_formulas_are_exact_on_cubics():
    # x = 1 - y^2 + y^3/2: the local peak at y = 0 is 1; the cubic through four points is it
    ys = np.array([-0.3, -0.05, 0.1, 0.4])
    xs = 1 - ys ** 2 + 0.5 * ys ** 3
    assert cubic_peak(ys, xs) == pytest.approx(1.0, rel=1e-13)
    assert cubic_at(ys, xs, 0.25) == pytest.approx(1 - 0.0625 + 0.5 * 0.25 ** 3, rel=1e-13)
    # the parabola y = x^2 from the origin: the tangent's angle error at 0 is at least second order
    # in the spacing (chord-length parameter), as the energy's
    def angle_error(h):
        t = end_tangent(*(np.array([s, s * s]) for s in (0.0, h, 2 * h)))
        return abs(math.atan2(t[1], t[0]))
    assert angle_error(0.02) / angle_error(0.01) >= 3.5     # measured 8: third order here


# --- exact checks --------------------------------------------------------------------------

@pytest.mark.parametrize("model", MODELS)
def test_sessile_drop_without_gravity_matches_the_cap(model):
    theta = 1.0
    est = lisfem.solve_with_error(lisfem.sessile_drop(model, theta_young=theta, resolution=64))
    if model == "string":
        ex = reference.cap_2d_exact(1.0, theta)
        apex, radius, area = ex.height, ex.half_width, ex.arc_length
    else:
        ex = reference.cap_3d_exact(1.0, theta)
        apex, radius, area = ex.height, ex.contact_radius, ex.surface_area
    for name, exact in (("apex_height", apex), ("contact_radius", radius),
                        ("theta_contact", theta), ("surface_area", area)):
        covers(est, name, exact, pinned=True)
    covers(est, "enclosed_volume", 1.0, pinned=False)


def _sessile_gravity(model, accuracy):
    est = lisfem.solve_with_error(lisfem.sessile_drop(model, theta_young=1.0, gravity=1.0),
                                  accuracy=accuracy)
    ex = young_laplace.sessile_drop_gravity(model, volume=1.0, theta_young=1.0, bond=1.0)
    return est, ex


@pytest.mark.parametrize("accuracy", (1e-6, 1e-8))
@pytest.mark.parametrize("model", MODELS)
def test_sessile_drop_with_gravity_matches_young_laplace(model, accuracy):
    """Every measure's error bar covers the exact Young-Laplace value (the target applies to
    the energy and pressures), and so does the finest level's own, which is well off: the
    issue's complaint, an apex height 4e-5 off on 128 edges (axisymmetric) with no error bar,
    now reads 0.517327 ± 0.000043 (finest) and 0.5172873 ± 0.0000061 (best); exact 0.5172825."""
    est, ex = _sessile_gravity(model, accuracy)
    assert est.target_met
    for name, exact in (("apex_height", ex.height), ("contact_radius", ex.contact_radius),
                        ("theta_contact", 1.0), ("surface_area", ex.surface)):
        covers(est, name, exact)
        covers(est, name, exact, pinned=True)
    covers(est, "enclosed_volume", 1.0)


def test_the_apex_can_be_targeted_by_name():
    est = lisfem.solve_with_error(
        lisfem.sessile_drop("axisymmetric", theta_young=1.0, gravity=1.0),
        accuracy={"apex_height": 1e-6})
    ex = young_laplace.sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=1.0,
                                            bond=1.0)
    assert est.target_met and est.error("apex_height") <= 1e-6
    covers(est, "apex_height", ex.height)


#: pendant drops whose equator lies below the ring and whose height exceeds d_e (S defined):
#: (model, bond, fraction of the fold's volume)
PENDANT_CASES = (("axisymmetric", 0.7, 0.93), ("string", 1.0, 0.96))


def _pendant(model, bond, fraction):
    fold = young_laplace.pendant_drop_fold(model, bond=bond)
    volume = fraction * fold.volume
    ex = young_laplace.pendant_drop_exact(model, bond=bond, volume=volume)
    shape = young_laplace.pendant_shape(ex)
    assert shape.shape_factor is not None and shape.equator_height < ex.height
    exact = dict(height=ex.height, equatorial_diameter=shape.equatorial_diameter,
                 shape_factor=shape.shape_factor, surface_area=ex.surface, enclosed_volume=volume)
    return volume, exact


@pytest.mark.parametrize("accuracy", (1e-6, 1e-8))
@pytest.mark.parametrize("model,bond,fraction", PENDANT_CASES)
def test_pendant_drop_diameters_and_shape_factor(model, bond, fraction, accuracy):
    volume, exact = _pendant(model, bond, fraction)
    est = lisfem.solve_with_error(lisfem.pendant_drop(model, bond=bond, volume=volume),
                                  accuracy=accuracy)
    assert est.target_met
    for name, value in exact.items():
        covers(est, name, value)
    covers(est, "neck_diameter", 2.0)      # the pinned ring itself


def test_pendant_drop_finest_level_error_bars_in_2d():
    """On a pinned mesh (the finest level's values) the 2D pendant drop's error bars cover
    and are honest (measured 1.25 times the true error). Not asserted axisymmetric: there the
    apex on the axis converges at an observed order 1.75-1.85 on 32-512 edges (the energy at
    2), and the finest shape factor's bar is 0.94 of its true error at 128 edges (
    docs/models.md, "Measures of the catalogue's drops")."""
    volume, exact = _pendant("string", 1.0, 0.96)
    est = lisfem.solve_with_error(lisfem.pendant_drop("string", bond=1.0, volume=volume,
                                                      resolution=128))
    for name in ("height", "equatorial_diameter", "shape_factor", "surface_area"):
        covers(est, name, exact[name], pinned=True)


def test_pendant_shape_factor_is_none_for_a_short_drop():
    volume = 0.6 * young_laplace.pendant_drop_fold("axisymmetric", bond=1.0).volume
    m = measure_pendant(lisfem.minimize(lisfem.pendant_drop(bond=1.0, volume=volume)))
    assert m.shape_factor is None and m.equatorial_diameter == m.neck_diameter   # at the ring
    ex = young_laplace.pendant_drop_exact("axisymmetric", bond=1.0, volume=volume)
    shape = young_laplace.pendant_shape(ex)
    assert shape.shape_factor is None and shape.equatorial_diameter == shape.neck_diameter


@pytest.mark.parametrize("model", MODELS)
def test_bubble_radius(model):
    volume = math.pi
    est = lisfem.solve_with_error(lisfem.free_bubble(model, volume=volume, resolution=64))
    exact = (reference.circle_exact(volume).radius if model == "string"
             else reference.sphere_exact(volume).radius)
    covers(est, "radius", exact, pinned=True)
    covers(est, "enclosed_volume", volume)


@pytest.mark.parametrize("model", MODELS)
def test_arc_elements_measure_the_cap(model):
    """Arc edges: the contact angle from the arc's own tangent, the cap exactly (circles)."""
    sol = lisfem.minimize(lisfem.sessile_drop(model, theta_young=1.0, element="arc"))
    m = measure_sessile(sol)
    if model == "string":
        ex = reference.cap_2d_exact(1.0, 1.0)
        radius = ex.half_width
    else:
        ex = reference.cap_3d_exact(1.0, 1.0)
        radius = ex.contact_radius
    # 2D arcs represent the circle exactly: the values are the cap's to the solver's tol;
    # 3D: the arcs' own error, measured 2e-5 (angle) and 5e-6 (height) at the default 8 arcs
    tol = 1e-8 if model == "string" else 1e-4
    assert abs(m.theta_contact - 1.0) <= tol
    assert abs(m.apex_height - ex.height) <= tol / 4
    assert abs(m.contact_radius - radius) <= tol / 4


# --- the kinds: registry, JSON, summary, sweep, sensitivities --------------------------------

def test_builders_and_datafiles_have_their_kinds():
    assert kinds.kind_of(lisfem.sessile_drop()).name == "sessile_drop"
    assert kinds.kind_of(lisfem.pendant_drop()).name == "pendant_drop"
    assert kinds.kind_of(lisfem.free_bubble()).name == "free_bubble"
    assert kinds.kind_of(lisfem.triple_junction()) is None
    fe = lisfem.load_fe("datafiles/sessile_drop_2d.fe")
    assert kind_name(fe.scene if hasattr(fe, "scene") else fe) == "sessile_drop"


def test_a_target_still_applies_to_energy_and_pressures_only():
    from lisfem.accuracy.loop import reported_names
    scene = lisfem.sessile_drop()
    names = reported_names(scene, {"energy": 1, "pressure_drop": 1, "apex_height": 1})
    assert names == ("energy", "pressure_drop")


def test_run_json_and_summary(tmp_path, capsys):
    from lisfem.cli import main
    out = tmp_path / "s.json"
    assert main(["run", "datafiles/sessile_drop_2d.fe", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    b = data["sessile_drop"]
    ex = reference.cap_2d_exact(1.0, math.radians(60))
    for key, exact in (("apex_height", ex.height), ("contact_radius", ex.half_width),
                       ("theta_contact", math.radians(60))):
        assert abs(b[key] - exact) <= b[key + "_error"]
    assert b["theta_contact_deg"] == pytest.approx(math.degrees(b["theta_contact"]), rel=1e-12)
    assert data["units"]["sessile_drop.theta_contact"] == "radian"
    assert data["units"]["sessile_drop.theta_contact_deg_error"] == "degree"
    assert data["pendant_drop"] is None
    assert "theta_contact" in text and "\N{DEGREE SIGN} \N{PLUS-MINUS SIGN}" in text


def test_sweep_columns_carry_errors_and_units():
    res = lisfem.sweep(lambda volume: lisfem.sessile_drop("string", volume=volume,
                                                          theta_young=1.0, resolution=32),
                       "volume", [1.0, 2.0])
    for row, v in zip(res.rows, (1.0, 2.0)):
        ex = reference.cap_2d_exact(v, 1.0)
        assert abs(row["apex_height"] - ex.height) <= row["apex_height_error"]
        assert abs(row["theta_contact"] - 1.0) <= row["theta_contact_error"]
        assert "apex_height_extrapolated" in row
    from lisfem.model.units import angle_unit
    assert angle_unit("theta_contact_error") == "radian"


def test_sensitivities_of_the_measures_match_finite_differences():
    """d/d volume and d/d theta_young of the apex, contact radius and angle (2D, gravity)
    against central differences of re-solved drops (:func:`central`)."""
    def build(volume=1.0, theta_young=1.0):
        return lisfem.sessile_drop("string", volume=volume, theta_young=theta_young,
                                   gravity=1.0, resolution=64)
    sens = lisfem.sensitivities(lisfem.minimize(build()), ["volume", "theta_young"])
    for p in ("volume", "theta_young"):
        fd = central(lambda x: measure_sessile(lisfem.minimize(build(**{p: x}))).asdict(), 1.0)
        for q in ("apex_height", "contact_radius", "theta_contact"):
            assert abs(sens[q][p] - fd[q]) <= 1e-8, (q, p, sens[q][p] - fd[q])


def test_pendant_sensitivities_and_what_has_none():
    from lisfem.exact.differentiable import quantities
    fold = young_laplace.pendant_drop_fold("string", bond=1.0)
    V = 0.96 * fold.volume

    def build(bond=1.0, volume=V):
        return lisfem.pendant_drop("string", bond=bond, volume=volume, resolution=64)
    sol = lisfem.minimize(build())
    sens = lisfem.sensitivities(sol, ["bond"])
    # the pendant drop declares no parameters: dF/dp is the interim central difference of the
    # KKT residual (lisfem.solver.sensitivity), measured 5e-9 from the re-solved drops' at
    # h = 1e-4 and 3e-4 (h = 1e-3 is too coarse this near the fold: 7e-8)
    fd = central(lambda x: measure_pendant(lisfem.minimize(build(bond=x))).asdict(), 1.0,
                 h=3e-4)
    for q in ("height", "equatorial_diameter", "shape_factor"):
        assert abs(sens[q]["bond"] - fd[q]) <= 2e-8, (q, sens[q]["bond"] - fd[q])
    arc = SimpleNamespace(scene=lisfem.pendant_drop("string", bond=1.0, volume=V,
                                                    element="arc"))
    assert quantities(arc) == ("height", "neck_diameter")
    assert "enclosed_volume" not in quantities(sol) and "surface_area" not in quantities(sol)


def test_measures_refuse_a_scene_without_the_landmarks():
    sol = lisfem.minimize(lisfem.triple_junction())
    with pytest.raises(ValueError, match="landmark 'apex'"):
        measure_sessile(sol)
    with pytest.raises(ValueError, match="not a sessile drop"):
        lisfem.measure_drop(sol)


# --- the liquid bridge ---------------------------------------------------------------------

def _bridge_exact(model):
    return (reference.catenoid_bridge(0.8) if model == "axisymmetric"
            else reference.arc_bridge_2d(1.5, 1.0))


@pytest.mark.parametrize("model", MODELS)
def test_liquid_bridge_neck_against_the_catenoid_and_the_arc(model):
    """Axisymmetric: the catenoid of neck 0.8 through unit rings (zero pressure); 2D: the
    circular arcs of area 1.5 between points 1 apart."""
    ex = _bridge_exact(model)
    est = lisfem.solve_with_error(lisfem.liquid_bridge(model, volume=ex.volume,
                                                       separation=ex.separation,
                                                       resolution=64))
    for name, exact in (("neck_radius", ex.neck), ("surface_area", ex.area),
                        ("pressure_bridge", ex.pressure)):
        covers(est, name, exact, pinned=True)
        covers(est, name, exact)
    covers(est, "enclosed_volume", ex.volume)


def test_liquid_bridge_neck_with_an_accuracy_target():
    ex = _bridge_exact("string")
    est = lisfem.solve_with_error(lisfem.liquid_bridge("string", volume=ex.volume,
                                                       separation=ex.separation),
                                  accuracy=1e-6)
    assert est.target_met
    covers(est, "neck_radius", ex.neck)


def test_liquid_bridge_neck_sensitivity():
    """d neck / d volume against a central difference of re-solved bridges (:func:`central`)."""
    from lisfem.exact.measure import measure_bridge
    ex = _bridge_exact("string")

    def build(volume):
        return lisfem.liquid_bridge("string", volume=volume, separation=ex.separation)
    sens = lisfem.sensitivities(lisfem.minimize(build(ex.volume)), ["volume"])
    fd = central(lambda x: measure_bridge(lisfem.minimize(build(x))).asdict(), ex.volume)
    assert abs(sens["neck_radius"]["volume"] - fd["neck_radius"]) <= 1e-8


def test_liquid_bridge_refuses_a_volume_its_guess_cannot_hold():
    with pytest.raises(ValueError, match="too small"):
        lisfem.liquid_bridge("axisymmetric", volume=0.01, separation=1.0)
