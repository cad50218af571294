"""A SOAPFILM file's PARAMETERs as the surface's laws (lisfem.evolver.surface_laws) and their
exact sensitivities with level error bars (``lisfem run FILE.fe --sensitivity NAME``).

Checked against: the file re-read at the new values (the laws evaluate the file's own
expressions: the same coefficients), central differences of converged energies and pressures
on the same mesh (their own error measured from two steps), the exact spherical cap's
derivative in the contact angle (a closed form, within the levels' error bar) and the
identities of a cube relaxing to a sphere (``dE/dV = P``; a VOLCONST ``c``: ``dE/dc = -P``).
"""

import json
import math

import numpy as np
import pytest
from helpers import soapfilm_cube

from lisfem.evolver.datafile import load_datafile
from lisfem.model import surface_integrals
from lisfem.model.surface_parameters import with_parameters
from lisfem.solver import surface_driver
from lisfem.solver.surface_sensitivity import surface_sensitivities

MOUND = "datafiles/mound_90.fe"

LAWS_FE = """// every kind of law, and PARAMETERs that have none
PARAMETER gam = 1.5
PARAMETER vol = 2
PARAMETER rho = 0.5
PARAMETER gg = 2
PARAMETER th = 70
PARAMETER zc = 0
PARAMETER vc = 0
PARAMETER a = 1
PARAMETER b = 2
gravity_constant gg
constraint 1
formula: z = zc*b
energy:
e1: -cos(th*pi/180)*y*a*b
e2: 0
e3: 0
vertices
1  0 0 0 constraint 1
2  1 0 0 constraint 1
3  1 1 0 constraint 1
4  0 1 0 constraint 1
5  0 0 1
6  1 0 1
7  1 1 1
8  0 1 1
edges
1 1 2 constraint 1
2 2 3 constraint 1
3 3 4 constraint 1
4 4 1 constraint 1
5 5 6
6 6 7
7 7 8
8 8 5
9 1 5
10 2 6
11 3 7
12 4 8
faces
1  1 10 -5 -9  tension gam
2  2 11 -6 -10 tension gam
3  3 12 -7 -11 tension gam
4  4  9 -8 -12 tension gam
5  5  6  7  8  tension gam
bodies
1  1 2 3 4 5 volume vol density rho volconst vc
"""


def _mound(angle):
    return load_datafile(MOUND, parameters={"angle": angle}).surface


def _cap(theta, V=1.0):
    """The exact cap of volume V at Young's angle theta (radians): energy, pressure."""
    c = math.cos(theta)
    R = (3 * V / (math.pi * (2 + c) * (1 - c) ** 2)) ** (1 / 3)
    return 2 * math.pi * R ** 2 * (1 - c) - c * math.pi * (R * math.sin(theta)) ** 2, 2 / R


def test_the_reader_records_the_laws(tmp_path):
    """Tension, volume, density, gravity and a contact-energy integrand get laws; a PARAMETER
    in a level set, a VOLCONST, or in a law with one of those is interim, named with where it
    is used; the laws at other values give the coefficients of the file re-read there (the
    same expressions: measured equal to 2e-16 relative)."""
    fe = tmp_path / "laws.fe"
    fe.write_text(LAWS_FE.replace("*a*b", "*a"))
    s = load_datafile(str(fe)).surface
    assert set(s.parameters) == {"gam", "vol", "rho", "gg", "th", "a"}
    assert set(s.laws) == {"tension/surface", "target/body1", "density/body1", "gravity",
                           "energy/1"}
    interim = s.metadata["interim_parameters"]
    assert set(interim) == {"zc", "vc", "b"}
    assert "FORMULA of constraint 1" in interim["zc"] and "VOLCONST" in interim["vc"]
    new = dict(gam=1.2, vol=2.5, rho=0.7, gg=3.0, th=50.0, a=0.9)
    moved = with_parameters(s, **new)
    fresh = load_datafile(str(fe), parameters=new).surface
    assert np.array_equal(moved.facet_tension, fresh.facet_tension)
    assert moved.gravity == fresh.gravity
    assert [(b.target, b.density) for b in moved.bodies] == [(b.target, b.density)
                                                             for b in fresh.bodies]
    e_moved, e_fresh = (surface_integrals.energy(x.with_vertices(s.vertices))
                        for x in (moved, fresh))
    assert abs(e_moved - e_fresh) <= 1e-15 * abs(e_fresh)
    # a law that uses an interim PARAMETER is dropped: a's uses there make it interim too
    fe.write_text(LAWS_FE)
    s = load_datafile(str(fe)).surface
    assert {"a", "b"} <= set(s.metadata["interim_parameters"]) and "energy/1" not in s.laws


