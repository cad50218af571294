"""SolverOptions reaches every Newton run from every entry point (newton, minimize,
solve_levels, solve_with_error, sweep, the datafile Engine), and the old keywords still work."""

import pytest

import lisfem
from lisfem.evolver.engine import Engine
from lisfem.accuracy import solve_levels, solve_with_error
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
    assert seen, "no Newton run was seen"
    want = CUSTOM.replace(**except_)
    for o in seen:
        assert all(getattr(o, f) == getattr(want, f) for f in NEWTON_FIELDS), o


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
    with pytest.raises(TypeError, match="unknown solver option"):
        solve_with_error(_bubble(), tolerance=1e-9)
    with pytest.raises(ValueError, match="max_iter"):
        SolverOptions(max_iter=0)
    with pytest.raises(ValueError, match="tol"):
        SolverOptions(tol=-1.0)
