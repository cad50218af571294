"""The accuracy loop: solve coarse to fine, measure every level, refine until a target is met.

:func:`solve_levels` is :func:`lisfem.minimize` with every level kept (the minimiser keeps them,
and retries from a finer coarse level if a level fails); :func:`solve_with_error` measures every
level and estimates each measured quantity, the energy and the pressures
(:mod:`lisfem.accuracy.extrapolation`, above the noise floor of :mod:`lisfem.accuracy.noise`, plus the levels'
convergence error with a target), doubling the resolution for an accuracy target; :class:`ErrorEstimate` is its result.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Callable, Mapping

from lisfem.model import kinds
from lisfem.mesh.resampling import chain_edge_counts
from lisfem.accuracy.noise import (CORRECTION_TOL, NOISE_PER_RESIDUAL, PROBE_SAFETY, PROBE_STEPS,
                                   measured_values, newton_correction, noise_floor, roundoff_noise)
from lisfem.accuracy.extrapolation import best_levels, estimate_levels, relative_noise
from lisfem.accuracy.options import DEFAULT_COARSE as _DEFAULT_COARSE
from lisfem.accuracy.options import absolute_tolerances, missed_targets, split_options
from lisfem.model.scene import Scene

log = logging.getLogger(__name__)


# --- the coarse-to-fine schedule, keeping every level ----------------------------------------

@dataclass(frozen=True)
class LevelsResult:
    """Result of :func:`solve_levels`.

    solution     the finest :class:`~lisfem.solver.Solution` (``levels``, ``history`` and
                 ``nit`` cover all levels, like :func:`lisfem.minimize`)
    level_solutions  one Solution per level, coarse to fine
    coarse       the coarse edge count that succeeded (larger than asked after a retry)
    attempts     one record per try: coarse, success, message, levels reached
    seconds      wall time of the whole call
    """

    solution: object
    level_solutions: tuple
    coarse: int
    attempts: tuple
    seconds: float

    @property
    def success(self) -> bool:
        return bool(self.solution.success)


def solve_levels(scene: Scene, *, options=None, coarse: int = _DEFAULT_COARSE,
                 pressures: Mapping | None = None, retry: bool = True, counts=None,
                 start: Scene | None = None, **option_keywords) -> LevelsResult:
    """:func:`lisfem.minimize` (coarse to fine, with its retry from a finer coarse level and its
    parameter continuation from ``start``), returned with every level's solution, the tries and
    the wall time. ``options``: :class:`lisfem.solver.SolverOptions` (keywords of its field
    names override it)."""
    from lisfem.solver.driver import minimize
    from lisfem.solver.options import SolverOptions

    opts = SolverOptions.resolve(options, **option_keywords)
    t0 = time.perf_counter()
    sol = minimize(scene, options=opts, coarse=coarse, retry=retry, counts=counts,
                   pressures=pressures, start=start)
    return LevelsResult(solution=sol, level_solutions=sol.level_solutions,
                        coarse=sol.attempts[-1]["coarse"], attempts=sol.attempts,
                        seconds=time.perf_counter() - t0)


def default_measure(scene):
    """The measure hook of the scene's problem kind (:mod:`lisfem.model.kinds`), or None."""
    kind = kinds.kind_of(scene)
    return None if kind is None else kind.measure


#: with an accuracy target, the first coarse-to-fine pass ends at no fewer than
#: ``coarse * 2**START_DOUBLINGS`` edges on the largest chain (8, 16, 32, 64 by default), so the
#: first estimate already has four levels
START_DOUBLINGS = 3

#: with an accuracy target every error is raised by this many times the largest convergence
#: error of the last four levels (:func:`lisfem.accuracy.noise.newton_correction`: the change one more
#: Newton step makes). The extrapolant ``v_N + (v_N - v_{N/2}) / 3`` carries ``4/3`` of the
#: finest level's and ``1/3`` of the one before; 2 bounds their sum.
CORRECTION_FACTOR = 2.0


