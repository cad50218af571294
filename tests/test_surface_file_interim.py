"""A SOAPFILM file's PARAMETERs that have no law (in a level set, a CONTENT integrand, a
VOLCONST, a fixed vertex): derivatives from the file re-read at ``p +/- h``, the whole KKT
residual and the Lagrangian differenced at the fixed state, the implicit solve exact, on every
level with the levels' error bars (lisfem.solver.surface_sensitivity.interim_sensitivities,
lisfem.mesh.fixed_vertices.with_fixed_vertices_of, ``lisfem run --sensitivity``).

Checked against: central differences of converged equilibria on the same mesh (their own
error from two steps), closed forms (the cap whose plane rises under a fixed facet volume:
``dE/dzc = -P A``, ``dP/dzc = -P A / (3V)``; a liquid half filling a spherical tank, all of it
scaling with the radius: ``dE/dR = 2E/R``, ``dP/dR = -P/R``, exact on every mesh and for the
exact lens) and the scale identity of a drop pinned on a fixed square (``s dE/ds + 3V dE/dV =
2E``, exact on every mesh).
"""

import json
import math
import types

import numpy as np
import pytest

from helpers import held_on_axis
from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.solve_surface import prepare_surface
from lisfem.mesh.triangles import refine
from lisfem.mesh.fixed_vertices import with_fixed_vertices_of
from lisfem.model.surface_parameters import with_data_of
from lisfem.solver import surface_driver
from lisfem.solver.sensitivity import SensitivityError
from lisfem.solver.surface_sensitivity import (SurfaceKKTPoint, interim_sensitivities,
                                               surface_sensitivities)

MOUND = "datafiles/mound_90.fe"
SPHERE_G0 = "tests/fe_files/soapfilm/sphere_g0.fe"


def _mound_text(*, zc=False, pinned=False):
    """mound_90.fe with its plane at ``z = zc`` (a PARAMETER in the level set), or its contact
    vertices and edges fixed at ``s`` times their places (a PARAMETER in fixed vertices) and
    the volume ``vol``."""
    src = open(MOUND).read()
    head = "PARAMETER angle = 90"
    out, sec = [], None
    for line in src.splitlines():
        t = line.split()
        if t and t[0] in ("vertices", "edges", "faces", "bodies"):
            sec = t[0]
        if line.startswith(head):
            line = head + ("\nPARAMETER zc = 0" if zc else "") + (
                "\nPARAMETER s = 1\nPARAMETER vol = 1" if pinned else "")
        elif zc and line.startswith("formula: x3 = 0"):
            line = "formula: x3 = zc"
        elif pinned and sec == "vertices" and "constraint 1" in line:
            line = f"{t[0]}  s*{t[1]}  s*{t[2]}  {t[3]}  constraint 1 fixed"
        elif pinned and sec == "edges" and "constraint 1" in line:
            line += " fixed"
        elif pinned and sec == "bodies" and line.strip().startswith("1 "):
            line = line.replace("volume 1", "volume vol")
        out.append(line)
    return "\n".join(out) + "\n"


def _cap(theta, V=1.0):
    """The exact cap of volume V at Young's angle theta (radians): energy, pressure, wetted
    area."""
    c = math.cos(theta)
    R = (3 * V / (math.pi * (2 + c) * (1 - c) ** 2)) ** (1 / 3)
    A = math.pi * (R * math.sin(theta)) ** 2
    return 2 * math.pi * R ** 2 * (1 - c) - c * A, 2 / R, A


def _read(path, values):
    return prepare_surface(load_datafile(str(path), parameters=values))[0]


def _interim(sol, path, base, name, reference, h=None):
    """The interim derivatives of ``sol`` in ``name``: the file at ``name -/+ h`` put on its
    mesh, fixed vertices moved."""
    v = base[name]
    h = h or (1e-5 * abs(v) if v else 1e-5)
    pair = []
    for sg in (-1, 1):
        fresh = _read(path, {**base, name: v + sg * h})
        pair.append(with_fixed_vertices_of(with_data_of(sol.scene, fresh, reference=reference),
                                           fresh, reference))
    return interim_sensitivities(sol, {name: (pair[0], pair[1], 2 * h)})


