"""SolverOptions reaches every Newton run from every entry point (newton, minimize,
solve_levels, solve_with_error, sweep, the datafile Engine), and the old keywords still work;
AccuracyOptions (the accuracy loop's record) is validated once and reaches the loop and the
sweeps, with the old keywords mapped onto it."""

import pytest

import lisfem
from lisfem.evolver.engine import Engine
from lisfem.accuracy import solve_levels, solve_with_error
from lisfem.accuracy.noise import CORRECTION_TOL
from lisfem.accuracy.options import AccuracyOptions, split_options
from lisfem.solver import SolverOptions, iteration
from lisfem.studies.line_sweep import sweep_line

CUSTOM = SolverOptions(tol=3e-10, vol_rtol=5e-12, max_iter=40, spacing=False,
                       check_stability=False)
NEWTON_FIELDS = ("tol", "vol_rtol", "max_iter", "spacing")


@pytest.fixture
def runs(monkeypatch):
    """Every Newton run's effective options."""
    seen = []
    real = iteration.run

    def spy(prob, *args, **kw):
        seen.append(SolverOptions.resolve(kw.get("options"),
                                          **{k: kw.get(k) for k in NEWTON_FIELDS}))
        return real(prob, *args, **kw)

    monkeypatch.setattr(iteration, "run", spy)
    return seen


def _bubble(n=16):
    return lisfem.free_bubble(resolution=n)


def _all_custom(seen, **except_):
    """Every Newton run had the custom options; the accuracy loop's convergence-error re-solves
    (:func:`lisfem.accuracy.noise.newton_correction`) run at ``CORRECTION_TOL`` times the custom
    ``tol``, derived from it, and at least one run had the custom ``tol`` itself."""
    assert seen, "no Newton run was seen"
    want = CUSTOM.replace(**except_)
    for o in seen:
        assert all(getattr(o, f) == getattr(want, f) for f in NEWTON_FIELDS if f != "tol"), o
        assert o.tol in (want.tol, want.tol * CORRECTION_TOL), o
    assert any(o.tol == want.tol for o in seen)


ENTRY_POINTS = {
    "newton": lambda **kw: lisfem.newton(_bubble(), **kw),
    "minimize": lambda **kw: lisfem.minimize(_bubble(), **kw),
    "solve_levels": lambda **kw: solve_levels(_bubble(), **kw).solution,
    "solve_with_error": lambda **kw: solve_with_error(_bubble(), **kw).solution,
    "solve_with_error(accuracy)": lambda **kw: solve_with_error(
        _bubble(), accuracy=1e-3, max_edges=64, **kw).solution,
    "sweep": lambda **kw: sweep_line(lisfem.free_bubble, "volume", [3.0, 3.3],
                                     fixed=dict(resolution=16), keep_solutions=True,
                                     **kw).solutions[-1],
    "Engine.solve": lambda **kw: Engine(_bubble(), **kw).solve(),
    "Engine.solve_with_error": lambda **kw: Engine(_bubble(), **kw).solve_with_error().solution,
}


@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
def test_every_option_reaches_every_newton_run(entry, runs):
    sol = ENTRY_POINTS[entry](options=CUSTOM)
    assert sol.success, sol.message
    _all_custom(runs)
    assert sol.min_reduced_eigenvalue is None          # check_stability=False reached it


@pytest.mark.parametrize("entry", ["newton", "minimize", "solve_with_error", "sweep"])
def test_stability_check_on_by_default(entry):
    sol = ENTRY_POINTS[entry]()
    assert sol.success and sol.min_reduced_eigenvalue is not None


def test_engine_iterate_keeps_its_own_semantics(runs):
    eng = Engine(_bubble(), options=CUSTOM.replace(spacing=True))
    eng.iterate(3)
    # g n: n steps, every coordinate free first; if those do not converge, the equal-edge rows
    # (n steps) and a free polish of their equilibrium (the options' own max_iter); the
    # tolerances are the options' in every run
    _all_custom(runs[:1], max_iter=3, spacing=False)
    for o in runs[1:]:
        assert (o.tol, o.vol_rtol) == (CUSTOM.tol, CUSTOM.vol_rtol), o
        assert (o.max_iter, o.spacing) in ((3, True), (CUSTOM.max_iter, False),
                                           (CUSTOM.max_iter, True)), o


def test_old_keywords_override_the_options(runs):
    sol = lisfem.minimize(_bubble(), options=CUSTOM, tol=2e-10)
    assert sol.success
    _all_custom(runs, tol=2e-10)


def test_solve_with_error_accepts_spacing(runs):
    """Once a TypeError (solve_levels() got an unexpected keyword argument 'spacing')."""
    est = solve_with_error(_bubble(), spacing=False)
    assert est.success and runs and all(not o.spacing for o in runs)


def test_bad_options_are_refused_by_name():
    with pytest.raises(TypeError, match="unknown solver option.*tolerance"):
        lisfem.solver.SolverOptions.resolve(None, tolerance=1e-9)
    with pytest.raises(TypeError, match="unknown solver or accuracy option.*tolerance"):
        solve_with_error(_bubble(), tolerance=1e-9)
    with pytest.raises(ValueError, match="max_iter"):
        SolverOptions(max_iter=0)
    with pytest.raises(ValueError, match="tol"):
        SolverOptions(tol=-1.0)


# --- AccuracyOptions ----------------------------------------------------------------------

