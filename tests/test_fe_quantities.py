"""Surface Evolver's named quantities and method instances (lisfem/evolver/quantities.py): the same
problems written with quantities and with bodies / constraint energies give the same
equilibrium; the commands read them; what cannot be built is refused at its line."""

import io
import math
from pathlib import Path

import numpy as np
import pytest

import lisfem
from lisfem.evolver import FeError, execute, load_fe
from lisfem.evolver.engine import Engine
from lisfem.evolver.solve_file import prepare_scene, run_file

from helpers import fe_error, line_of, load_script, square_fe

ROOT = Path(__file__).resolve().parents[1]
DROP = ROOT / "datafiles" / "sessile_drop_2d.fe"
DROP_Q = ROOT / "datafiles" / "sessile_drop_2d_quantities.fe"

def test_wetting_by_vertex_scalar_integral_is_the_level_set_energy():
    """sessile_drop_2d.fe (a body, a constraint ENERGY) and its named-quantity form (a FIXED
    edge_area quantity, a vertex_scalar_integral wetting energy): the same equilibrium on the
    same mesh (measured: identical to the last digit)."""
    a = lisfem.minimize(prepare_scene(DROP))
    b = lisfem.minimize(prepare_scene(DROP_Q))
    assert a.success and b.success
    assert abs(a.energy - b.energy) < 1e-12
    assert abs(a.pressures["drop"] - b.pressures["area"]) < 1e-10
    np.testing.assert_allclose(a.scene.vertices, b.scene.vertices, atol=1e-10)


def test_quantity_drop_default_run_gives_the_exact_circle():
    """The accuracy-driven default solve of the quantity form: the pressure ``area.pressure``
    is the exact 1/R of the circular cap (R^2 (t - sin t cos t) = 1, t = 60 deg)."""
    t = math.radians(60)
    R = math.sqrt(1 / (t - math.sin(t) * math.cos(t)))
    model, eng = run_file(str(DROP_Q), accuracy=1e-6, out=io.StringIO())
    q = eng.quantities()
    assert q["area"]["kind"] == "fixed" and q["area"]["target"] == 0.5
    assert abs(q["area"]["value"] - 0.5) < 1e-12
    est = eng.estimate
    p = est.best("pressure_area")
    assert abs(p * R - 1) < 1e-6                     # the accuracy target, 1e-6 relative
    assert abs(est.best("energy") / (R * (t - math.sin(t) * math.cos(t))) - 1) < 1e-6
    # the wetting energy's value is -cos(t) * (the contact vertex's x)
    x_contact = eng.scene.vertices[eng.scene.landmarks["contact"], 0]
    assert abs(q["wetting"]["value"] + math.cos(t) * x_contact) < 1e-14


def test_edge_length_energy_is_a_tension_and_area_a_body():
    """``edge_length`` with MODULUS 2 (GLOBAL) on tension-0 edges and a FIXED ``edge_area``
    without a BODIES section solve as tension-2 edges around a body of that area."""
    q = square_fe(header="quantity area fixed = 1.5 method edge_area\n"
                         "quantity len energy modulus 2 method edge_length global",
                  edges="tension 0 area")
    body = square_fe(edges="tension 2", tail="faces\n1 1 2 3 4\nbodies\n1 1 volume 1.5")
    out = []
    for text in (q, body):
        m = load_fe(text)
        eng = Engine(m.scene)
        execute(m, "r; r; r; g 20", eng, io.StringIO())
        out.append((eng.total_energy, sorted(eng.pressures.values())))
    assert abs(out[0][0] - out[1][0]) < 1e-12
    assert abs(out[0][1][0] - out[1][1][0]) < 1e-10
    # the exact circle of area 1.5 and tension 2: energy 2 * 2 sqrt(pi A), pressure 2 / R
    assert abs(out[0][0] / (4 * math.sqrt(math.pi * 1.5)) - 1) < 2e-3     # 32 edges: 1.6e-3