def _moved_by_scale(path, name, times):
    """The fixed vertices of ``path``'s mesh refined ``times`` times, moved to the file re-read
    at ``name = 1.1``: their largest distance from 1.1 times their places (and the free
    vertices' largest motion)."""
    ref = load_datafile(str(path)).surface
    fresh = load_datafile(str(path), parameters={name: 1.1}).surface
    mesh = ref
    for _ in range(times):
        mesh = refine(mesh)
    moved = with_fixed_vertices_of(with_data_of(mesh, fresh, reference=ref), fresh, ref)
    fx = np.asarray(mesh.fixed)
    assert fx.sum() >= ref.fixed.sum() + 8
    return (float(np.max(np.abs(moved.vertices[fx] - 1.1 * mesh.vertices[fx]))),
            float(np.max(np.abs(moved.vertices[~fx] - mesh.vertices[~fx]))))


def test_fixed_vertices_follow_the_parameter_through_refinement(tmp_path):
    """The fixed vertices of a refined mesh (midpoints of fixed edges, then midpoints of those)
    go where the re-read file puts the file's: a square of fixed contact vertices on a plane,
    scaling with its PARAMETER, refined twice, moves by exactly that scale (measured 0); the
    free vertices stay; a PARAMETER that moves no fixed vertex leaves the mesh as it is."""
    fe = tmp_path / "pinned.fe"
    fe.write_text(_mound_text(pinned=True))
    assert _moved_by_scale(fe, "s", 2) == (0.0, 0.0)
    ref = load_datafile(str(fe)).surface
    mesh = refine(ref)
    same = load_datafile(str(fe), parameters={"vol": 1.2}).surface
    assert with_fixed_vertices_of(mesh, same, ref) is mesh


def test_a_sweeps_continued_start_takes_the_new_fixed_vertices(tmp_path):
    """A sweep's next point in a PARAMETER of fixed vertices starts from the previous point's
    coarsest level with the re-read file's data AND its fixed vertices (before session 13 it
    kept the old ones: the next point was the previous pinned square's drop); the free
    vertices are the previous shape's. The reader names such a PARAMETER interim, where it is
    used (before session 13 it was declared exact, with no law: derivative 0)."""
    from lisfem.studies.line_sweep import surface_warm_start
    fe = tmp_path / "pinned.fe"
    fe.write_text(_mound_text(pinned=True))
    prev = _read(fe, {"s": 1.0})
    assert "s" not in prev.parameters and "vol" in prev.parameters
    assert "coordinate of fixed vertex 1" in prev.metadata["interim_parameters"]["s"]
    moved = prev.with_vertices(prev.vertices * np.array([1.0, 1.0, 1.3]))   # "a solved shape"
    fresh = _read(fe, {"s": 1.1})
    start = surface_warm_start(types.SimpleNamespace(level_solutions=[
        types.SimpleNamespace(scene=moved)]), fresh, "s")
    fx = np.asarray(prev.fixed)
    assert np.array_equal(start.vertices[fx], fresh.vertices[fx])
    assert np.max(np.abs(start.vertices[fx] - 1.1 * prev.vertices[fx])) <= 1e-15
    assert np.array_equal(start.vertices[~fx], moved.vertices[~fx])


@pytest.mark.slow
def test_fixed_vertices_projected_on_a_curved_level_set_follow_it():
    """sphere.fe's fixed display vertices on the sphere ``|x| = rad``, refined twice (their
    midpoints projected on it): at ``rad = 1.1`` they move by exactly that scale (measured
    1.1e-16, round-off of the projection)."""
    off, free = _moved_by_scale(SPHERE_G0, "rad", 2)
    assert off <= 1e-15 and free == 0.0


def test_sliding_boundary_vertices_are_refused_by_name():
    """cat_free.fe's free vertices slide on its rings (their unknowns are boundary parameters):
    the implicit solve here does not take them, so no derivative, and the message says why."""
    s = load_datafile("tests/fe_files/soapfilm/cat_free.fe").surface
    assert len(s.sliding_vertices)
    with pytest.raises(SensitivityError, match="sliding on a BOUNDARY"):
        SurfaceKKTPoint(types.SimpleNamespace(success=True, scene=s, message=""))