def test_gravity_off_drops_the_gravity_law(tmp_path):
    from lisfem.evolver.solve_surface import prepare_surface
    fe = tmp_path / "g.fe"
    fe.write_text(LAWS_FE.replace("*a*b", "*G") + "read\ngravity off\n")
    surface, _ = prepare_surface(load_datafile(str(fe)))
    assert "gravity" not in surface.laws and surface.gravity == 0.0
    moved = with_parameters(surface, gg=5.0)
    assert moved.gravity == 0.0
    x, y = np.array([0.3]), np.array([0.7])
    assert moved.constraints[0].energy(x, y, 0 * x, np)[0][0] == 0.0


def _converged(solution, name, h):
    out = []
    for sg in (1, -1):
        s = with_parameters(solution.scene, **{name: solution.scene.parameters[name] + sg * h})
        sol = surface_driver.newton(s)
        assert sol.success, sol.message
        out.append(sol)
    return ((out[0].energy - out[1].energy) / (2 * h),
            (out[0].pressures["body1"] - out[1].pressures["body1"]) / (2 * h))


@pytest.mark.slow
def test_mound_angle_against_converged_differences():
    """mound_90.fe at angle 60 (the PARAMETER in the contact-energy integrand, in degrees), 24
    facets: the exact derivatives equal central differences of converged equilibria within
    the differences' own error (O(h^2): CD(2h) - CD(h) is 3 times the error of CD(h); measured
    errors 2.4e-8 and 1.6e-8, ratio 4.0 from h to 2h)."""
    sol = surface_driver.minimize(_mound(60.0), refinements=0)
    assert sol.success, sol.message
    s = surface_sensitivities(sol, ["angle"])
    h = 0.1     # degrees; below 0.05 the pressures' differences meet the solves' noise
    e1, p1 = _converged(sol, "angle", h)
    e2, p2 = _converged(sol, "angle", 2 * h)
    assert abs(s["energy"]["angle"] - e1) <= abs(e2 - e1)
    assert abs(s["pressure_body1"]["angle"] - p1) <= abs(p2 - p1)
    # measured: CD(2h) - CD(h) 1.5e-6 relative for both (the differences resolve the derivative)
    assert abs(e2 - e1) < 5e-6 * abs(e1) and abs(p2 - p1) < 5e-6 * abs(p1)
    assert s.methods == {"angle": "exact"}


@pytest.mark.slow
def test_cli_mound_angle_sensitivity_with_level_bars(tmp_path):
    """``lisfem run mound_90.fe --set angle=60 --sensitivity angle``: d(energy)/d(angle) and
    d(pressure)/d(angle), extrapolated over 24 -> 384 facets, within their error bars of the
    exact cap's (per degree). Measured: errors 1.4e-6 and 9e-7, bars 7.4e-6 and 4.9e-6."""
    from helpers import run_cli
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["run", MOUND, "--set", "angle=60", "--sensitivity", "angle",
                              "--json", str(out_json)])
    assert code == 0, err
    d = json.loads(out_json.read_text())
    s, th, k = d["sensitivities"], math.radians(60.0), 1e-6
    exact = [(_cap(th + k)[i] - _cap(th - k)[i]) / (2 * k) * math.pi / 180 for i in (0, 1)]
    E, P = _cap(th)
    # the closed form of the first: the envelope theorem, sin(theta) pi r^2 per radian
    assert abs(exact[0] - math.sin(th) * math.pi * (2 / P * math.sin(th)) ** 2
               * math.pi / 180) < 1e-9
    for q, ex in (("energy", exact[0]), ("pressure_body1", exact[1])):
        v, e = s[q]["angle"], s[q]["angle_error"]
        assert abs(v - ex) <= e < 2e-4 * abs(ex), (q, v, ex, e)
    assert d["sensitivity_methods"] == {"angle": "exact"}
    assert "pressure_body1" in out and "interim" not in out


