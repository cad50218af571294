"""Studies of triangulated surfaces through the study API (lisfem.sweep): a 2-D grid of a
surface builder's parameters, checked against the exact spherical caps."""

import math

import pytest

import lisfem


def cap(theta, V):
    """The exact cap of volume V at Young's angle theta (radians): energy, pressure."""
    c = math.cos(theta)
    R = (3 * V / (math.pi * (2 + c) * (1 - c) ** 2)) ** (1 / 3)
    return 2 * math.pi * R ** 2 * (1 - c) - c * math.pi * (R * math.sin(theta)) ** 2, 2 / R


def _rows_within_their_bars_of_the_cap(res):
    """Every row of a sessile-drop grid converged, its extrapolated energy and pressure within
    its error bar of the exact cap, the bar below 2e-3 of the value."""
    for r in res.rows:
        assert r["success"], r["message"]
        E, P = cap(r["theta_young"], r["volume"])
        for q, exact in (("energy", E), ("pressure_1", P)):
            e = abs(r[f"{q}_extrapolated"] - exact)
            assert e <= r[f"{q}_extrapolated_error"] < 2e-3 * exact, (q, r)


@pytest.mark.slow
def test_grid_of_sessile_drops_against_exact_caps():
    """``lisfem.sweep(sessile_drop, {"theta_young": ..., "volume": ...})`` with
    ``model="surface"``: a grid, lines along theta (each second point continued by the laws),
    every point's extrapolated energy and pressure (24 -> 384 facets) within its error bar of
    the exact cap. Measured: errors 8e-5 .. 1.5e-4 (energy), 5e-5 .. 7e-5 (pressure), each
    about 5 times below its bar."""
    thetas, volumes = [math.radians(90), math.radians(75)], [1.0, 1.5]
    res = lisfem.sweep(lisfem.sessile_drop, {"theta_young": thetas, "volume": volumes},
                       fixed=dict(model="surface", resolution=0))
    assert res.parameters == ("theta_young", "volume")
    assert [(r["volume"], r["theta_young"]) for r in res.rows] == [
        (v, t) for v in volumes for t in thetas]
    assert [r["start"] for r in res.rows] == ["builder", "continuation"] * 2
    _rows_within_their_bars_of_the_cap(res)


@pytest.mark.slow
def test_grid_of_sessile_drops_in_two_worker_processes(tmp_path):
    """The same grid with ``jobs=2``: its two lines (volume 1 and 1.5) in two worker processes
    (each compiles the surface kernels again), the rows in the grid's order in the CSV, each
    line's second point continued, every extrapolated energy and pressure within its error
    bar of the exact cap (the same rows as ``jobs=1``: a worker runs the same inputs)."""
    import pandas as pd
    thetas, volumes = [math.radians(90), math.radians(75)], [1.0, 1.5]
    csv = tmp_path / "grid.csv"
    res = lisfem.sweep(lisfem.sessile_drop, {"theta_young": thetas, "volume": volumes},
                       fixed=dict(model="surface", resolution=0), jobs=2, csv=csv)
    assert [(r["volume"], r["theta_young"]) for r in res.rows] == [
        (v, t) for v in volumes for t in thetas]
    assert [r["start"] for r in res.rows] == ["builder", "continuation"] * 2
    df = pd.read_csv(csv, comment="#")
    assert list(df["volume"]) == [r["volume"] for r in res.rows]
    _rows_within_their_bars_of_the_cap(res)


@pytest.mark.slow
def test_arclength_continuation_of_a_bubble_in_volume(tmp_path):
    """``lisfem.sweep(free_bubble, "volume", [1, 2], method="arclength")`` with
    ``model="surface"``: the branch followed on two levels, every point an equilibrium of the
    finest mesh, checked by the discrete identities of a free bubble (its minimiser scales:
    ``E = c V^(2/3)`` with one ``c`` for the mesh, ``P = 2 E / (3 V)``; measured 2e-16 and
    3e-16 relative, also under ``--perturb=1e-13`` seeds 1-3: the tolerance is that round-off
    floor, 1e-13), the volume increasing along the branch to past 2, no fold."""
    csv = tmp_path / "branch.csv"
    res = lisfem.sweep(lisfem.free_bubble, "volume", [1.0, 2.0], method="arclength",
                       fixed=dict(model="surface", resolution=0), csv=csv)
    rows = res.rows
    import pandas as pd
    df = pd.read_csv(csv, comment="#")
    assert list(df["volume"]) == [r["volume"] for r in rows]
    assert len(rows) > 5 and not res.folds
    assert rows[0]["volume"] == 1.0 and rows[-1]["volume"] >= 2.0
    c = rows[0]["energy"]
    for r in rows:
        V, E, P = r["volume"], r["energy"], r["pressure_bubble"]
        assert r["success"] and r["start"] == "arclength" and r["dparameter_ds"] > 0
        assert abs(E / V ** (2 / 3) - c) < 1e-13 * c
        assert abs(P - 2 * E / (3 * V)) < 1e-13 * P
        assert r["min_eigenvalue"] > 0
    assert all(b["volume"] > a["volume"] for a, b in zip(rows, rows[1:]))