def test_commands_read_and_set_quantities():
    text = square_fe(header="method_instance a1 method edge_area\n"
                            "quantity area fixed = 1.5 method a1\n"
                            "quantity len info_only method edge_length global",
                     edges="area", tail="read\n")
    m = load_fe(text)
    eng = Engine(m.scene)
    out = io.StringIO()
    execute(m, "r; r; g 20; print area.value; print len.value; print area.target; "
               "set quantity area target 2; g 10; print area.value; "
               "area.target := 1.5; g 10; printf \"%.12f\\n\", area.pressure; list quantities; v",
            eng, out)
    lines = out.getvalue().splitlines()
    assert float(lines[0]) == pytest.approx(1.5, abs=1e-12)
    perimeter = float(lines[1])
    assert 2 * math.sqrt(math.pi * 1.5) < perimeter < 4 * math.sqrt(1.5)
    assert float(lines[2]) == 1.5 and float(lines[3]) == pytest.approx(2, abs=1e-12)
    assert abs(float(lines[4]) - 1 / math.sqrt(1.5 / math.pi)) < 0.05   # 16 edges
    assert sum("len" in ln and "info_only" in ln for ln in lines) == 2   # list + v
    with pytest.raises(FeError, match="quantity 'vol' does not exist"):
        execute(m, "print vol.value", eng, io.StringIO())
    with pytest.raises(FeError, match="not FIXED"):
        execute(m, "set quantity len target 3", eng, io.StringIO())


def test_modulus_of_a_fixed_area_quantity():
    """MODULUS m scales the value: ``value = m * area = target``, and the pressure is
    ``dE/d value`` (the body's pressure / m)."""
    base = square_fe(header="quantity area fixed = 1.5 method edge_area", edges="area")
    scaled = square_fe(header="quantity area fixed = 3 modulus 2 method edge_area", edges="area")
    vals = []
    for text in (base, scaled):
        m = load_fe(text)
        eng = Engine(m.scene)
        execute(m, "r; r; g 20", eng, io.StringIO())
        vals.append(eng.quantities()["area"])
    assert vals[1]["value"] == pytest.approx(3, abs=1e-12)
    assert vals[1]["pressure"] == pytest.approx(vals[0]["pressure"] / 2, rel=1e-12)


def test_unbuildable_and_3d_only_methods_are_refused_at_their_line():
    cases = [
        ("quantity k energy method knot_energy global", "3D-only", "knot_energy"),
        ("quantity s energy method sq_torsion global", "3D-only", "sq_torsion"),
        ("quantity q energy method frobnicate", "METHOD frobnicate is not supported",
         "frobnicate"),
        ("quantity q energy method edge_scalar_integral", "needs SCALAR_INTEGRAND",
         "edge_scalar_integral"),
        ("quantity q energy method edge_scalar_integral global\nscalar_integrand: sqrt(x - 2)",
         "not finite", "edge_scalar_integral"),
        ("quantity q info_only method vertex_scalar_integral global\nscalar_integrand: log(x)",
         "not finite", "vertex_scalar_integral"),
        ("quantity q fixed = 1 method edge_vector_integral\nvector_integrand:\nq1: 0\nq2: x\n"
         "method edge_area", "one edge-integral METHOD", "quantity q"),
        ("quantity q energy method edge_vector_integral\nvector_integrand:\nq2: x",
         "Q1", "q2: x"),
        ("quantity q energy function 2*x", "FUNCTION quantities", "function"),
        ("quantity q conserved method edge_area", "CONSERVED", "conserved"),
        ("quantity q energy method vertex_scalar_integral", "needs SCALAR_INTEGRAND",
         "vertex_scalar_integral"),
        ("quantity q energy method edge_area\nscalar_integrand: x", "does not belong",
         "scalar_integrand"),
        ("quantity q fixed = 4 method edge_length global", "FIXED total length", "quantity q"),
        ("quantity q fixed = 4 method vertex_scalar_integral global\nscalar_integrand: x",
         "a FIXED quantity lisfem can build", "quantity q"),
        ("quantity q energy method edge_area\nquantity q energy method edge_length global",
         "twice", "edge_length"),
    ]
    for decl, words, needle in cases:
        text = square_fe(header=decl)
        e = fe_error(text)
        assert words in e.message, (decl, e.message)
        assert e.line == line_of(text, needle)[0], (decl, str(e))