CUBE_VC = soapfilm_cube("// a cube of volume vol relaxing to a sphere; its VOLCONST vc has no law\nPARAMETER vol = 1.3\nPARAMETER vc = 0\n", "volume vol volconst vc")


@pytest.mark.slow
def test_cli_exact_and_interim_parameters_together(tmp_path):
    """``--sensitivity vol,vc``: ``vol`` exact, ``vc`` (a VOLCONST: no law) interim, both on
    every level with level bars; the rows measure ``V + vc``, so on every mesh ``dE/dvc =
    -dE/dV = -P`` and ``dP/dvc = -dP/dV = P/(3 V)`` (measured to 3e-12 relative on one level):
    the two extrapolants are opposite (to 1e-9) and each lies within its bar of the sphere's
    ``-P``, ``P/(3V)``."""
    from helpers import run_cli
    fe = tmp_path / "cube.fe"
    fe.write_text(CUBE_VC)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["run", str(fe), "--sensitivity", "vol,vc", "--json",
                              str(out_json)])
    assert code == 0, err
    d = json.loads(out_json.read_text())
    s, m = d["sensitivities"], d["sensitivity_methods"]
    assert m["vol"] == "exact" and m["vc"].startswith("interim") and "VOLCONST" in m["vc"]
    V = 1.3
    P = 2 * (36 * math.pi) ** (1 / 3) / 3 * V ** (-1 / 3)       # the sphere's dE/dV
    for q, exact in (("energy", P), ("pressure_body1", -P / (3 * V))):
        assert abs(s[q]["vc"] + s[q]["vol"]) <= 1e-9 * abs(exact)
        err_ = abs(s[q]["vc"] + exact)
        assert err_ <= s[q]["vc_error"] <= 6 * err_, (q, s[q]["vc"], s[q]["vc_error"])
        assert abs(s[q]["vol"] - exact) <= s[q]["vol_error"]
    assert "interim" in out


@pytest.mark.slow
def test_cli_grid_of_a_soapfilm_file_along_an_interim_parameter(tmp_path):
    """``lisfem sweep cube.fe --set vc=0:0.3:2 --set vol=1:2:2``: a grid, lines along ``vc``
    (a VOLCONST: no law, each continued point gets the re-read file's data), each point's
    extrapolated energy within its error bar of the sphere of volume ``vol - vc``, ``(36
    pi)^(1/3) (vol - vc)^(2/3)``, the second point of each line continued."""
    import pandas as pd
    from helpers import run_cli
    fe = tmp_path / "cube.fe"
    fe.write_text(CUBE_VC)
    csv = tmp_path / "grid.csv"
    code, out, err = run_cli(["sweep", str(fe), "--set", "vc=0:0.3:2", "--set", "vol=1:2:2",
                              "--csv", str(csv)])
    assert code == 0, err
    df = pd.read_csv(csv, comment="#")
    assert list(zip(df["vol"], df["vc"])) == [(1.0, 0.0), (1.0, 0.3), (2.0, 0.0), (2.0, 0.3)]
    assert list(df["start"]) == ["builder", "continuation"] * 2
    exact = (36 * math.pi) ** (1 / 3) * (df["vol"] - df["vc"]) ** (2 / 3)
    err_ = (df["energy_extrapolated"] - exact).abs()
    assert (err_ <= df["energy_extrapolated_error"]).all(), (err_, df["energy_extrapolated_error"])
    assert "vc,vol,success,start,energy" in out
