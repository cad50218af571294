"""Accuracy chooses the element (issue 25): the pilots, the measured order, honest estimates
for the arc element (the coverage checks of tests/test_accuracy.py run for arcs too), and the
element on every interface (``--element``, the ELEMENT datafile line)."""

import math
import os

import pytest

import lisfem
from lisfem.exact import reference
from lisfem.lis import reference as lis_reference

from catalogue_cases import CASES as CATALOGUE_CASES
from helpers import no_saddle_warnings, random_lis_sets_radians, run_cli
from lisfem.accuracy.element_choice import solve_with_element

HERE = os.path.dirname(__file__)
DATA = os.path.join(HERE, "..", "datafiles")
SETS = random_lis_sets_radians(8, 1)


def _honest(est, true):
    for name, v in true.items():
        assert abs(est.best(name) - v) <= est.error(name), (name, est.best(name) - v,
                                                            est.error(name))


@pytest.mark.parametrize("k", (0, 1, 4, 6))
@pytest.mark.parametrize("element", ["arc", None])
def test_random_2d_sets_with_arcs_have_honest_estimates(k, element):
    """The coverage check of test_accuracy for the arc element: every estimate covers the exact
    2D answer; without an element the target chooses arcs (exact for a 2D droplet)."""
    r, oil, ref = SETS[k]
    sc = lisfem.lis_droplet(**r, droplet_volume=1.0, oil_volume=oil, resolution=16)
    with no_saddle_warnings():
        est = solve_with_element(sc, accuracy=1e-8, element=element)
    assert est.success, est.summary()
    assert est.solution.scene.element == "arc"
    assert est.element_choice.element == "arc" and est.element_choice.asked == bool(element)
    _honest(est, {"theta_app": ref.theta_app, "pressure_droplet": ref.dP_wg,
                  "pressure_oil": ref.dP_og, "h": ref.h, "r": ref.r,
                  "pressure_ratio": ref.pressure_ratio, "energy": ref.energy})
    assert est.error("theta_app") <= 1e-8 * abs(est.best("theta_app"))


@pytest.mark.parametrize("label,scene,name,exact", CATALOGUE_CASES)
def test_catalogue_with_arcs_meets_the_target_honestly(label, scene, name, exact):
    with no_saddle_warnings():
        est = solve_with_element(scene(), accuracy=1e-8, element="arc")
    err = est.error(name)
    assert abs(est.best(name) - exact) <= err, est.summary()     # honest on any machine
    if est.target_met:
        assert err <= 1e-8 * abs(exact)
    else:
        # an exact element: only its round-off noise may keep it from 1e-8 (under perturbation
        # seed 1 the bubble's pressure noise measured 3.6e-8 relative: the sliding mode of arcs
        # on a circle is exactly null, so the multiplier is ill-conditioned)
        assert "round-off noise" in est.summary(), est.summary()
        assert err <= 2e-7 * abs(exact), est.summary()


def test_axisymmetric_lis_chooses_arcs_measures_order_4_and_is_honest():
    ang = {k: math.radians(v) for k, v in dict(theta_o=40, theta_w=160, theta_g=160,
                                               theta_ow_cb=15, theta_og_cb=15).items()}
    ref = lis_reference.lis_axisymmetric_reference(**ang, droplet_volume=1.0, oil_volume=0.1,
                                                   rtol=1e-13)
    sc = lisfem.lis_droplet("axisymmetric", **ang, droplet_volume=1.0, oil_volume=0.1,
                            resolution=16)
    for acc in (1e-6, 1e-9):
        with no_saddle_warnings():
            est = solve_with_element(sc, accuracy=acc)
        ch = est.element_choice
        assert ch.element == "arc" and not ch.asked, ch.lines()
        assert 3.6 < ch.order < 4.4, ch.lines()             # measured 3.98-4.00
        lin = [t for t in ch.trials if t.element == "linear"][0]
        arc = [t for t in ch.trials if t.element == "arc"][0]
        # straight edges need far more edges for the target (measured: 1024 against 8 per
        # curve at 1e-6), so the cost model predicts them dearer
        assert 1.8 < lin.order < 2.2 and lin.predicted_edges >= 32 * arc.predicted_edges
        assert lin.predicted_cost > arc.predicted_cost, ch.lines()
        assert est.target_met, est.summary()
        _honest(est, {"theta_app": ref.theta_app, "pressure_ratio": ref.pressure_ratio,
                      "h": ref.h, "pressure_oil": ref.dP_og, "pressure_droplet": ref.dP_wg,
                      "energy": ref.energy})
        assert est.error("theta_app") <= acc * ref.theta_app
        # the estimates use the measured order: the Richardson records say so
        assert est.estimates["theta_app"].order_used == pytest.approx(ch.order)


