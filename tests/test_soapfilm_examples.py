"""Surface Evolver 2.70's 25 example datafiles (Debian ``evolver-doc``, copied unchanged into
tests/fe_files/soapfilm/; ``slidestr.fe`` is tests/fe_files/slidestr.fe): every one is either
read, with its energy at load equal to Surface Evolver's, or refused by ``lisfem check`` and
``lisfem run`` with one message naming the file, the line and the feature; never a Python
traceback. The survey with the solves is the table in docs/datafiles.md ("Surface Evolver's
examples"); the solves that take seconds are the slow tests at the end.
"""

import pytest

from helpers import ROOT, no_saddle_warnings, run_cli
from lisfem.evolver.datafile import load_datafile
from lisfem.model import integrals
from lisfem.model import surface_integrals as SI

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"

#: Surface Evolver 2.70's ``total_energy`` right after reading (``printf "%.17g"``)
READ = {"cat.fe": 18.106553999999999, "catbody.fe": 6.6000000000000005,
        "catman.fe": 6.6000000000000005, "cube.fe": 6.0, "mound.fe": 5.0, "octa.fe": 24.0,
        "popstr.fe": 2.8284271247461903, "qmound.fe": 5.5, "quad.fe": 4.4721359549995796,
        "slidestr.fe": 6.9710537227038802, "sphere.fe": 2.9428090415820636,
        "tankex.fe": 2.3572361663282546}

#: file -> (line, words of the message): the first unsupported feature of each
REFUSED = {
    "100grain.fe": (10, "the TORUS model is not supported"),
    "addload_example.fe": (25, "element attributes in formulas and integrands are not "
                               "supported"),
    "column.fe": (19, "CONTENT integrands on a BOUNDARY are not supported"),
    "crystal.fe": (5, "WULFF (a crystalline integrand"),
    "knotty.fe": (15, "a BOUNDARY with an x3 formula (a space curve) is not supported"),
    "metric.fe": (14, "a background METRIC is not supported"),
    "mylarcube.fe": (53, "METHOD facet_volume is not supported"),
    "phelanc.fe": (32, "the TORUS model is not supported"),
    "quadm.fe": (8, "a background METRIC is not supported"),
    "relaxed.fe": (4, "SPACE_DIMENSION 5 is not supported"),
    "simplex3.fe": (6, "the simplex model is not supported"),
    "symtest.fe": (7, "SYMMETRY_GROUP is not supported"),
    "twointor.fe": (5, "the TORUS model is not supported"),
}


def _path(name):
    return ROOT / "tests" / "fe_files" / name if name == "slidestr.fe" else SOAP / name


def test_the_survey_covers_the_25_examples():
    assert len(READ) + len(REFUSED) == 25
    assert not set(READ) & set(REFUSED)


@pytest.mark.parametrize("name", sorted(READ))
def test_an_example_read_has_surface_evolvers_energy_at_load(name):
    """Measured: equal to Surface Evolver's to at most 4.0e-16 relative (catbody.fe and
    catman.fe; the rest to the last digit); the bound is kept above round-off."""
    model = load_datafile(str(_path(name)))
    if hasattr(model, "surface"):
        energy = SI.energy(model.surface)
    else:
        energy = integrals.energy(model.scene)
    assert energy == pytest.approx(READ[name], rel=1e-13, abs=0)
    code, out, err = run_cli(["check", str(_path(name))])
    assert code == 0 and ": ok: " in out and "Traceback" not in out + err, out + err
    assert " nan" not in out.lower(), out


@pytest.mark.parametrize("name", sorted(REFUSED))
@pytest.mark.parametrize("command", ["check", "run"])
def test_an_unsupported_example_is_refused_by_file_line_and_name(name, command):
    line, words = REFUSED[name]
    path = str(_path(name))
    code, out, err = run_cli([command, path])
    text = out + err
    assert code == 1, text
    assert "Traceback" not in text
    assert f"{path}:{line}:" in text and words in text, text


@pytest.mark.slow
@pytest.mark.parametrize("name, se_normal_off, se_default", [
    ("quad.fe", 4.3181845973941426, 4.3182029472111338),
    ("catman.fe", 6.4323921116573688, 6.4337334658631811),
])
def test_an_example_gogo_ends_at_surface_evolvers_discrete_minimum(name, se_normal_off,
                                                                    se_default):
    """``lisfem run FILE --commands gogo`` (quad.fe: ``r; g 5; r; g 5; r; g 5; hessian;
    hessian``, 256 facets; catman.fe: ``g; u; r; g 50; g 200``, 96 facets) ends converged at
    the minimum Surface Evolver 2.70 reaches with ``hessian_normal off; gogo; hessian;
    hessian`` (``hessian`` once more on catman.fe), below its default ``gogo``'s (which
    leaves the vertices unrelaxed along the surface). Measured: 0 and 6.8e-13 relative (catman.fe
    after 90 Newton iterations); about 3 s each."""
    with no_saddle_warnings():
        code, out, err = run_cli(["run", str(_path(name)), "-q", "--commands",
                                  'gogo; printf "E %.17g\\n", total_energy;'])
    assert code == 0, err
    energy = float(next(s for s in out.splitlines() if s.startswith("E ")).split()[1])
    assert energy == pytest.approx(se_normal_off, rel=3e-12, abs=0)
    assert energy < se_default