def test_an_interrupted_surface_branch_keeps_its_points(tmp_path, monkeypatch):
    """A long sweep never loses finished results: the surface branch writes each finer-level
    point to its CSV as soon as it is found, so a walk stopped at its fourth point (here an
    interrupt raised when that point's row is made) leaves the three points before it in the
    file, each an equilibrium (the free bubble's identity ``P = 2 E / (3 V)``)."""
    from lisfem.studies import surface_arclength

    class Stop(Exception):
        pass

    made = []
    real_row = surface_arclength._row

    def row_then_stop(*args):
        if len(made) == 3:
            raise Stop
        made.append(1)
        return real_row(*args)

    monkeypatch.setattr(surface_arclength, "_row", row_then_stop)
    csv = tmp_path / "branch.csv"
    with pytest.raises(Stop):
        lisfem.sweep(lisfem.free_bubble, "volume", [1.0, 2.0], method="arclength",
                     fixed=dict(model="surface", resolution=0), csv=csv)
    import pandas as pd
    df = pd.read_csv(csv, comment="#")
    assert len(df) == 3 and df["volume"].iloc[0] == 1.0
    assert all(abs(P - 2 * E / (3 * V)) < 1e-13 * P
               for V, E, P in zip(df["volume"], df["energy"], df["pressure_bubble"]))


def test_arclength_refuses_what_a_surface_branch_does_not_take():
    with pytest.raises(ValueError, match="no element"):
        lisfem.sweep(lisfem.free_bubble, "volume", [1.0, 2.0], method="arclength",
                     element="arc", fixed=dict(model="surface", resolution=0))
    with pytest.raises(ValueError, match="no accuracy target"):
        lisfem.sweep(lisfem.free_bubble, "volume", [1.0, 2.0], method="arclength",
                     accuracy=1e-3, fixed=dict(model="surface", resolution=0))
    with pytest.raises(ValueError, match="a parameter with laws"):
        lisfem.sweep(lisfem.liquid_bridge, "separation", [1.0, 1.2], method="arclength",
                     fixed=dict(model="surface", volume=3.0, resolution=0))   # not a law


@pytest.mark.slow
def test_arclength_through_the_fold_of_a_pendant_drop():
    """``pendant_drop("surface", bond=2)`` continued in volume from 2.8 towards 3.0: the branch
    turns back at the largest volume (the fold: the reduced Hessian's smallest eigenvalue and
    ``dV/ds`` change sign), located on 40 and 160 facets and extrapolated, within its error
    bar of the exact fold by shooting (lisfem.exact.young_laplace, independent of the surface
    solver). Measured: 2.8683 and 2.9124 by level against 2.90651 (errors 0.038 and 0.0059,
    the bar 0.13: two levels, three times their difference); the energy there 1.4e-4 from the
    exact one."""
    from lisfem.exact.young_laplace import pendant_drop_fold
    res = lisfem.sweep(lisfem.pendant_drop, "volume", [2.8, 3.0], method="arclength",
                       fixed=dict(model="surface", bond=2.0, resolution=0))
    exact = pendant_drop_fold("axisymmetric", bond=2.0)
    assert len(res.folds) == 1
    f = res.folds[0]
    assert abs(f.value - exact.volume) <= f.error < 0.2
    assert abs(f.levels[1] - exact.volume) < abs(f.levels[0] - exact.volume)
    assert abs(f.energy - exact.solution.energy) < 5e-4 * exact.solution.energy
    eig = [r["min_eigenvalue"] for r in res.rows]
    slope = [r["dparameter_ds"] for r in res.rows]
    assert eig[0] > 0 > eig[-1] and slope[0] > 0 > slope[-1]
    assert max(r["volume"] for r in res.rows) < exact.volume + 0.05