@pytest.mark.parametrize("model", ["string", "axisymmetric"])
def test_sessile_drop_with_gravity_arc_estimates_cover_the_exact_drop(model):
    """Gravity: the accuracy target picks arcs (order 4); their error bars cover the exact drop
    (lisfem.exact.young_laplace, the Young-Laplace equation with gravity shot from the apex)."""
    from lisfem.exact import young_laplace
    g, th = 2.0, math.radians(120)
    ex = young_laplace.sessile_drop_gravity(model, volume=1.0, theta_young=th, bond=g)
    with no_saddle_warnings():
        est = solve_with_element(lisfem.sessile_drop(model, gravity=g, theta_young=th,
                                                     resolution=16), accuracy=1e-9)
    assert est.element_choice.element == "arc" and 3.6 < est.element_choice.order < 4.4
    assert est.target_met, est.summary()
    half = 0.5 if model == "string" else 1.0
    _honest(est, {"energy": half * ex.energy, "pressure_drop": ex.pressure})


def test_sweep_with_arcs_continues_exactly():
    """Sweeps and continuation with arcs: a volume sweep (continuation) and an angle sweep
    (parameter continuation) stay exact (2D arcs) against lis_2d_exact."""
    from lisfem.studies.line_sweep import sweep_line
    d = math.radians
    cb = d(15)

    def build(theta_o, oil_volume):
        return lisfem.lis_droplet("string", theta_o=theta_o, theta_w=d(180) - theta_o / 2,
                                  theta_g=d(180) - theta_o / 2, theta_ow_cb=cb, theta_og_cb=cb,
                                  droplet_volume=1.0, oil_volume=oil_volume, element="arc",
                                  resolution=4)

    for name, values, fixed in (("oil_volume", [0.01, 0.02, 0.05], dict(theta_o=d(40))),
                                ("theta_o", [d(40), d(42), d(44)], dict(oil_volume=0.02))):
        with no_saddle_warnings():
            res = sweep_line(build, name, values, fixed=fixed, order=4.0, coarse=1)
        assert all(res.success)
        assert res.rows[-1]["start"] != "builder"
        for r in res.rows:
            p = {**fixed, name: r[name]}
            t = p["theta_o"]
            ex = lis_reference.lis_2d_exact(t, d(180) - t / 2, d(180) - t / 2, cb, cb,
                                            droplet_area=1.0, oil_area=p["oil_volume"])
            assert abs(r["theta_app"] - ex.theta_app) < 1e-11


def test_cli_element_flag_and_the_report(tmp_path):
    f = os.path.join(DATA, "lis_droplet_axi.fe")
    rc, text, _ = run_cli(["run", f, "--accuracy", "1e-6", "--json", str(tmp_path / "a.json")],
                          ignore_saddles=True)
    assert rc == 0, text
    assert "element: arc (chosen by the accuracy target" in text and "pilot linear" in text
    import json
    acc = json.load(open(tmp_path / "a.json"))["accuracy"]
    assert acc["element"]["element"] == "arc" and not acc["element"]["asked"]
    rc, text, _ = run_cli(["run", f, "--resolution", "16", "--element", "arc"],
                          ignore_saddles=True)
    assert rc == 0 and "element: arc (asked for)" in text, text
    rc, text, _ = run_cli(["lis", "--model", "axisymmetric", "--element", "arc", "--oil-volume",
                           "0.1", "--resolution", "4"], ignore_saddles=True)
    assert rc == 0 and "axisymmetric model, 13 vertices, 12 edges" in text, text