@pytest.mark.slow
def test_tankex_is_not_reported_converged_and_its_newton_leaves_the_tank():
    """tankex.fe's discrete problem has no minimum in the tank (docs/surface-model.md, "Named
    quantities (SOAPFILM files)"): Newton on the file's 8 facets falls below Surface Evolver's
    own (folded) end state 1.6376204 of the 32-facet mesh and carries a wall vertex through
    the tank's base ``y = 0``, which nothing in the file forbids; it is reported not converged.
    Measured: energy 1.4511 after 50 iterations, residual 0.22, lowest ``y`` -0.168; about
    60 s on a loaded 2-core machine."""
    from lisfem.solver import surface_driver
    surface = load_datafile(str(SOAP / "tankex.fe")).surface
    with no_saddle_warnings():
        sol = surface_driver.newton(surface)
    assert not sol.success
    assert sol.energy < 1.6376204014632516
    assert sol.x[:, 1].min() < 0.0


@pytest.mark.parametrize("name, line", [("octa.fe", 55), ("popstr.fe", 22)])
def test_an_examples_popping_script_is_refused_at_its_line(name, line):
    """octa.fe's and popstr.fe's ``gogo`` start with ``o`` (vertex popping, a change of
    topology lisfem does not make): refused by file, line and name before anything runs."""
    path = str(_path(name))
    code, out, err = run_cli(["run", path, "--commands", "gogo"])
    assert code == 1 and f"{path}:{line}:" in err and "'o' (vertex popping)" in err, err


def _necked_bridge(ring_radius, half_height, volume):
    """The axisymmetric surface of constant mean curvature through two rings of radius
    ``ring_radius`` at ``z = +-half_height``, symmetric about ``z = 0``, enclosing ``volume``
    with the discs of the rings: ``(area, pressure)``. Independent of lisfem: the meridian
    from its neck ``r = a`` (tangent along ``z``) by arclength, ``dphi/ds = cos(phi)/r - p``
    (``phi`` the tangent's angle from the ``z`` axis), shot in ``(a, p)`` with scipy
    (``solve_ivp``, ``fsolve``) to the ring and the volume. ``p`` is the pressure inside
    minus outside (lisfem's sign: negative for this neck)."""
    import numpy as np
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    def meridian(a, p):
        def rhs(s, y):
            r, z, phi, vol, area = y
            return [np.sin(phi), np.cos(phi), np.cos(phi) / r - p,
                    np.pi * r * r * np.cos(phi), 2 * np.pi * r]
        at_ring = lambda s, y: y[1] - half_height
        at_ring.terminal = True
        sol = solve_ivp(rhs, [0, 20], [a, 0, 0, 0, 0], events=at_ring, rtol=1e-12, atol=1e-13)
        return sol.y_events[0][0]

    def misfit(x):
        y = meridian(*x)
        return [y[0] - ring_radius, 2 * y[3] - volume]
    a, p = fsolve(misfit, (0.38, -0.3), xtol=1e-13)
    assert max(map(abs, misfit((a, p)))) < 1e-12
    return 2 * meridian(a, p)[4], p


@pytest.mark.slow
def test_catbody_fe_from_its_own_prism_converges_to_the_necked_bridge_within_its_bars(tmp_path):
    """``lisfem run catbody.fe`` from the file's prism (read volume 3.456, target 1.1): its
    24 facets, their plain refinement and the equiangulated refinement once (96 facets) give no
    minimum (Surface Evolver's own ``u; r; g 300`` collapses at 96 facets, energy 6.7502, step
    scale 4e-8); from the file's mesh equiangulated and refined twice the levels 384 -> 1536
    -> 6144 facets are true minima (docs/datafiles.md). Measured against the exact
    axisymmetric bridge (area 6.9993632, pressure -0.169482, :func:`_necked_bridge`): the
    finest level 6.9972697 +- 0.0027 (error 2.1e-3), pressure -0.16469 +- 0.0063 (error
    4.8e-3); the Richardson estimates 6.9993975 +- 0.00025 (error 3.4e-5) and -0.169708
    +- 0.0019 (error 2.3e-4). The 1536-facet level (the topology of Surface Evolver's
    ``gogo``, ``u`` and three ``r``) 6.9908861, below ``gogo``'s 6.9919139. 41 s here (95 s
    on a loaded machine)."""
    import json
    exact_area, exact_pressure = _necked_bridge(1.0, 0.55, 1.1)
    out = tmp_path / "catbody.json"
    with no_saddle_warnings():
        code, text, err = run_cli(["run", str(SOAP / "catbody.fe"), "--json", str(out)])
    assert code == 0, err
    rep = json.loads(out.read_text())
    assert [lv["facets"] for lv in rep["levels"]] == [384, 1536, 6144]
    assert all(lv["negative_eigenvalues"] == 0 for lv in rep["levels"])
    assert any("equiangulated" in note and "refined 2 times" in note for note in rep["notes"])
    assert abs(rep["energy"] - exact_area) <= rep["energy_error"]
    assert abs(rep["energy"] - exact_area) < 6e-3
    (body,) = rep["bodies"]
    assert abs(body["pressure"] - exact_pressure) <= body["pressure_error"]
    assert abs(body["pressure"] - exact_pressure) < 1.5e-2
    best, bars = rep["accuracy"]["best_values"], rep["accuracy"]["best_errors"]
    assert abs(best["energy"] - exact_area) <= bars["energy"]
    assert abs(best["energy"] - exact_area) < 1.5e-4
    assert abs(best["pressure_body1"] - exact_pressure) <= bars["pressure_body1"]
    assert abs(best["pressure_body1"] - exact_pressure) < 1e-3
    assert rep["levels"][1]["energy"] < 6.9919138751301        # Surface Evolver's gogo