def test_element_attachment_errors():
    text = square_fe(header="method_instance w method vertex_scalar_integral\n"
                            "scalar_integrand: x", edges="w")
    e = fe_error(text)
    assert "applies to vertices" in e.message and e.line == line_of(text, "1 1 2 w")[0]
    e = fe_error(square_fe(edges="nosuch"))
    assert "unknown edge attribute" in e.message


def _se_axi_file(tmp_path):
    """The Surface Evolver file of the axisymmetric LIS droplet as named quantities (written by
    benchmarks/bench_se_axi.py from datafiles/lis_droplet_axi.fe), and that module."""
    mod = load_script("benchmarks/bench_se_axi.py", "bench_se_axi_q")
    out = tmp_path / "lis_droplet_axi_se.fe"
    out.write_text(mod.se_axi_datafile((ROOT / "datafiles" / "lis_droplet_axi.fe").read_text()))
    return out, mod


def test_se_axi_quantities_are_typed_declarations(tmp_path):
    from lisfem.evolver.reader import Reader
    path, _ = _se_axi_file(tmp_path)
    d = Reader(path.read_text(), str(path), None).read()
    assert {q.kind for q in d.quantities.values()} == {"energy", "fixed"}
    vol = d.quantities["vol_droplet"]
    assert vol.target == 1 and vol.instances[0].method == "edge_vector_integral"
    q2 = vol.instances[0].integrands["q2"]
    assert q2.numpy(np.array([2.0]), np.array([0.0]))[0] == pytest.approx(4 * math.pi)
    assert any(sign == -1 for e in d.edges for name, sign, _ in e.quantities)
    assert not d.bodies


def test_se_axi_quantities_are_the_native_axisymmetric_model(tmp_path):
    """Surface Evolver's named-quantity form of the axisymmetric droplet (string model,
    integrals 2 pi gamma x ds and pi x^2 dy) and lisfem's AXISYMMETRIC model, on the same
    meshes: the file's own start, then bench_se_axi's schedule (``g 2000; hessian; hessian``,
    twice ``r; g 2000; hessian; hessian``)."""
    path, mod = _se_axi_file(tmp_path)
    se, native = load_fe(path), load_fe(mod.DATAFILE)
    from lisfem.model.integrals import energy
    np.testing.assert_array_equal(se.scene.vertices, native.scene.vertices)
    assert abs(energy(se.scene) - energy(native.scene)) < 1e-12        # measured 0
    engines = []
    for m in (se, native):
        eng = Engine(m.scene)
        execute(m, mod.se_schedule(2), eng, io.StringIO())
        engines.append(eng)
    a, b = engines
    np.testing.assert_allclose(a.scene.vertices, b.scene.vertices, atol=1e-10)
    assert abs(a.total_energy - b.total_energy) < 1e-12                # measured 6.7e-15
    q = a.quantities()
    for name, body in (("vol_droplet", "droplet"), ("vol_oil", "oil")):
        assert abs(q[name]["value"] - b.volume(body)) < 1e-12
        assert abs(q[name]["pressure"] / b.pressure(body) - 1) < 1e-10  # measured 3e-15