@pytest.mark.slow
def test_a_parameter_in_a_level_set_against_converged_differences(tmp_path):
    """mound_90.fe at 60 degrees with its plane at ``z = zc``, 24 facets: the interim
    derivatives in ``zc`` equal central differences of converged equilibria at ``zc +/- h``
    within the differences' own error (CD(2h) - CD(h) is three times CD(h)'s; measured
    errors 5.3e-6 and 1.8e-6 against differences of 1.6e-5 and 5.3e-6). Main before session
    13 reported 0 and 0 here (the level set's rows were left out)."""
    fe = tmp_path / "zc.fe"
    fe.write_text(_mound_text(zc=True))
    base = {"angle": 60.0, "zc": 0.0}
    ref = _read(fe, base)
    sol = surface_driver.minimize(ref, refinements=0)
    assert sol.success, sol.message
    s = _interim(sol, fe, base, "zc", ref)
    assert s.envelope_gap["zc"] < 1e-10

    def converged(h):
        out = []
        for sg in (1, -1):
            r = surface_driver.newton(with_data_of(sol.scene, _read(fe, {**base, "zc": sg * h}),
                                                   reference=ref))
            assert r.success, r.message
            out.append(r)
        return ((out[0].energy - out[1].energy) / (2 * h),
                (out[0].pressures["body1"] - out[1].pressures["body1"]) / (2 * h))

    (e1, p1), (e2, p2) = converged(1e-3), converged(2e-3)
    assert abs(s["energy"]["zc"] - e1) <= abs(e2 - e1)
    assert abs(s["pressure_body1"]["zc"] - p1) <= abs(p2 - p1)
    assert abs(e2 - e1) < 1e-5 * abs(e1) and abs(p2 - p1) < 1e-5 * abs(p1)
    assert s["energy"]["zc"] < -5.0 and s["pressure_body1"]["zc"] < -1.5


@pytest.mark.slow
def test_cli_level_set_parameter_with_level_bars(tmp_path):
    """``lisfem run zc.fe --set angle=60 --sensitivity zc,angle``: the plane rises under a fixed
    facet volume (no CONTENT: the volume counted is ``V + zc A``), so the cap loses ``A dzc``:
    ``dE/dzc = -P A``, ``dP/dzc = -P A / (3V)`` (the exact cap, A its wetted area), extrapolated
    over 24 -> 384 facets within their bars. Measured -5.4272 +- 0.0018 and -1.80907 +-
    0.00060 against -5.42756 and -1.80919 (errors 3.6e-4 and 1.2e-4, the bars 5 times them)."""
    from helpers import run_cli
    fe = tmp_path / "zc.fe"
    fe.write_text(_mound_text(zc=True))
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["run", str(fe), "--set", "angle=60", "--sensitivity", "zc,angle",
                              "--json", str(out_json)])
    assert code == 0, err
    d = json.loads(out_json.read_text())
    s, m = d["sensitivities"], d["sensitivity_methods"]
    assert m["angle"] == "exact" and "FORMULA of constraint 1" in m["zc"]
    _, P, A = _cap(math.radians(60.0))
    for q, exact in (("energy", -P * A), ("pressure_body1", -P * A / 3)):
        err_ = abs(s[q]["zc"] - exact)
        assert err_ <= s[q]["zc_error"] <= 8 * err_, (q, s[q]["zc"], s[q]["zc_error"], exact)
    assert "interim" in out and "-5.427" in out