@pytest.mark.parametrize("bad, field", [
    (dict(accuracy=-1e-3), "accuracy"), (dict(accuracy=0.0), "accuracy"),
    (dict(accuracy=float("nan")), "accuracy"), (dict(accuracy={"energy": -1.0}), "accuracy"),
    (dict(accuracy=True), "accuracy"), (dict(max_edges=0), "max_edges"),
    (dict(max_edges=16.5), "max_edges"), (dict(max_seconds=0.0), "max_seconds"),
    (dict(max_seconds=float("inf")), "max_seconds"), (dict(coarse=0), "coarse"),
    (dict(coarse=4.0), "coarse"), (dict(levels=1), "levels"), (dict(order=-2.0), "order"),
])
def test_accuracy_options_refuse_bad_values_by_name(bad, field):
    with pytest.raises(ValueError, match=field):
        AccuracyOptions(**bad)
    with pytest.raises(ValueError, match=field):        # replace() validates again
        AccuracyOptions().replace(**bad)


def test_accuracy_options_keep_a_copy_of_a_mapping_target():
    target = {"energy": 1e-6}
    opts = AccuracyOptions(accuracy=target)
    target["energy"] = 1.0
    assert opts.accuracy == {"energy": 1e-6}


def test_split_options_maps_the_old_keywords_in_one_place():
    acc, solver = split_options(None, None, dict(accuracy=1e-4, max_edges=None, tol=2e-10))
    assert acc == AccuracyOptions(accuracy=1e-4, max_edges=None)    # None: no cap
    assert solver == SolverOptions(tol=2e-10)
    acc, solver = split_options(CUSTOM, None, {})        # a SolverOptions as options: the old form
    assert acc == AccuracyOptions() and solver is CUSTOM
    with pytest.raises(TypeError, match="solver is given too"):
        split_options(CUSTOM, CUSTOM, {})
    with pytest.raises(TypeError, match="AccuracyOptions"):
        AccuracyOptions.resolve(CUSTOM)
    with pytest.raises(TypeError, match="unknown solver or accuracy option.*max_edge"):
        split_options(None, None, dict(max_edge=64))


def test_accuracy_options_reach_the_loop():
    """The record's cap stops the refinement (the reason names it), as the old keyword did,
    and both give the same levels and estimates."""
    new = solve_with_error(_bubble(), options=AccuracyOptions(accuracy=1e-12, max_edges=64))
    old = solve_with_error(_bubble(), accuracy=1e-12, max_edges=64)
    assert not new.target_met and "max_edges=64" in new.reason
    assert new.edges == old.edges and max(new.edges) == 64
    assert dict(new.best_values) == dict(old.best_values)
    assert dict(new.best_errors) == dict(old.best_errors)


def test_solver_record_as_solver_keyword(runs):
    est = solve_with_error(_bubble(), options=AccuracyOptions(levels=2), solver=CUSTOM)
    assert est.success and len(est.level_measures) == 2
    _all_custom(runs)
    assert est.solution.min_reduced_eigenvalue is None


def test_sweep_takes_the_records_and_the_old_keywords_alike(tmp_path):
    kw = dict(fixed=dict(resolution=16))
    new = sweep_line(lisfem.free_bubble, "volume", [3.0, 3.3],
                     options=AccuracyOptions(levels=2, coarse=4), solver=SolverOptions(tol=3e-10),
                     **kw)
    old = sweep_line(lisfem.free_bubble, "volume", [3.0, 3.3], error_levels=2, coarse=4,
                     tol=3e-10, **kw)
    assert new.settings == old.settings
    assert new.settings["error_levels"] == 2 and new.settings["coarse"] == 4
    assert new.settings["solver"] == {"tol": 3e-10}
    assert [r["energy"] for r in new.rows] == [r["energy"] for r in old.rows]
    assert all(r["success"] for r in new.rows)


def test_grid_takes_the_records():
    from lisfem.studies.grid import sweep_grid
    res = sweep_grid(lisfem.free_bubble, {"volume": [3.0], "resolution": [16]},
                     options=AccuracyOptions(levels=2), solver=SolverOptions(tol=3e-10))
    assert res.settings["sweep"] == {"accuracy": None, "max_edges": None,
                                     "max_seconds": None, "error_levels": 2, "tol": 3e-10}
    assert all(res.success)


def test_cli_builds_the_accuracy_record_from_its_flags():
    from argparse import Namespace

    from lisfem.cli.common import accuracy_options
    assert accuracy_options(Namespace(accuracy=None, max_edges=None, max_seconds=None)) \
        == AccuracyOptions()
    assert accuracy_options(Namespace(accuracy=1e-6, max_edges=128, max_seconds=5.0)) \
        == AccuracyOptions(accuracy=1e-6, max_edges=128, max_seconds=5.0)


def test_accuracy_options_are_public():
    assert lisfem.AccuracyOptions is AccuracyOptions and "AccuracyOptions" in lisfem.__all__


def test_element_choice_takes_the_accuracy_record(runs):
    """solve_with_element (lisfem run's path): the record's target and cap, as the keywords;
    the pilots and the final solve get solver= (every Newton run custom)."""
    from lisfem.accuracy.element_choice import solve_with_element
    new = solve_with_element(_bubble(), options=AccuracyOptions(accuracy=1e-4, max_edges=64),
                             solver=CUSTOM)
    _all_custom(runs)
    old = solve_with_element(_bubble(), accuracy=1e-4, max_edges=64, options=CUSTOM)
    assert new.element_choice.element == old.element_choice.element
    assert new.targets and dict(new.targets) == dict(old.targets)
    assert new.edges == old.edges and dict(new.best_values) == dict(old.best_values)