def test_se_axi_quantities_pinned_run_agrees_with_native_to_its_error_bars(tmp_path):
    """``lisfem run`` on both files (PARAMETER resolution 128, the pinned mesh): the energies
    agree to 1e-12, the pressures to far inside their estimated errors."""
    path, mod = _se_axi_file(tmp_path)
    _, a = run_file(str(path), out=io.StringIO())
    _, b = run_file(mod.DATAFILE, out=io.StringIO())
    from lisfem.cli.output import reported
    ra, rb = reported(a), reported(b)
    assert abs(ra["energy"] - rb["energy"]) < 1e-12                    # measured 8.9e-15
    for name, body in (("vol_droplet", "droplet"), ("vol_oil", "oil")):
        err = rb["pressure_errors"][body]
        assert abs(ra["pressures"][name] - rb["pressures"][body]) < 0.01 * err  # 1e-7 of it
        assert ra["pressure_errors"][name] == pytest.approx(err, rel=1e-3)


@pytest.mark.slow
def test_se_axi_quantities_accuracy_run_gives_the_young_laplace_pressures(tmp_path):
    """The accuracy-driven run (``--accuracy 1e-6``) of the named-quantity file: the pressures
    are the Young-Laplace shooting reference's to 1e-5 (measured 1.6e-8 and 7.3e-8)."""
    path, mod = _se_axi_file(tmp_path)
    model, eng = run_file(str(path), accuracy=1e-6, out=io.StringIO())
    est = eng.estimate
    assert est.target_met
    ref = mod.reference_answer(model.parameters)
    for name, exact in (("vol_droplet", ref.dP_wg), ("vol_oil", ref.dP_og)):
        assert abs(est.best(f"pressure_{name}") / exact - 1) < 1e-5
    assert abs(est.best("energy") / ref.energy - 1) < 1e-5             # measured 1.6e-8


def test_json_lists_the_quantities(tmp_path):
    import json
    from lisfem.cli import main
    out = tmp_path / "q.json"
    assert main(["run", str(DROP_Q), "--json", str(out), "-q"], out=io.StringIO()) == 0
    q = json.loads(out.read_text())["quantities"]
    assert set(q) == {"area", "wetting"}
    assert q["area"]["target"] == 0.5 and q["area"]["pressure_error"] > 0
    assert q["wetting"]["pressure"] is None and q["wetting"]["kind"] == "energy"


def test_integrand_methods_against_their_closed_forms():
    """Length written as ``edge_general_integral sqrt(x3^2 + x4^2)`` and the area as
    ``edge_vector_integral (-y, 0)`` (FIXED): the same equilibrium as tension-1 edges around a
    body; an INFO_ONLY ``edge_scalar_integral 1`` is the perimeter, and an ENERGY
    ``edge_scalar_integral`` of ``y`` is the exact integral of the straight edges."""
    decl = ("quantity len energy method edge_general_integral global\n"
            "scalar_integrand: sqrt(x3^2 + x4^2)\n"
            "quantity area fixed = 1.5 method edge_vector_integral\n"
            "vector_integrand:\nq1: -y\nq2: 0\n"
            "quantity per info_only method edge_scalar_integral global\nscalar_integrand: 1\n"
            "quantity ym info_only method edge_scalar_integral global\nscalar_integrand: y")
    q = square_fe(header=decl, edges="tension 0 area")
    body = square_fe(tail="faces\n1 1 2 3 4\nbodies\n1 1 volume 1.5")
    m = load_fe(q)
    vals = Engine(m.scene).quantities()
    assert vals["per"]["value"] == pytest.approx(4, abs=1e-14)
    assert vals["ym"]["value"] == pytest.approx(0 + 0.5 + 1 + 0.5, abs=1e-14)
    assert vals["area"]["value"] == pytest.approx(1, abs=1e-14)
    out = []
    for text in (q, body):
        m = load_fe(text)
        eng = Engine(m.scene)
        execute(m, "r; r; r; g 20", eng, io.StringIO())
        out.append((eng.total_energy, sorted(eng.pressures.values()), eng))
    assert abs(out[0][0] - out[1][0]) < 1e-12
    assert abs(out[0][1][0] - out[1][1][0]) < 1e-10
    assert out[0][2].quantities()["per"]["value"] == pytest.approx(out[0][0], abs=1e-12)