@dataclass(frozen=True)
class ErrorEstimate:
    """Result of :func:`solve_with_error`.

    :meth:`best` is the value to report: Richardson-extrapolated where the levels are in the
    asymptotic range, else the finest (:func:`best_estimate`); :meth:`error` its estimated
    absolute error.

    Parameters
    ----------
    solution : Solution
        The finest Solution (as :func:`lisfem.minimize` returns; its ``levels`` cover every level,
        each with ``edges``, ``nit``, ``residual`` and ``seconds``).
    measures : mapping
        The measured quantities at the finest level (name -> value): every float field of the
        measure (the problem kind's, see :mod:`lisfem.model.kinds`), ``energy``,
        ``pressure_<body>``.
    estimates : mapping
        Name -> :class:`Richardson` over the last ``levels`` levels (empty when fewer than two
        levels converged); ``estimates[name].error`` is the error of the *finest* value.
    level_measures : tuple
        The same quantities at every level used, coarse to fine.
    edges : tuple of int
        Edges per interface (largest chain) at those levels.
    attempts : tuple, default ()
        The schedule's tries (:attr:`Solution.attempts`).
    seconds : float, default 0.0
        Wall time of the call.
    levels_result : LevelsResult, optional
        The first coarse-to-fine pass (:func:`solve_levels`).
    best_values, best_errors : mapping
        Name -> :meth:`best` and :meth:`error`.
    asymptotic : mapping
        Name -> whether the levels are in the asymptotic range for it.
    targets : mapping
        Name -> absolute tolerance asked (empty without an accuracy target).
    target_met : bool, default True
        Whether every targeted quantity met its tolerance (True without a target).
    reason : str, optional
        Why the refinement stopped short of the target (None when it was met).
    missed : mapping
        Name -> ``(error, tolerance)`` of the quantities that missed it.
    history : tuple
        One record per level, coarse to fine: ``edges`` (per chain), ``nit``, ``seconds``,
        ``errors`` (name -> the estimated error of ``best(name)`` with the levels up to that one;
        empty for the first), ``finest_errors`` (name -> the estimated error of that level's own
        value, :meth:`finest_error` as it was then: what a pinned mesh reports).
    accuracy : float or mapping, optional
        The target as asked.
    sensitivities : Sensitivities, optional
        The derivatives asked for, with their error estimates.
    element_choice : ElementChoice, optional
        The element used, its measured order and why
        (:class:`lisfem.accuracy.element_choice.ElementChoice`; None when solved directly).
    """

    solution: object
    measures: Mapping
    estimates: Mapping
    level_measures: tuple
    edges: tuple
    attempts: tuple = ()
    seconds: float = 0.0
    levels_result: object = field(default=None, repr=False, compare=False)
    best_values: Mapping = field(default_factory=dict)
    best_errors: Mapping = field(default_factory=dict)
    asymptotic: Mapping = field(default_factory=dict)
    targets: Mapping = field(default_factory=dict)
    target_met: bool = True
    reason: str | None = None
    missed: Mapping = field(default_factory=dict)
    history: tuple = ()
    accuracy: object = None
    sensitivities: object = None
    element_choice: object = None     # lisfem.accuracy.element_choice.ElementChoice, when it chose

    @property
    def success(self) -> bool:
        return bool(self.solution.success)

    def value(self, name: str) -> float:
        """The finest level's value."""
        return float(self.measures[name])

    def extrapolated(self, name: str) -> float:
        return self.estimates[name].extrapolated

    def finest_error(self, name: str) -> float:
        """The estimated absolute error of the finest value (:meth:`value`)."""
        return float(self.estimates[name].error)

    def best(self, name: str) -> float:
        """The best estimate of ``name`` (see the class docstring)."""
        return float(self.best_values[name])

    def error(self, name: str) -> float:
        """The estimated absolute error of :meth:`best`."""
        return float(self.best_errors[name])

    @property
    def missed_by(self) -> float:
        """The largest ratio of estimated error to tolerance (<= 1 when the target was met;
        nan without a target)."""
        if not self.targets:
            return math.nan
        return max((self.best_errors.get(n, math.inf) / t if t > 0 else math.inf)
                   for n, t in self.targets.items())

    def summary(self) -> str:
        """One line: target met, or by how much it was missed and why."""
        if not self.targets:
            return "no accuracy target"
        if self.target_met:
            return f"accuracy target met (largest error/tolerance {self.missed_by:.2g})"
        worst = ", ".join(f"{n} error {e:.3g} > {t:.3g}" for n, (e, t) in self.missed.items())
        return f"accuracy target missed by {self.missed_by:.3g}x ({worst}): {self.reason}"

    def __repr__(self) -> str:
        """A few lines, as SciPy prints ``OptimizeResult`` (docs/outputs.md): status and accuracy
        target, then ``best ± error`` of the reported quantities (energy, pressures, the problem
        kind's estimated names), the levels and the element; never the whole Scene."""
        from lisfem.model import numfmt
        sol = self.solution
        scene = getattr(sol, "scene", None)
        kind = kinds.kind_of(scene) if scene is not None else None
        named = (*reported_names(scene, self.best_values),
                 *(kind.estimated if kind is not None else ())) if scene is not None else ()
        shown = [n for n in dict.fromkeys(named) if n in self.best_values]
        more = [n for n in self.best_values if n not in shown]
        items = [("success", self.success), ("message", getattr(sol, "message", None)),
                 ("accuracy", self.summary())]
        items += [(n, numfmt.quantity(n, self.best(n), self.error(n))) for n in shown]
        if more:
            items.append(("more", f"{numfmt.names_list(more, 4)}: best(name), error(name)"))
        if self.edges:
            items.append(("levels", f"{len(self.edges)} ({', '.join(map(str, self.edges))} "
                                    "edges on the largest interface)"))
        if self.element_choice is not None:
            items.append(("element", f"{self.element_choice.element} "
                                     f"({self.element_choice.reason})"))
        return numfmt.record("ErrorEstimate: best estimates with their estimated errors", items)