@pytest.mark.slow
def test_a_parameter_in_fixed_vertices_obeys_the_scale_identity(tmp_path):
    """mound_90.fe with its contact vertices fixed at ``s`` times their places (a drop pinned on
    a square) and volume ``vol``, at 90 and 60 degrees, 24 facets: the discrete problem scales
    (areas as ``s^2``, volumes as ``s^3``), so ``s dE/ds + 3 V dE/dV = 2E`` and ``s dP/ds + 3 V
    dP/dV = -P`` hold on the mesh (measured 3.3e-11 .. 4.1e-11 and 1.0e-11 relative: the
    data's difference); ``dE/ds`` also equals
    central differences of converged equilibria within their own error. (The refined levels
    of the pinned square: tests/test_surface_pinned_square.py.)"""
    fe = tmp_path / "pinned.fe"
    fe.write_text(_mound_text(pinned=True))
    for angle in (90.0, 60.0):
        base = {"angle": angle, "s": 1.0, "vol": 1.0}
        ref = _read(fe, base)
        sol = surface_driver.minimize(ref, refinements=0)
        assert sol.success, sol.message
        s = _interim(sol, fe, base, "s", ref)
        v = surface_sensitivities(sol, ["vol"])
        E, P = sol.energy, sol.pressures["body1"]
        dEs, dPs = s["energy"]["s"], s["pressure_body1"]["s"]
        assert abs(dEs + 3 * v["energy"]["vol"] - 2 * E) <= 2e-10 * E
        assert abs(dPs + 3 * v["pressure_body1"]["vol"] + P) <= 5e-11 * P
        if angle == 60.0:
            out = []
            for h in (2e-3, 4e-3):
                pair = []
                for sg in (1, -1):
                    fresh = _read(fe, {**base, "s": 1 + sg * h})
                    sc = with_fixed_vertices_of(with_data_of(sol.scene, fresh, reference=ref),
                                                fresh, ref)
                    r = surface_driver.newton(sc)
                    assert r.success, r.message
                    pair.append(r.energy)
                out.append((pair[0] - pair[1]) / (2 * h))
            assert abs(dEs - out[0]) <= abs(out[1] - out[0])


def _held_tank(rad, deg=45.0, refined=True):
    """sphere_g0.fe (no gravity) at tank radius ``rad``, its lens's centre held on the axis as
    tests/test_surface_content.py holds it (the lens wanders otherwise)."""
    s = held_on_axis(load_datafile(SPHERE_G0, parameters={"angle": deg, "rad": rad}).surface)
    return refine(s) if refined else s


@pytest.mark.slow
def test_a_tank_radius_in_level_set_content_energy_volume_and_fixed_vertices():
    """sphere_g0.fe's ``rad`` is in the tank's level set, its wall ENERGY and CONTENT integrands,
    the body's VOLUME and VOLCONST (half full) and the fixed display vertices: the liquid
    scales with it, so ``dE/drad = 2E/rad`` and ``dP/drad = -P/rad`` on every level (measured
    2.3e-11 .. 6.7e-11 and 1.1e-10 relative on 32, 128, 512 facets), and the extrapolated
    derivatives lie within their bars of the exact lens's (lisfem.exact.reference.
    tank_lens_exact at 45 degrees, ``2 E / R``, ``-P / R``): measured 5.1032 +- 0.0061 against
    5.10221 (error 1.0e-3, the bar 5.9 times it, as the lens's own energy bar in
    tests/test_surface_content.py) and 1.86835 +- 0.00038 against 1.86823 (1.2e-4, 3.1
    times)."""
    import lisfem
    from lisfem.accuracy.surface_levels import surface_best_levels
    from lisfem.exact.reference import tank_lens_exact
    from lisfem.solver.surface_sensitivity import surface_with_errors
    est = lisfem.solve_with_error(_held_tank(1.0))
    assert est.success, est.solution.message
    ref = _held_tank(1.0, refined=False)
    h = 1e-5
    fresh = [_held_tank(1.0 + sg * h, refined=False) for sg in (-1, 1)]

    def compute(x, quantities):
        pair = [with_fixed_vertices_of(with_data_of(x.scene, f, reference=ref), f, ref)
                for f in fresh]
        r = interim_sensitivities(x, {"rad": (pair[0], pair[1], 2 * h)}, quantities)
        E, P = x.energy, x.pressures["body1"]
        assert abs(r["energy"]["rad"] - 2 * E) <= 3e-10 * abs(E)
        assert abs(r["pressure_body1"]["rad"] + P) <= 5e-10 * abs(P)
        return r

    s = surface_with_errors(est, ["rad"], estimator=surface_best_levels, compute=compute)
    ex = tank_lens_exact(2 * math.pi / 3, math.radians(45.0))
    for q, exact in (("energy", 2 * ex.energy_from_equator), ("pressure_body1", -ex.pressure)):
        err_ = abs(s[q]["rad"] - exact)
        assert err_ <= s.errors[q]["rad"] <= 8 * err_, (q, s[q]["rad"], s.errors[q]["rad"],
                                                       exact)
