"""Named quantities on surfaces (SOAPFILM files): :mod:`lisfem.model.surface_quantities`, the
reader (:mod:`lisfem.evolver.soapfilm_quantities`) and the assembly's rows and energies
(:mod:`lisfem.assembly.surface_problem`), each against a closed form or Surface Evolver 2.70.

Files (tests/fe_files/soapfilm/README.md): ``quant_box.fe`` (lisfem-written: the unit cube
with one quantity of each method, their closed forms in its header) and Surface Evolver's
dump of it right after reading; ``qmound.fe`` (Surface Evolver's example: mound.fe with its
volume as a FIXED ``facet_vector_integral`` quantity and gravity 1) and its dump after
``gogo``.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from helpers import ROOT, fe_error, line_of, mutant, no_saddle_warnings, run_cli
from lisfem.evolver.errors import FeError
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.evolver.datafile import load_datafile
from lisfem.mesh.triangles import refine
from lisfem.model import facets as F
from lisfem.model import surface_integrals as SI
from lisfem.model import surface_quantities as SQ

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"

#: quant_box.fe's quantities: the closed form on the unit cube (the file's header) and
#: Surface Evolver 2.70's value of the file's mesh (``printf "%.17g", name.value`` right after
#: reading: its own cubature's round-off is up to 4e-15 relative)
BOX = {"flux": (0.5, 0.49999999999999806), "xsq": (7 / 3, 2.3333333333333246),
       "loop": (1.0, 0.99999999999999978), "len2": (5 / 3, 1.6666666666666663),
       "top": (2.0, 1.9999999999999918), "topdown": (-1.0, -0.99999999999999589),
       "vol": (1.0, 0.99999999999999589)}
#: Surface Evolver 2.70 on qmound.fe after ``gogo`` (``printf "%.15g"``): total_energy,
#: vol.pressure; the same as mound.fe's body after ``G 1; gogo`` (4.12755007960291,
#: 2.93143486580848)
QMOUND_GOGO = (4.12755007960292, 2.93143486580849)


def _z_field(x, y, z, xp):
    return (0.0 * x, 0.0 * x, z)


def test_triangle_rule_is_exact_to_its_degree():
    """Every monomial ``x^a y^b`` of degree up to ``order`` over the reference triangle, whose
    mean is ``2 a! b! / (a + b + 2)!`` (measured error at most 2.2e-16)."""
    for order in range(0, 9):
        bary, w = F.triangle_rule(order)
        assert w.sum() == pytest.approx(1.0, abs=1e-15) and np.all(w > 0)
        for a in range(order + 1):
            for b in range(order + 1 - a):
                exact = 2 * math.factorial(a) * math.factorial(b) / math.factorial(a + b + 2)
                got = float(np.sum(w * bary[:, 1] ** a * bary[:, 2] ** b))
                assert got == pytest.approx(exact, abs=1e-14), (order, a, b)


@pytest.mark.parametrize("name", sorted(BOX))
def test_each_method_against_its_closed_form_and_surface_evolver(name):
    """quant_box.fe: each quantity's value on the file's mesh equals its closed form and
    Surface Evolver's value, and so do those of the mesh refined twice (the listed faces'
    labels and the listed edges' constraint carried to the new facets and edges; flat faces
    and polynomial integrands, so the rules are exact). Measured: at most 1.9e-16 from the
    closed forms."""
    s = load_datafile(str(SOAP / "quant_box.fe")).surface
    exact, se = BOX[name]
    assert SQ.values(s)[name] == pytest.approx(exact, rel=1e-14)
    assert SQ.values(s)[name] == pytest.approx(se, rel=1e-14)
    fine = refine(refine(s))
    assert fine.n_facets == 16 * s.n_facets
    assert SQ.values(fine)[name] == pytest.approx(exact, rel=1e-14)


def test_surface_evolvers_dump_of_the_box_reads_the_same_quantities():
    """Surface Evolver's dump of quant_box.fe (its faces split, the attachments written on
    each triangle, ``quantity top;`` forward declarations): the same values."""
    s = load_datafile(str(SOAP / "quant_box_read.dmp")).surface
    for name, (exact, _) in BOX.items():
        assert SQ.values(s)[name] == pytest.approx(exact, rel=1e-14), name


def _box_pair():
    """quant_box.fe's cube with its volume held (a) by the body (target 1) and (b) by a FIXED
    quantity ``vol`` (the flux of (0, 0, z), GLOBAL), at vertices moved off the cube."""
    s = load_datafile(str(SOAP / "quant_box.fe")).surface
    rng = np.random.default_rng(7)
    x = s.vertices.copy()
    x[~s.fixed] += 0.05 * rng.uniform(-1, 1, (int((~s.fixed).sum()), 3))
    x[np.array([0 in c for c in s.vertex_constraints]), 2] = 0.0
    s = s.with_vertices(x)
    body = replace(s, terms=(), bodies=(replace(s.bodies[0], target=1.0),))
    q = SQ.SurfaceQuantity("vol", "fixed", (SQ.QuantityMethod("facet_vector_integral",
                                                              _z_field),), target=1.0)
    return body, replace(s, terms=(q,)), x


def test_fixed_flux_quantity_is_the_volume_constraint():
    """The FIXED flux of (0, 0, z) through every facet is the body's volume row: the same
    value, Jacobian and Lagrangian Hessian (at the multiplier 2.5) as the body's, from
    independent kernels (the facet content's and the quantity's cubature). Measured: equal
    to 0 (value), 4.8e-16 (Jacobian), 1.4e-16 (Hessian) of their largest entry."""
    body, quant, x = _box_pair()
    pb, pq = SurfaceProblem(body), SurfaceProblem(quant)
    assert pq.body_names == ("vol",) and pb.body_names == ("body1",)
    eb, vb, jb = pb.values(x, derivatives=True)
    eq, vq, jq = pq.values(x, derivatives=True)
    assert eq == pytest.approx(eb, rel=1e-14)
    np.testing.assert_allclose(vq, vb, rtol=1e-14)
    np.testing.assert_allclose(jq, jb, rtol=0, atol=1e-14 * np.abs(jb).max())
    lb, lq = pb.linearize(x, [2.5]), pq.linearize(x, [2.5])
    np.testing.assert_allclose(lq.grad, lb.grad, rtol=0, atol=1e-14 * np.abs(lb.grad).max())
    hb, hq = lb.hess.toarray(), lq.hess.toarray()
    np.testing.assert_allclose(hq, hb, rtol=0, atol=1e-14 * np.abs(hb).max())


def test_energy_flux_quantity_is_a_prescribed_pressure():
    """An ENERGY quantity ``-P * flux of (0, 0, z)`` (MODULUS ``-P``) is the energy ``-P V`` of
    a body of prescribed pressure ``P``: the same energy (also in NumPy), gradient and Hessian
    (measured: 0, 4.2e-16 NumPy; 2.9e-16 and 9.7e-17 of the largest entry)."""
    body, _, x = _box_pair()
    P = 1.7
    pres = replace(body, bodies=(replace(body.bodies[0], target=None, pressure=P),))
    q = SQ.SurfaceQuantity("work", "energy", (SQ.QuantityMethod("facet_vector_integral",
                                                                _z_field),), modulus=-P)
    quant = replace(pres, bodies=(replace(pres.bodies[0], pressure=None),), terms=(q,))
    lb, lq = SurfaceProblem(pres).linearize(x, []), SurfaceProblem(quant).linearize(x, [])
    assert lq.energy == pytest.approx(lb.energy, rel=1e-14)
    assert SI.energy(quant) == pytest.approx(lb.energy, rel=1e-14)      # NumPy, independent
    np.testing.assert_allclose(lq.grad, lb.grad, rtol=0, atol=1e-14 * np.abs(lb.grad).max())
    np.testing.assert_allclose(lq.hess.toarray(), lb.hess.toarray(), rtol=0,
                               atol=1e-14 * np.abs(lb.hess.toarray()).max())


def test_qmound_dump_energy_is_surface_evolvers():
    """Surface Evolver's dump of qmound.fe after ``gogo``: lisfem's energy of its vertices
    equals the dump's total energy (measured 8.6e-16 relative; the issue asks 1e-10), the
    quantity ``vol`` is 1 and its LAGRANGE_MULTIPLIER is read (the start, not used)."""
    m = load_datafile(str(SOAP / "qmound_gogo.dmp"))
    s = m.surface
    assert SI.energy(s) == pytest.approx(m.dump["total_energy"], rel=5e-11)
    assert m.dump["total_energy"] == QMOUND_GOGO[0]
    assert SQ.values(s)["vol"] == pytest.approx(1.0, rel=1e-13)
    assert s.metadata["quantity_start_pressure"] == {"vol": QMOUND_GOGO[1]}


#: Surface Evolver 2.70 on tankex.fe (``printf "%.17g"``): total_energy and arb_grav.value
#: as read; after ``g 10; r; g 10`` (the state of tankex_g10rg10.dmp); after 2000 more ``g``
#: on that mesh (converged: 2000 more change no digit), with body[1].pressure
TANKEX = {"read": (2.3572361663282546, 0.0),
          "g10rg10": (1.7422380522069327, -0.21485554928222533),
          "converged": (1.6376204014632516, -0.24127703043213711, -1.1905150899148711)}


@pytest.mark.parametrize("name, key", [("tankex.fe", "read"), ("tankex_g10rg10.dmp", "g10rg10")])
def test_tankex_energy_with_its_gravity_quantity_is_surface_evolvers(name, key):
    """tankex.fe (gravity along y as an ENERGY ``facet_vector_integral``, beside CONVEX gap
    energy and the walls' ENERGY and CONTENT integrands) as read and Surface Evolver's dump
    after ``g 10; r; g 10``: lisfem's energy and the quantity's value equal Surface Evolver's
    (measured: 0 and 6.4e-16 relative; the quantity -0.21485554928 to 6.1e-16)."""
    s = load_datafile(str(SOAP / name)).surface
    energy, grav = TANKEX[key]
    assert SI.energy(s) == pytest.approx(energy, rel=1e-13)
    assert SQ.values(s)["arb_grav"] == pytest.approx(grav, rel=1e-13, abs=1e-15)


_TET = ("vertices\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\nedges\n1 1 2\n2 2 3\n3 3 1\n4 1 4\n"
        "5 2 4\n6 3 4\nfaces\n1 -3 -2 -1\n2 1 5 -4\n3 2 6 -5\n4 3 4 -6\nbodies\n1 1 2 3 4\n")


@pytest.mark.parametrize("text, words, at", [
    ("quantity q energy method edge_length global\n" + _TET,
     "named quantities with METHOD edge_length are not supported in lisfem's SOAPFILM", "edge_length"),
    ("quantity q energy method facet_area global\n" + _TET,
     "METHOD facet_area is not supported by lisfem", "facet_area"),
    ("quantity q energy method edge_scalar_integral\nscalar_integrand: 1\n"
     + _TET.replace("1 1 2\n", "1 1 2 q\n"),
     "not exactly the edges of one constraint", "edge_scalar_integral"),
    ("quantity q energy method facet_scalar_integral global\nscalar_integrand: 1\n"
     + _TET.replace("1 0 0 0\n", "1 0 0 0 q\n"), "a named quantity on a vertex", "0 q"),
])
def test_unsupported_quantities_are_refused_by_file_line_and_name(text, words, at):
    with pytest.raises(FeError) as info:
        load_datafile(text)
    e = info.value
    assert words in e.message and e.line == line_of(text, at)[0], str(e)


def test_a_facet_method_in_a_string_file_is_refused():
    text = ("SPACE_DIMENSION 2\nquantity q energy method facet_scalar_integral global\n"
            "scalar_integrand: 1\nvertices\n1 0 0\n2 1 0\n3 0 1\nedges\n1 1 2\n2 2 3\n"
            "3 3 1\n")
    e = fe_error(text)
    assert "needs the SOAPFILM model" in e.message, str(e)
    assert e.line == line_of(text, "facet_scalar_integral")[0]


# --- solves (slow: each several seconds of compiling and Newton steps) ---------------------------

def _mound_with_gravity_1():
    """mound.fe with gravity 1 (its constraints hold no ``G``): the body-volume twin of
    qmound.fe."""
    m = load_datafile(str(SOAP / "mound.fe"))
    return replace(m.surface, gravity=1.0)


@pytest.mark.slow
def test_qmound_on_its_mesh_equals_mound_with_gravity():
    """Newton on the file's mesh: qmound.fe (volume held by the FIXED quantity) and mound.fe
    with gravity 1 (held by the body) reach the same minimum, and the quantity's multiplier is
    the body's pressure. Measured: energies 4.3170206 equal to 2.1e-16, multiplier and
    pressure 3.0580481 equal to 4.4e-16 relative."""
    from lisfem.solver.surface_driver import newton
    q = newton(load_datafile(str(SOAP / "qmound.fe")).surface)
    b = newton(_mound_with_gravity_1())
    assert q.success and b.success
    assert q.energy == pytest.approx(b.energy, rel=1e-12)
    assert q.pressures["vol"] == pytest.approx(b.pressures["body1"], rel=1e-12)


@pytest.mark.slow
def test_qmound_levels_against_mound_within_the_bars(tmp_path):
    """``lisfem run qmound.fe`` (three levels, error bars) against mound.fe at gravity 1: the
    same energy and pressure (the multiplier of ``vol``), within the bars (measured: 4.128 ±
    0.014 and 2.9313 ± 0.0093 both, the energies equal, the multipliers to 1.7e-14: the
    meshes differ only in the display facet, refined in qmound.fe, which carries no
    energy)."""
    import json
    out = {}
    mound_g1 = tmp_path / "mound_g1.fe"
    mound_g1.write_text((SOAP / "mound.fe").read_text().replace(
        "gravity_constant 0", "gravity_constant 1"))
    for name, path in (("q", SOAP / "qmound.fe"), ("b", mound_g1)):
        js = tmp_path / f"{name}.json"
        with no_saddle_warnings():
            code, _, err = run_cli(["run", str(path), "-q", "--json", str(js)])
        assert code == 0, err
        out[name] = json.loads(js.read_text())
    q, b = out["q"], out["b"]
    pq = next(r for r in q["quantities"] if r["name"] == "vol")
    pb = b["bodies"][0]
    assert abs(q["energy"] - b["energy"]) <= min(q["energy_error"], b["energy_error"])
    assert abs(pq["multiplier"] - pb["pressure"]) <= min(pq["multiplier_error"],
                                                          pb["pressure_error"])
    assert q["energy"] == pytest.approx(b["energy"], rel=1e-12)
    assert pq["multiplier"] == pytest.approx(pb["pressure"], rel=1e-12)


@pytest.mark.slow
def test_qmound_gogo_and_its_dump_end_at_or_below_surface_evolver():
    """``lisfem run qmound.fe --commands gogo`` and Newton on Surface Evolver's own dump after
    ``gogo`` both converge at or below Surface Evolver's energy 4.12755007960292 (measured:
    4.1255422 both, the same mesh: Surface Evolver leaves its vertices unrelaxed along the
    surface, as on mound.fe)."""
    for argv in (["run", str(SOAP / "qmound.fe"), "--commands", "gogo", "--json", "-"],
                 ["run", str(SOAP / "qmound_gogo.dmp"), "--json", "-"]):
        import json
        with no_saddle_warnings():
            code, text, err = run_cli(argv)
        assert code == 0, err
        rec = json.loads(text[text.index("{"):])
        assert rec["success"] and rec["energy"] <= QMOUND_GOGO[0]
        vol = next(r for r in rec["quantities"] if r["name"] == "vol")
        assert vol["value"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.slow
def test_qmound_gogo2_sets_the_angle_and_ends_below_surface_evolver():
    """``gogo2`` (``angle := 45``: the file re-read at the new PARAMETER, its quantity
    rebuilt; ``re; g 5; V; V; r; ...``) converges below Surface Evolver's energy for the same
    commands, 2.03185998802746 (its ``vol.pressure`` 1.45952273791098; measured: lisfem
    2.0306739, multiplier 1.454082, 27 Newton iterations)."""
    import json
    with no_saddle_warnings():
        code, text, err = run_cli(["run", str(SOAP / "qmound.fe"), "--commands", "gogo2",
                                   "--json", "-"])
    assert code == 0, err
    rec = json.loads(text[text.index("{"):])
    assert rec["success"] and rec["energy"] <= 2.03185998802746
    vol = next(r for r in rec["quantities"] if r["name"] == "vol")
    assert vol["value"] == pytest.approx(1.0, rel=1e-12)


def test_mutated_quantity_files_raise_only_feerror():
    """The reader's contract on damaged input, for the quantities' grammar and attachments: a
    Surface whose quantities evaluate (or say which element is not finite) or an FeError, never
    another exception (200 mutants of quant_box.fe, qmound.fe and tankex.fe, seed 7; measured
    with 400: 68 read, 332 refused, no other exception)."""
    import random
    from lisfem.evolver.errors import FeError
    sources = [(SOAP / n).read_text() for n in ("quant_box.fe", "qmound.fe", "tankex.fe")]
    rng = random.Random(7)
    words = ["-", "q1:", "q2:", "q3:", "scalar_integrand:", "vector_integrand:", "quantity",
             "method", "global", "modulus 2", "fixed = 1", "energy", "info_only", "top",
             "top-", "loop", "vol", "facet_vector_integral", "edge_scalar_integral",
             "edge_length", "constraint 1", "\n", "x", "z", "faces", "edges", "volconst 1",
             "0", "1e308", "lagrange_multiplier 1"]
    refused = 0
    for _ in range(200):
        text = mutant(sources, words, rng)
        try:
            m = load_datafile(text)
        except FeError:
            refused += 1
            continue
        if hasattr(m, "surface"):
            try:
                SQ.values(m.surface)
            except ValueError as exc:          # a non-finite integrand, named
                assert "is not finite on" in str(exc)
    assert 0 < refused < 200


@pytest.mark.slow
def test_a_parameter_in_a_quantity_integrand_is_differenced_not_dropped(tmp_path):
    """A PARAMETER inside a quantity's integrand (``q3: qz*z``) or its target (``fixed = vp``)
    is interim: the file re-read at ``p +/- h`` and differenced, never a zero derivative (it
    was 0 for ``qz`` before: the integrand's use went unseen). With ``qz * V = vp`` held,
    ``dE*/dvp = lambda`` (the multiplier from the solve, ``dE*/d target``) and, as the volume
    is ``vp / qz`` and ``lambda = p / qz`` with p the drop's pressure, ``dE*/dqz = p dV/dqz =
    -(vp / qz) lambda`` (measured at vp = 1.5, qz = 1.2: 1.1e-11 and 1.4e-11 relative)."""
    import json
    text = (SOAP / "qmound.fe").read_text()
    text = text.replace("PARAMETER angle = 90", "PARAMETER angle = 90\nPARAMETER vp = 1.5\n"
                        "PARAMETER qz = 1.2", 1)
    text = text.replace("fixed = 1 method", "fixed = vp method", 1)
    assert "q3:  z" in text
    path = tmp_path / "qparam.fe"
    path.write_text(text.replace("q3:  z", "q3:  qz*z", 1))
    with no_saddle_warnings():
        code, out, err = run_cli(["run", str(path), "--refine", "0", "--sensitivity", "vp,qz",
                                  "--json", "-"])
    assert code == 0, err
    rec = json.loads(out[out.index("{"):])
    lam = next(r for r in rec["quantities"] if r["name"] == "vol")["multiplier"]
    dE = rec["sensitivities"]["energy"]
    assert rec["sensitivity_methods"]["qz"].startswith("interim")
    assert "QUANTITY vol" in rec["sensitivity_methods"]["qz"]
    assert dE["vp"] == pytest.approx(lam, rel=5e-11)
    assert dE["qz"] == pytest.approx(-(1.5 / 1.2) * lam, rel=5e-11)


#: Surface Evolver 2.70 on gravity_quantity.fe (``printf "%.17g"``: total_energy, gq.value)
#: after each step of GRAVITY_SCRIPT: G = 2, 0, 0 (``kk := 2`` after ``gravity off``), 0
#: (``recalc``), 2 (``gravity on``, kk = 2), 0 (``G 3; gravity off``), 3 (``gravity on``),
#: 0 (``G 0; gravity on``: on with the constant 0)
GRAVITY_SE = [(11.999999999999984, 3.9999999999999849), (5.0, 0.0), (5.0, 0.0), (5.0, 0.0),
              (15.99999999999997, 7.9999999999999698), (5.0, 0.0),
              (21.499999999999954, 11.999999999999956), (5.0, 0.0)]
GRAVITY_STEPS = [(2, 1), (0, 1), (0, 2), (0, 2), (2, 2), (0, 2), (3, 2), (0, 2)]   # (G, kk)
GRAVITY_SCRIPT = ("gravity off; P kk := 2; P recalc; P gravity on; P G 3; gravity off; P "
                  "gravity on; P G 0; gravity on; P")


def test_g_in_integrands_follows_gravity_off_on_and_g_as_in_surface_evolver():
    """``G`` in a named quantity's integrand (and in a constraint's ENERGY integrand) is the
    gravity constant in effect, as in Surface Evolver: 0 after ``gravity off``, also when a
    PARAMETER assignment rebuilds the integrands afterwards (it re-read the file's G before),
    the last constant after ``gravity on``, ``v`` after ``G v``. Each printed energy and
    quantity value equals the closed form ``5 + (3/2 + 2 kk) G`` (the file's header) and
    Surface Evolver 2.70's (measured: equal to the closed form to the last digit; Surface
    Evolver's cubature differs from it by up to 1.6e-15 relative; 1e-13 keeps the bound above
    round-off, as the other energy comparisons here)."""
    p = 'printf "E %.17g %.17g\\n", total_energy, gq.value;'
    script = p + " " + GRAVITY_SCRIPT.replace("P", p)
    code, out, err = run_cli(["run", str(SOAP / "gravity_quantity.fe"), "--commands", script])
    assert code == 3, err                       # the script ends with no solve
    printed = [tuple(map(float, line.split()[1:])) for line in out.splitlines()
               if line.startswith("E ")]
    assert len(printed) == len(GRAVITY_SE)
    for (energy, gq), (g, kk), (se_energy, se_gq) in zip(printed, GRAVITY_STEPS, GRAVITY_SE):
        assert energy == pytest.approx(5 + (1.5 + 2 * kk) * g, rel=1e-13, abs=1e-13)
        assert gq == pytest.approx(2 * kk * g, rel=1e-13, abs=1e-13)
        assert energy == pytest.approx(se_energy, rel=1e-13, abs=1e-13)
        assert gq == pytest.approx(se_gq, rel=1e-13, abs=1e-13)


def test_gravity_off_in_the_read_section_sets_g_in_the_quantities_too(tmp_path):
    """A READ section's ``gravity off`` (applied before the default solve,
    :func:`lisfem.evolver.solve_surface.prepare_surface`) sets G to 0 in a named quantity's
    integrand as in the constraints': gravity_quantity.fe's energy is then its area 5 and its
    quantity 0 (it kept G = 2 before: 4)."""
    from lisfem.evolver.solve_surface import prepare_surface
    path = tmp_path / "gq_off.fe"
    path.write_text((SOAP / "gravity_quantity.fe").read_text() + "\nread\ngravity off\n")
    surface, notes = prepare_surface(load_datafile(str(path)))
    assert SQ.values(surface)["gq"] == 0.0
    assert SI.energy(surface) == pytest.approx(5.0, rel=1e-13)
    assert any("gravity off" in n for n in notes)


def test_a_surface_script_reads_and_sets_a_quantity():
    """On a surface, ``name.value`` is the quantity at the current vertices (qmound.fe's
    ``vol``: its cube's volume, exactly 1 as read), ``set quantity vol target v`` changes the
    FIXED quantity's target and marks the state as changed (exit 3 without a solve after it),
    and ``gravity off`` (which rebuilds the quantities with ``G = 0``) keeps that target;
    before, the surface engine had no quantities (``name.value`` was refused)."""
    p = 'printf "Q %.17g %.17g\\n", vol.value, vol.target;'
    script = f"{p} set quantity vol target 1.2; {p} gravity off; {p}"
    code, out, err = run_cli(["run", str(SOAP / "qmound.fe"), "-q", "--commands", script])
    assert code == 3, err
    rows = [tuple(map(float, s.split()[1:])) for s in out.splitlines() if s.startswith("Q ")]
    assert rows[0] == pytest.approx((1.0, 1.0), rel=1e-14)
    assert rows[1] == pytest.approx((1.0, 1.2), rel=1e-14)
    assert rows[2] == pytest.approx((1.0, 1.2), rel=1e-14)     # G's rebuild keeps the target
