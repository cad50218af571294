"""The pendant drop builder against its shooting reference; pseudo-arclength continuation
through the fold, and natural-parameter sweeps that stop at it."""

import numpy as np
import pytest

import lisfem
from lisfem.exact import young_laplace as yl


def test_pendant_drop_matches_the_shooting_reference():
    s = lisfem.pendant_drop("axisymmetric", bond=1.0, volume=2.0, resolution=32)
    est = lisfem.solve_with_error(s)
    ref = yl.pendant_drop_exact("axisymmetric", bond=1.0, volume=2.0)
    p = est.estimates["pressure_drop"]
    assert est.success
    assert abs(p.extrapolated - ref.pressure) <= 3 * p.error
    assert abs(p.value - ref.pressure) <= 3 * p.error
    assert est.solution.x[0, 1] == pytest.approx(-ref.height, abs=4e-3)   # 32 edges: 1.3e-3 measured


def test_pendant_drop_rejects_bad_input():
    with pytest.raises(ValueError, match="bond"):
        lisfem.pendant_drop("axisymmetric", bond=-1.0)
    with pytest.raises(ValueError, match="volume"):
        lisfem.pendant_drop("axisymmetric", volume=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("bond", [2.0])
def test_arclength_passes_the_fold_and_locates_it(bond):
    exact = yl.pendant_drop_fold("axisymmetric", bond=bond).volume
    res = lisfem.sweep(lisfem.pendant_drop, "volume", [0.8 * exact, 1.2 * exact],
                       fixed=dict(model="axisymmetric", bond=bond, resolution=32),
                       method="arclength")
    assert len(res.folds) == 1
    f = res.folds[0]
    assert abs(f.value - exact) <= f.error
    assert f.error < 1e-3 * exact
    # the branch turns back: the volume rises to the fold, then falls, and the reduced
    # Hessian's smallest eigenvalue is positive before the fold and negative after it
    v = res.column("volume")
    k = int(np.argmax(v))
    assert 0 < k < len(v) - 1 and v[-1] < v[k]
    eig = res.column("min_eigenvalue")
    assert np.all(eig[: k] > 0) and np.all(eig[k + 1:] < 0)


@pytest.mark.slow
def test_natural_sweep_stops_at_the_fold_with_a_clear_message():
    exact = yl.pendant_drop_fold("axisymmetric", bond=1.0).volume
    res = lisfem.sweep(lisfem.pendant_drop, "volume", [0.9 * exact, 1.03 * exact, 1.1 * exact],
                       fixed=dict(model="axisymmetric", bond=1.0, resolution=16))
    assert list(res.success) == [True, False, False]
    for r in res.rows[1:]:
        assert r["message"].startswith("no equilibrium beyond volume = ")
        assert "fold at volume" in r["message"]


def test_cli_arclength_sweep_of_a_datafile_follows_the_exact_branch(tmp_path):
    """``lisfem sweep FILE --set V=..:..:2 --arclength --csv``, from the datafile's crude
    polygon: every branch point against the exact 2D cap of its own area (the sessile drop
    at 60 deg has no fold: the volume rises monotonically through the interval, every point
    stable). Measured: pressure 3.05e-4 relative above the continuum at 16 edges (O(N^-2))."""
    import io
    import math
    import os

    from lisfem.cli import main
    from lisfem.exact.reference import cap_2d_exact
    from lisfem.studies.sweep_csv import read_csv
    path = tmp_path / "branch.csv"
    data = os.path.join(os.path.dirname(__file__), "..", "datafiles", "sessile_drop_2d.fe")
    out = io.StringIO()
    code = main(["sweep", data, "--set", "volume=0.5:0.55:2", "--arclength", "--resolution",
                 "16", "--csv", str(path), "-q"], out=out)
    assert code == 0
    assert "fold" not in out.getvalue()
    rows = read_csv(path)
    v = np.array([r["volume"] for r in rows])
    assert len(rows) >= 3 and v[0] == pytest.approx(0.5) and v[-1] >= 0.55
    assert np.all(np.diff(v) > 0)
    for r in rows:
        exact = cap_2d_exact(r["volume"], math.radians(60))
        assert r["success"]
        assert abs(r["pressure_drop"] / exact.pressure - 1) < 1e-3
        assert r["min_eigenvalue"] > 0


def test_arclength_csv_keeps_the_points_found_before_an_interruption(tmp_path):
    """A branch cut short (here the builder fails near the end of the finest walk) keeps
    every point already found in its CSV: the same rows, bit for bit, as the uninterrupted
    branch's first ones."""
    from lisfem.studies.sweep_csv import read_csv
    fixed = dict(model="string", resolution=16, theta_young=1.2)
    calls = []

    def counted(**kw):
        calls.append(kw)
        return lisfem.sessile_drop(**kw)

    full = lisfem.sweep(counted, "volume", [1.0, 1.08], fixed=fixed, method="arclength",
                        csv=tmp_path / "full.csv")
    total = len(calls)
    assert read_csv(tmp_path / "full.csv") == [dict(r) for r in full.rows]

    def fails_late(**kw):
        calls.append(kw)
        if len(calls) == total + total - 2:
            raise RuntimeError("the node went down")
        return lisfem.sessile_drop(**kw)

    with pytest.raises(RuntimeError, match="node went down"):
        lisfem.sweep(fails_late, "volume", [1.0, 1.08], fixed=fixed, method="arclength",
                     csv=tmp_path / "cut.csv")
    kept = read_csv(tmp_path / "cut.csv")
    assert 1 <= len(kept) < len(full.rows)
    assert kept == [dict(r) for r in full.rows[:len(kept)]]


def test_arclength_refuses_an_accuracy_target():
    with pytest.raises(ValueError, match="no accuracy target"):
        lisfem.sweep(lisfem.sessile_drop, "volume", [1.0, 1.1], method="arclength",
                     accuracy=1e-6, fixed=dict(model="string", resolution=8))


def test_arclength_with_a_named_element():
    """``element="arc"`` converts the branch's scenes: on a 2D cap arcs are exact, so every
    branch point's pressure is the exact cap's to round-off (straight edges at 8: 1.3e-3);
    ``element="auto"`` is refused (there is no accuracy target to choose by)."""
    from lisfem.exact.reference import cap_2d_exact
    fixed = dict(model="string", resolution=8, theta_young=1.2)
    res = lisfem.sweep(lisfem.sessile_drop, "volume", [1.0, 1.02], fixed=fixed,
                       method="arclength", element="arc")
    assert len(res.rows) >= 2
    for r in res.rows:
        assert abs(r["pressure_drop"] / cap_2d_exact(r["volume"], 1.2).pressure - 1) < 1e-10
    with pytest.raises(ValueError, match="cannot choose"):
        lisfem.sweep(lisfem.sessile_drop, "volume", [1.0, 1.02], fixed=fixed,
                     method="arclength", element="auto")


def test_a_branch_point_through_a_wall_is_a_failed_row(monkeypatch):
    """Arclength follows the walls inactive, so each point's row is checked for admissibility:
    with the check made to find a vertex through a wall, every row is a failure naming it,
    not a success (the admissible branch above: every row a success)."""

    def sweep():
        return lisfem.sweep(lisfem.pendant_drop, "volume", [0.5, 0.6],
                            fixed=dict(model="axisymmetric", bond=0.3, resolution=16),
                            method="arclength")

    assert all(r["success"] for r in sweep().rows)
    monkeypatch.setattr("lisfem.solver.admissibility.admissibility",
                        lambda scene, *a, **k: ["vertex 3 through wall 1"])
    rows = sweep().rows
    assert rows and not any(r["success"] for r in rows)
    assert all("inadmissible: vertex 3 through wall 1" in r["message"] for r in rows)