def reported_names(scene, measures: Mapping) -> tuple:
    """The quantities an accuracy target applies to: ``energy``, every ``pressure_<body>`` and
    the problem kind's ``targeted`` names (default its ``estimated`` ones: for LIS scenes
    theta_app, pressure_ratio, h, r; none for the catalogue's drops)."""
    kind = kinds.kind_of(scene)
    extra = () if kind is None else kind.estimated if kind.targeted is None else kind.targeted
    names = ["energy", *(n for n in measures if n.startswith("pressure_")), *extra]
    return tuple(n for n in dict.fromkeys(names) if n in measures)


def _finest_errors(lm, ed, levels: int, order, noise) -> dict:
    """name -> the estimated error of the last level's own value (as
    :meth:`ErrorEstimate.finest_error` computes it, over the last ``max(levels, 2)`` levels)."""
    est = estimate_levels(lm, ed, levels=max(levels, 2), order=order, noise=noise)
    return {n: float(r.error) for n, r in est.items()}


def solve_with_error(scene: Scene, *, options=None, solver=None,
                     measure: Callable | None | str = "auto", pressures: Mapping | None = None,
                     retry: bool = True, counts=None, start: Scene | None = None,
                     sensitivities=None, **keywords) -> ErrorEstimate:
    """Solve coarse to fine and return the measured quantities with error estimates.

    Without an accuracy target the scene is solved coarse to fine up to its own mesh (or
    ``counts``) exactly as :func:`lisfem.minimize` does, and every quantity gets its estimates
    from the levels. With ``accuracy=A`` the resolution keeps doubling until the estimated
    error of every reported quantity (:func:`reported_names`: the energy, each body's pressure
    and the problem kind's names, for LIS scenes theta_app, h, r and the pressure ratio) is at
    most ``A |best|``; ``accuracy={name: tol}`` asks absolute tolerances of the named
    quantities only. The first pass ends at no fewer than ``coarse * 2**3`` edges on the
    largest chain (the scene's counts doubled as needed); each further level refines the
    previous finest equilibrium (:func:`lisfem.mesh.refine`, every chain doubled) and re-solves
    it with :func:`lisfem.newton` from the previous pressures; no restart from coarse. It stops
    when the target is met, when the next level would exceed ``max_edges`` edges on a chain,
    when ``max_seconds`` have passed, or when a finer level fails to converge (the finest good
    level is kept).

    ``best(name)`` is the Richardson-extrapolated value where the levels are in the asymptotic
    range (observed order within 25% of the formal ``order``), else the finest value;
    ``error(name)`` its estimated absolute error (:func:`best_estimate`, measured against exact
    solutions in ``docs/accuracy.md``); with ``accuracy`` it also includes
    :data:`CORRECTION_FACTOR` times the largest convergence error of the last four levels
    (:func:`lisfem.accuracy.noise.newton_correction`: what the residual left below ``tol``).
    ``estimates[name]`` keeps the plain Richardson record of the last ``levels`` levels
    (``.error`` bounds the finest value).

    Parameters
    ----------
    scene : Scene or Surface
        The problem, with its initial mesh. A :class:`~lisfem.model.surface.Surface` goes to
        :func:`lisfem.accuracy.surface_levels.solve_surface_with_error` (levels by 1->4
        refinement; ``max_edges`` caps the mesh's edges; ``coarse`` is not used).
    options : AccuracyOptions, optional
        The accuracy knobs: ``accuracy``, ``max_edges``, ``max_seconds``, ``coarse``,
        ``levels``, ``order`` (:class:`lisfem.AccuracyOptions`, defaults: no target). A
        :class:`lisfem.SolverOptions` here (the form before the record) is taken as ``solver``.
    solver : SolverOptions, optional
        The options of every Newton solve (:class:`lisfem.SolverOptions`).
    measure : callable or None or "auto", default "auto"
        A function of a Solution returning a record with ``asdict()`` or a mapping of floats;
        ``"auto"`` uses the measure hook of the scene's problem kind (:mod:`lisfem.model.kinds`,
        e.g. :func:`lisfem.measure_lis`) and nothing otherwise. The energy and the pressures
        are always estimated.
    pressures : mapping, optional
        Body name -> starting pressure of the first solve.
    retry : bool, default True
        Restart from a finer coarse level when a level fails.
    counts : sequence of int, optional
        Edges per chain of the finest first-pass level (default: the scene's own).
    start : Scene, optional
        The parameter continuation's start scene (:func:`lisfem.minimize`).
    sensitivities : sequence of str, optional
        Parameters to differentiate every quantity by, each derivative with an error estimate
        from the levels (:func:`lisfem.solver.sensitivity.with_errors`).
    **keywords
        For compatibility, the old keywords: the fields of :class:`lisfem.AccuracyOptions`
        (``accuracy=``, ``max_edges=``, ...; ``None`` included, so ``max_edges=None`` means no
        cap) and of :class:`lisfem.SolverOptions` (``tol=``, ``spacing=``, ...; ``None``
        ignored) override the records. They are mapped onto the records in one place,
        :func:`lisfem.accuracy.options.split_options`.

    Returns
    -------
    ErrorEstimate
        The finest solution, the measured quantities, their best values and estimated errors,
        the levels' history and, with a target, whether it was met. A missed target leaves
        ``success`` true (the solve itself converged); ``target_met``, ``missed``,
        ``missed_by`` and ``reason`` say by how much and why.

    Raises
    ------
    TypeError
        An unknown keyword, or an options record of the wrong type.
    ValueError
        An option out of range (``levels`` below 2, a non-positive ``accuracy``, ...), or an
        ``accuracy`` mapping naming a quantity that is not measured.
    """
    acc, opts = split_options(options, solver, keywords)
    if getattr(scene, "model", None) == "surface":   # a Surface: levels by 1->4 refinement
        from lisfem.accuracy.surface_levels import solve_surface_with_error
        if counts is not None or start is not None:
            raise NotImplementedError("solve_with_error on a Surface takes no counts or start "
                                      "yet")
        out = ErrorEstimate(**solve_surface_with_error(
            scene, accuracy=acc.accuracy, max_edges=acc.max_edges, max_seconds=acc.max_seconds,
            levels=acc.levels, order=acc.order, solver=opts, pressures=pressures,
            measure=default_measure(scene) if measure == "auto" else measure))
        if sensitivities and out.success:      # lisfem.solver.surface_sensitivity
            from lisfem.accuracy.surface_levels import surface_best_levels
            from lisfem.solver.surface_sensitivity import surface_with_errors
            out = replace(out, sensitivities=surface_with_errors(
                out, sensitivities, estimator=surface_best_levels))
        return out
    accuracy, max_edges, max_seconds = acc.accuracy, acc.max_edges, acc.max_seconds
    coarse, levels, order = acc.coarse, acc.levels, acc.order
    if measure == "auto":
        measure = default_measure(scene)
    t0 = time.perf_counter()
    tol = float(opts.tol)
    if accuracy is not None:
        from lisfem.mesh.resampling import refinable_chains
        top = list(chain_edge_counts(scene) if counts is None else counts)
        grow = refinable_chains(scene)
        while top and any(grow) and max(c for c, g in zip(top, grow) if g) < \
                coarse * 2 ** START_DOUBLINGS:
            top = [2 * c if g else c for c, g in zip(top, grow)]
        counts = top
    check = opts.check_stability
    res = solve_levels(scene, options=opts.replace(check_stability=check and accuracy is None),
                       coarse=coarse, pressures=pressures, retry=retry, counts=counts,
                       start=start)
    good = [s for s in res.level_solutions if s.success] if res.success else []
    sol = res.solution
    lm = [measured_values(s, measure) for s in good]
    sols = list(good)            # the level solutions behind lm (the accuracy loop appends)
    resid = [float(s.residual) for s in good]

    # level index -> roundoff_noise there (measured only where the residual floor binds); the
    # floor of a quantity is then the smaller of the two (docs/accuracy.md: with it no estimate
    # fell below the true error over 72 random 2D sets, smallest ratio 1.3)
    probed: dict = {}

    def noise(k=None):     # the noise of the (last four) levels up to k
        k = len(resid) if k is None else k
        base = noise_floor(tol, resid[max(0, k - 4):k])
        if k - 1 not in probed:
            return base
        return {n: min(base, probed[k - 1].get(n, base)) for n in lm[k - 1]}

    ed = [max(chain_edge_counts(s.scene)) for s in good]
    history = []
    for k, lv in enumerate(sol.levels):
        history.append(dict(edges=list(lv["edges"]), nit=int(lv["nit"]),
                            seconds=float(lv.get("seconds", math.nan)), errors={}))
    if res.success:
        # estimated errors as they were after each level (the cost table of lisfem run)
        off = len(history) - len(lm)
        for k in range(1, len(lm)):
            history[off + k]["errors"] = best_levels(lm[:k + 1], ed[:k + 1], order=order,
                                                   noise=noise(k + 1))[1]
            history[off + k]["finest_errors"] = _finest_errors(lm[:k + 1], ed[:k + 1],
                                                               levels, order, noise(k + 1))
    targets: dict = {}
    met, reason, missed = True, None, {}
    quiet = opts.replace(check_stability=False)      # the further levels' Newton runs
    corrections: dict = {}   # level index -> newton_correction there (absolute)

    def corrected(err):
        # each error plus CORRECTION_FACTOR times the convergence error the last four levels
        # still have (a residual just below tol; docs/accuracy.md, "Round-off")
        ks = range(max(0, len(lm) - 4), len(lm))
        for k in ks:
            if k not in corrections:
                corrections[k] = newton_correction(sols[k], measure, options=quiet)
                if not corrections[k]:
                    log.warning("solve_with_error: the level with %d edges could not be "
                                "re-solved to %g tol; its convergence error is not in the "
                                "estimates", ed[k], CORRECTION_TOL)
        return {n: e + CORRECTION_FACTOR * max(corrections[k].get(n, 0.0) for k in ks)
                for n, e in err.items()}

    extra_levels = []
    while res.success and accuracy is not None:
        nz = noise()
        best, err, _ = best_levels(lm, ed, order=order, noise=nz)
        err = corrected(err)
        targets = absolute_tolerances(accuracy, reported_names(sol.scene, lm[-1]), best)
        missed = missed_targets(targets, err)
        if not missed:
            met, reason = True, None
            break
        met = False

        def floor_of(n):   # the absolute error floor of n on the current levels
            return relative_noise(nz, n) * max(abs(m[n]) for m in lm[-4:])

        # a missed quantity whose floor is already at its tolerance cannot meet it by
        # refining (the round-off grows with the mesh); it stops asking for finer levels once
        # its error is near that floor or the last doubling did not reduce it
        now = history[-1]["errors"]
        before = history[-2]["errors"] if len(history) >= 2 else {}
        at_floor = [n for n in missed if 1.01 * floor_of(n) >= targets[n] and (
            err[n] <= 3 * floor_of(n) or now.get(n, math.inf) >= before.get(n, math.inf))]
        if at_floor and len(lm) - 1 not in probed:
            # the residual floor binds: measure each quantity's own round-off noise at the
            # finest level instead (a few Newton steps), then look again
            probed[len(lm) - 1] = roundoff_noise(sol, measure, options=quiet)
            history[-1]["errors"] = best_levels(lm, ed, order=order, noise=noise())[1]
            history[-1]["finest_errors"] = _finest_errors(lm, ed, levels, order, noise())
            continue
        if len(at_floor) == len(missed):
            if probed.get(len(lm) - 1):
                why = (f"each one's scatter over {PROBE_STEPS} more Newton steps from the "
                       f"finest equilibrium, times {PROBE_SAFETY:g}; the edges of a small body "
                       f"lose digits to the size of its coordinates")
            else:
                why = (f"{noise_floor(tol, resid[-4:]):.1e} relative: tol={tol:g}, or "
                       f"{NOISE_PER_RESIDUAL:g} times the final KKT residuals, whose round-off "
                       f"grows with the mesh")
            reason = (f"the round-off noise of {', '.join(at_floor)} is already at their "
                      f"tolerance ({why}), and it grows with the mesh")
            break
        from lisfem.mesh.resampling import refinable_chains
        nxt = [2 * c if g else c for c, g in zip(chain_edge_counts(sol.scene),
                                                 refinable_chains(sol.scene))]
        if max_edges is not None and max(nxt) > max_edges:
            reason = (f"the next level would have {max(nxt)} edges on a curve, more than "
                      f"max_edges={max_edges}")
            break
        if max_seconds is not None and time.perf_counter() - t0 >= max_seconds:
            reason = (f"max_seconds={max_seconds:g} reached ({time.perf_counter() - t0:.1f} s "
                      f"spent)")
            break
        from lisfem.mesh.resampling import refine
        from lisfem.solver.driver import newton
        t1 = time.perf_counter()
        new = newton(refine(sol.scene, nxt), pressures=dict(sol.pressures), options=quiet)
        secs = time.perf_counter() - t1
        if not new.success:
            reason = (f"the level with {max(nxt)} edges did not converge ({new.message}); "
                      f"the previous level is reported")
            log.warning("solve_with_error: %s", reason)
            break
        lv = dict(new.levels[0], seconds=secs)
        extra_levels.append((new, lv))
        sol = new
        sols.append(new)
        lm.append(measured_values(new, measure))
        ed.append(max(nxt))
        resid.append(float(new.residual))
        history.append(dict(edges=list(nxt), nit=int(new.nit), seconds=secs,
                            errors=best_levels(lm, ed, order=order, noise=noise())[1],
                            finest_errors=_finest_errors(lm, ed, levels, order, noise())))
    if extra_levels:
        sol = _merged_solution(res.solution, extra_levels)
    if accuracy is not None and check and sol.success:
        sol = _with_stability(sol, opts.spacing)
    if res.success and lm:
        best, err, asym = best_levels(lm, ed, order=order, noise=noise())
        if accuracy is not None:
            err = corrected(err)
            history[-1]["errors"] = dict(err)
    else:
        best, err, asym = {}, {}, {}
    if accuracy is not None and not res.success:
        met, reason = False, "the solve failed"
    k = max(levels, 2)
    est = estimate_levels(lm, ed, levels=k, order=order, noise=noise()) if res.success else {}
    finest = lm[-1] if lm and res.success else {}
    out = ErrorEstimate(
        solution=sol, measures=MappingProxyType(dict(finest)), estimates=MappingProxyType(est),
        level_measures=tuple(lm[-k:]), edges=tuple(ed[-k:]), attempts=res.attempts,
        seconds=time.perf_counter() - t0, levels_result=res,
        best_values=MappingProxyType(best), best_errors=MappingProxyType(err),
        asymptotic=MappingProxyType(asym), targets=MappingProxyType(targets),
        target_met=bool(met), reason=reason, missed=MappingProxyType(missed),
        history=tuple(history), accuracy=accuracy)
    if sensitivities and out.success:
        from lisfem.solver.sensitivity import with_errors
        out = replace(out, sensitivities=with_errors(out, sensitivities,
                                                     estimator=best_levels))
    return out


def _merged_solution(first, extra):
    """The finest Solution of the doubling levels, with every level's record, history and
    iterations (like :func:`lisfem.minimize`'s)."""
    last = extra[-1][0]
    levels = tuple(first.levels) + tuple(lv for _, lv in extra)
    history = tuple(first.history) + tuple(h for s, _ in extra for h in s.history)
    level_solutions = tuple(first.level_solutions) + tuple(s for s, _ in extra)
    sol = replace(last, levels=levels, history=history, level_solutions=level_solutions,
                  nit=int(first.nit) + sum(int(s.nit) for s, _ in extra),
                  attempts=first.attempts)
    return sol


def _with_stability(sol, spacing=True):
    """``sol`` with the saddle check made on its own (finest) level, as minimize does."""
    from lisfem.solver.stability import check_stability
    min_eig, text = check_stability(sol, spacing=spacing)   # warns (SaddleWarning) on a saddle
    return replace(sol, min_reduced_eigenvalue=min_eig,
                   warnings=tuple(sol.warnings) + ((text,) if text else ()))