def test_pendant_drop_laws():
    """``pendant_drop("surface")``'s laws: the gravity constant ``bond tension / R^2``, the
    target and the facet tensions follow ``with_parameters`` as the builder makes them."""
    from lisfem.exact import catalogue
    s = catalogue.pendant_drop("surface", bond=0.5, volume=1.0, radius=1.5, tension=2.0)
    assert set(s.parameters) == {"volume", "tension", "bond"}
    t = s.with_parameters(bond=0.8, volume=1.2, tension=3.0)
    fresh = catalogue.pendant_drop("surface", bond=0.8, volume=1.2, radius=1.5, tension=3.0)
    assert t.gravity == pytest.approx(fresh.gravity, rel=1e-15)
    assert t.bodies[0].target == fresh.bodies[0].target
    assert list(t.facet_tension) == list(fresh.facet_tension)
    assert t.metadata["bond"] == 0.8


CUBE_VOL = "// a cube of volume vol relaxing to a sphere\nPARAMETER vol = 1\n"


@pytest.mark.slow
def test_cli_arclength_on_a_soapfilm_file(tmp_path):
    """``lisfem sweep cube.fe --set vol=1:2:2 --arclength --csv OUT``: the branch of a SOAPFILM
    cube relaxing to a sphere, followed in its PARAMETER ``vol`` (a law) on the file's three
    levels (24, 96, 384 facets), every printed and written point an equilibrium of the finest
    mesh by the bubble's discrete identities ``E = c V^(2/3)``, ``P = 2E/(3V)`` (measured
    3e-16 relative), the volume rising past 2, no fold."""
    import pandas as pd
    from helpers import run_cli, soapfilm_cube
    fe = tmp_path / "cube.fe"
    fe.write_text(soapfilm_cube(CUBE_VOL, "volume vol"))
    csv = tmp_path / "branch.csv"
    code, out, err = run_cli(["sweep", str(fe), "--set", "vol=1:2:2", "--arclength", "--csv",
                              str(csv)])
    assert code == 0, err
    df = pd.read_csv(csv, comment="#")
    assert set(df["facets"]) == {384} and len(df) > 5 and df["vol"].iloc[-1] >= 2.0
    c = df["energy"].iloc[0]
    assert (abs(df["energy"] / df["vol"] ** (2 / 3) - c) < 1e-13 * c).all()
    assert (abs(df["pressure_body1"] - 2 * df["energy"] / (3 * df["vol"]))
            < 1e-13 * df["pressure_body1"]).all()
    assert "vol,energy,pressure_body1" in out and "fold" not in out


def test_cli_arclength_refuses_a_parameter_without_a_law(tmp_path):
    """A PARAMETER in a level set has no law (the branch needs ``G_lam`` from one): exit 2, the
    message naming the PARAMETER and where it is used, before any solve."""
    from helpers import run_cli
    fe = tmp_path / "zc.fe"
    fe.write_text(open("datafiles/mound_90.fe").read()
                  .replace("formula: x3 = 0", "formula: x3 = zc")
                  .replace("PARAMETER angle = 90", "PARAMETER zc = 0\nPARAMETER angle = 90"))
    code, out, err = run_cli(["sweep", str(fe), "--set", "zc=0:0.1:2", "--arclength"])
    assert code == 2
    assert "'zc' is not one" in err and "FORMULA of constraint 1" in err


def test_a_folds_bar_covers_levels_that_are_not_yet_monotone():
    """``pendant_drop("surface", bond=2)``'s fold followed with ``levels=3`` (by hand: 31 min
    on the loaded machine) gave 2.868257, 2.912442, 2.911184 on 40, 160, 640 facets against
    2.906507 by shooting: the changes alternate in sign (not the asymptotic range) and the
    extrapolated bar alone (0.0038) missed the true error (0.0047); the fold's bar is then at
    least three times the largest change, and covers it. Two levels are as before."""
    from lisfem.exact.young_laplace import pendant_drop_fold
    from lisfem.studies.surface_arclength import fold_estimate
    exact = pendant_drop_fold("axisymmetric", bond=2.0).volume
    best, err = fold_estimate([2.868257, 2.912442, 2.911184])
    assert abs(best - exact) <= err <= 3.0 * abs(2.912442 - 2.868257)
    best2, err2 = fold_estimate([2.868257, 2.912442])
    assert abs(best2 - exact) <= err2