def test_datafile_element_line(tmp_path):
    src = open(os.path.join(DATA, "lis_droplet_axi.fe")).read().replace(
        "PARAMETER resolution = 128", "")
    good, bad = tmp_path / "good.fe", tmp_path / "bad.fe"
    good.write_text("ELEMENT linear\n" + src)
    bad.write_text("ELEMENT curvy\n" + src)
    assert lisfem.load_fe(str(good)).element == "linear"
    rc, text, _ = run_cli(["run", str(good), "--accuracy", "1e-5"], ignore_saddles=True)
    assert rc == 0 and "element: linear (asked for" in text, text
    with pytest.raises(Exception, match=r"bad.fe:1:.*ELEMENT curvy: unknown element; expected "
                                        r"one of arc, linear"):
        lisfem.load_fe(str(bad))


# --- sweeps choose their element too ---------------------------------------------------------

def test_sweep_chooses_the_element_by_the_accuracy_target():
    """``lisfem.sweep(..., accuracy=, element="auto")``: the pilots on the first point pick
    arcs for a 2D cap (exact for them), every point then meets the target, and each error bar
    covers the exact pressure (measured: 1.3e-12 relative against bars of ~1e-10)."""
    volumes = [1.0, 1.2, 1.4]
    res = lisfem.sweep(lisfem.sessile_drop, "volume", volumes,
                       fixed=dict(model="string", resolution=16, theta_young=1.2),
                       accuracy=1e-8, element="auto")
    assert res.settings["element"] == "auto" and res.settings["element_used"] == "arc"
    for r in res.rows:
        exact = reference.cap_2d_exact(r["volume"], 1.2).pressure
        assert r["element"] == "arc" and r["target_met"]
        assert abs(r["pressure_drop_best"] - exact) <= r["pressure_drop_best_error"] \
            <= 1e-8 * exact


def test_sweep_with_a_named_element_and_its_refusals():
    res = lisfem.sweep(lisfem.sessile_drop, "volume", [1.0],
                       fixed=dict(model="string", resolution=8, theta_young=1.2), element="arc")
    exact = reference.cap_2d_exact(1.0, 1.2).pressure
    r = res.rows[0]
    assert r["element"] == "arc" and abs(r["pressure_drop_extrapolated"] - exact) <= \
        max(r["pressure_drop_error"], 1e-12)
    with pytest.raises(ValueError, match="accuracy target"):
        lisfem.sweep(lisfem.sessile_drop, "volume", [1.0], element="auto",
                     fixed=dict(model="string", resolution=8))
    with pytest.raises(ValueError, match="element must be"):
        lisfem.sweep(lisfem.sessile_drop, "volume", [1.0], element="quadratic",
                     fixed=dict(model="string", resolution=8))


def test_cli_sweep_with_an_accuracy_target_chooses_the_element(tmp_path):
    """``lisfem sweep FILE --set volume=..  --accuracy A`` from the datafile's crude polygon:
    the element chosen as ``lisfem run --accuracy`` would (arcs on a 2D cap), recorded in the
    CSV, every point within its bar of the exact cap."""
    from lisfem.studies.sweep_csv import read_csv_with_settings
    csv = tmp_path / "s.csv"
    code, out, err = run_cli(["sweep", os.path.join(DATA, "sessile_drop_2d.fe"), "--set",
                              "volume=0.8:1.0:2", "--accuracy", "1e-8", "--csv", str(csv), "-q"])
    assert code == 0, err
    settings, rows, complete, ours = read_csv_with_settings(csv)
    assert ours and complete and settings["element_used"] == "arc" and len(rows) == 2
    for r in rows:
        exact = reference.cap_2d_exact(r["volume"], math.radians(60)).pressure
        assert r["element"] == "arc" and r["target_met"]
        assert abs(r["pressure_drop_best"] - exact) <= r["pressure_drop_best_error"]


def test_the_choice_does_not_depend_on_the_clock(monkeypatch):
    """The element is chosen by the cost model, not by measured seconds: a clock that makes
    every pilot look a thousand times slower, each by another factor, changes nothing (the
    bundled triple junction once flipped between elements from run to run)."""
    from lisfem.accuracy import element_choice

    scene = lisfem.triple_junction((1.0, 1.2, 0.9))
    first, _ = element_choice.choose_element(scene, 1e-6)
    ticks = iter(range(1, 10 ** 6))
    monkeypatch.setattr(element_choice.time, "perf_counter",
                        lambda: 1000.0 * next(ticks) ** 2)
    second, _ = element_choice.choose_element(scene, 1e-6)
    assert second.element == first.element
    assert [t.predicted_cost for t in second.trials] == [t.predicted_cost for t in first.trials]
