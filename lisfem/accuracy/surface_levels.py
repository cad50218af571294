"""The accuracy loop for triangulated surfaces: levels by 1->4 refinement, Richardson in h^2.

:func:`lisfem.solve_with_error` dispatches here (and wraps the result in an
:class:`~lisfem.accuracy.loop.ErrorEstimate`) for a :class:`~lisfem.model.surface.Surface`.
Each level is a converged Newton solve to the true discrete minimum of its mesh
(:func:`lisfem.solver.surface_driver.minimize`), started from the previous level's equilibrium
refined 1->4, which halves the mesh size ``h``; flat facets give ``E(h) = E* + a h^2 + b h^4 +
...`` (docs/surface-model.md, table 5), so the estimates are those of the 2D loop
(:func:`lisfem.accuracy.extrapolation.best_levels`, refinement ratio 2 in ``h``, ``order`` 2;
from four levels an extrapolant's bar also at its extrapolants' own order,
:func:`extrapolant_order_bar`),
above the solver's noise floor (:func:`lisfem.accuracy.noise.noise_floor`: the relative ``tol``
or ten times the levels' final residuals, which also bounds what convergence leaves in each
level's values). Estimated: the energy, each body's pressure (``pressure_<body>``) and the
float fields of the problem kind's measure (:mod:`lisfem.exact.surface_measure`).

On a free closed mesh a stationary state satisfies ``2A = 3PV`` exactly, so a bubble's
pressure error equals its energy error: the pressure is not a second, independent accuracy check
there (the identity checks the multiplier).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from types import MappingProxyType
from typing import Mapping

from lisfem.accuracy.extrapolation import best_levels, estimate_levels, relative_noise
from lisfem.accuracy.noise import measured_values, noise_floor
from lisfem.accuracy.options import absolute_tolerances, missed_targets

#: levels of the first pass when the surface does not say (``metadata["refinements"]``): three
#: levels are the fewest a Richardson estimate with an observed order needs
MIN_REFINEMENTS = 2


#: levels from which the second Richardson step (:func:`surface_best_levels`) is tried: the
#: ``h^2`` extrapolants of the last four levels, so that their own order of convergence is
#: observed (not assumed) before they are extrapolated again
SECOND_STEP_LEVELS = 5

#: relative agreement of the second step's observed order with ``p + 2`` that earns the
#: safety factor 1.25 (else 3): the closed surfaces' extrapolants show 3.87-3.99 (icosphere,
#: cube), the drop's on a plane 3.4-3.7 (:func:`surface_best_levels`): an ``h^4 log h`` term of
#: the contact line, whose apparent order approaches 4 only as ``1 / |log h|`` and which the
#: second step turns into a pure ``h^4`` (docs/surface-model.md, "The contact line's term")
SECOND_STEP_ORDER_MATCH = 0.05


#: Roache's safety factor of a bar taken at an order observed on one triple of values (not
#: confirmed by a second triple): the bar of the ``h^p`` extrapolant at the order its own
#: extrapolants show (:func:`extrapolant_order_bar`)
OBSERVED_ORDER_SAFETY = 3.0


#: how far above ``p + 2`` (relative) the extrapolants' observed order may be and still take
#: the bar at order ``p + 2`` (:func:`extrapolant_order_bar`): the plates' 4.10, the catenoid's
#: 4.23 and a drop's wetted radius at 4.13 are a one-sided ``h^6`` term of a few per cent (with
#: ``h^4`` and ``h^6`` alone, ``q <= 4.4`` is an ``h^6`` term at most 3% of the ``h^4`` one at
#: the finest level, where a straddle shows ``q >= 6.3``); the one straddle measured, theta_app's
#: 4.72 on axisymmetric levels (docs/accuracy.md item 3), is 18% above and keeps the guard
ORDER_ABOVE_MARGIN = 0.1


def extrapolant_order_bar(values, ratios, order=2.0, *, floor=0.0):
    """The bar of the finest ``h^p`` extrapolant ``R_N`` at the order its extrapolants are
    observed to converge, or None.

    From the last four ``values`` (coarse to fine, ``ratios`` between them) the three
    extrapolants ``R_k = v_k + (v_k - v_{k-1}) / (r^p - 1)`` give their observed order ``q``
    (Roache's fixed point for unequal ratios); where ``p <= q <= p + 2`` (they converge, no
    slower than the first step's order and no faster than the next even term of flat facets'
    ``h^2, h^4`` expansion allows) the bar is Roache's grid convergence index of the
    extrapolants at that order, ``F_s |R_N - R_{N/2}| / (r^q - 1)`` with ``F_s`` =
    :data:`OBSERVED_ORDER_SAFETY` (3: the order of one triple, not confirmed), at least
    ``floor``; where ``p + 2 < q <= (p + 2)(1 +`` :data:`ORDER_ABOVE_MARGIN` ``)`` it is the
    index at order ``p + 2`` on the estimator's guard, ``F_s |R_{N/2} - R_{N/4}| / (r^(p + 2)
    (r^(p + 2) - 1))`` (the previous difference, as if the last one were a cancellation). None
    outside that range (fewer than four values, extrapolants that do not
    converge or whose last difference is within ``floor``, ``q`` below ``p``, where :func:`~lisfem.accuracy.extrapolation.best_estimate`'s
    bar at ``min(q, p)`` is Roache's own, or above the margin, where its guard against a
    cancellation applies). :func:`surface_best_levels` takes the smaller of this and the
    estimator's ``1.25 |R_N - R_{N/2}| / (r^p - 1)``, which assumes the extrapolants converge
    at only the first step's order: 6.25 times their error for a clean ``h^4`` second term
    (docs/accuracy.md), against 3 here. Pure numerics on the values."""
    from lisfem.accuracy.extrapolation import observed_order

    v = [float(x) for x in values][-4:]
    r = [float(x) for x in ratios][-3:]
    if len(v) < 4 or len(r) < 3 or order is None:
        return None
    R = [v[k] + (v[k] - v[k - 1]) / (r[k - 1] ** order - 1) for k in (1, 2, 3)]
    da, db = R[1] - R[0], R[2] - R[1]
    if abs(db) <= floor:         # at the noise: no order to observe
        return None
    q = observed_order(da, db, r[1], r[2])
    top = order + 2.0
    if not (math.isfinite(q) and order <= q <= top * (1.0 + ORDER_ABOVE_MARGIN)):
        return None
    if q > top:      # the estimator's guard: the previous difference at order p + 2
        db = abs(da) / r[2] ** top
    return max(OBSERVED_ORDER_SAFETY * abs(db) / (r[2] ** min(q, top) - 1), floor)


def surface_best_levels(level_measures, edges, *, order=2.0, noise=1e-10) -> tuple:
    """``(best, error, asymptotic)`` as :func:`lisfem.accuracy.extrapolation.best_levels`,
    from four levels with the bar of an extrapolant at its extrapolants' observed order where
    that is smaller (:func:`extrapolant_order_bar`), and with a second Richardson step where it
    is proven: from :data:`SECOND_STEP_LEVELS` levels on,
    the ``h^p`` extrapolants ``R_k = v_k + (v_k - v_{k-1}) / (2^p - 1)`` of each quantity are
    themselves estimated at order ``p + 2`` (:func:`~lisfem.accuracy.extrapolation.
    best_estimate` on the last four of them: their observed order must agree with ``p + 2``
    within 25% and their own extrapolants must converge), and that estimate replaces the
    first one when its error is smaller. Flat facets have ``E(h) = E* + a h^2 + b h^4 + ...``
    (docs/surface-model.md table 5: the two steps gain four to five digits over one). Where the
    extrapolants' observed order (of their last three) is more than
    :data:`SECOND_STEP_ORDER_MATCH` off ``p + 2`` (a drop's contact line: 3.4-3.7 against 4,
    measured on every triple of levels), the extrapolation at ``p + 2`` leaves part of their error
    behind and the estimator's safety factor 1.25 is not earned: the bar is taken with
    Roache's factor 3 for an unconfirmed order (3/1.25 times the estimator's), as the first step
    does outside its asymptotic range (measured on the cap at 90 degrees: the estimator's own
    bar 1.01 times the true error at 24,576 facets, 2.4 times with the factor)."""
    from lisfem.accuracy.extrapolation import best_estimate, richardson

    best, err, asym = best_levels(level_measures, edges, order=order, noise=noise)
    lm = list(level_measures)
    ed = [float(e) for e in edges]
    if order is not None and len(lm) >= 4:
        for name in list(best):
            vals = [m.get(name) for m in lm[-4:]]
            if not asym.get(name) or any(v is None or not math.isfinite(v) for v in vals):
                continue
            floor = relative_noise(noise, name) * max(abs(v) for v in vals)
            bar = extrapolant_order_bar(vals, [ed[k] / ed[k - 1] for k in range(len(ed) - 3,
                                                                              len(ed))],
                                        order, floor=floor)
            if bar is not None and bar < err[name]:
                err[name] = bar
    if order is None or len(lm) < SECOND_STEP_LEVELS:
        return best, err, asym
    for name in list(best):
        if not asym.get(name):
            continue
        vals = [m.get(name) for m in lm]
        if any(v is None or not math.isfinite(v) for v in vals):
            continue
        R = [vals[k] + (vals[k] - vals[k - 1]) / ((ed[k] / ed[k - 1]) ** order - 1)
             for k in range(1, len(vals))][-4:]
        rr = [ed[k] / ed[k - 1] for k in range(2, len(vals))][-3:]
        b2, e2, a2 = best_estimate(R, rr, order + 2.0, noise=relative_noise(noise, name))
        q = richardson(R[-3:], rr[-2:], None).order
        if not abs(q - (order + 2.0)) <= SECOND_STEP_ORDER_MATCH * (order + 2.0):
            e2 *= 3.0 / 1.25       # an order not confirmed: Roache's safety factor 3, not 1.25
        if a2 and e2 < err[name]:
            best[name], err[name] = b2, e2
    return best, err, asym


#: the words of a stop because a finer level did not converge (:func:`stopped_at_a_failed_level`)
LEVEL_FAILED = "did not converge"


def stopped_at_a_failed_level(reason) -> bool:
    """Did the accuracy loop stop because a finer level failed (its ``reason``)?"""
    return bool(reason) and f"edges {LEVEL_FAILED} (" in reason


def _rescue_note(sol) -> str:
    rec = sol.levels[0] if sol.levels else {}
    if not rec.get("rescued"):
        return ""
    return "; solved again after equiangulation and from its start mesh equiangulated, in vain"


def surface_reported_names(measures: Mapping) -> tuple:
    """The quantities an accuracy target applies to: ``energy`` and every ``pressure_<body>``."""
    return tuple(n for n in measures if n == "energy" or n.startswith("pressure_"))


def solve_surface_with_error(surface, *, accuracy=None, max_edges: int | None = None,
                             max_seconds: float | None = None, levels: int = 3,
                             order: float | None = 2.0, solver=None,
                             pressures: Mapping | None = None, measure=None):
    """Solve a surface coarse to fine and estimate the energy and pressures with error bars.

    The first pass is :func:`lisfem.solver.surface_driver.minimize` with
    ``max(surface.metadata["refinements"], 2)`` refinements (at least three levels). With
    ``accuracy`` (relative, or a mapping name -> absolute tolerance), the finest equilibrium is
    refined 1->4 and solved again (Newton from the previous pressures; a level that fails is
    rescued as :func:`~lisfem.solver.surface_driver.minimize` rescues one, by
    :func:`~lisfem.solver.surface_driver.rescue_refined_level`) until every reported
    quantity's estimated error meets it, the next level would have more than ``max_edges``
    mesh edges, ``max_seconds`` have passed, or a level fails (the finest good one is kept).

    Parameters
    ----------
    surface : Surface
        The problem and its coarsest mesh.
    accuracy : float or mapping, optional
        The target (None: the first pass only).
    max_edges : int, optional
        Cap on the mesh's edges (a closed surface has ``3 F / 2``).
    max_seconds : float, optional
        Cap on the wall time.
    levels : int, default 3
        Levels of the plain Richardson records in ``estimates``.
    order : float or None, default 2.0
        The formal order in ``h`` (2 for flat facets).
    solver : SolverOptions, optional
        The options of every Newton solve.
    pressures : mapping, optional
        Starting pressures of the first level.
    measure : callable, optional
        ``solution -> measures`` (the problem kind's, e.g. a sessile drop's apex height and
        wetted radius, :mod:`lisfem.exact.surface_measure`); every float field it returns is
        estimated beside the energy and pressures (the accuracy target applies to the energy
        and pressures only, unless a mapping names a measure).

    Returns
    -------
    dict
        The fields of :class:`lisfem.accuracy.loop.ErrorEstimate` (which
        :func:`lisfem.solve_with_error` builds from them: this module stays below the loop
        that dispatches to it), as for the other models, but ``edges`` is empty (there are no chains: the levels'
        ``h`` halves from one to the next) and ``history`` has one record per level with
        ``facets``, ``edges`` (mesh edges), ``nit``, ``seconds`` and ``errors``.
    """
    from lisfem.solver import surface_driver
    from lisfem.solver.options import SolverOptions

    opts = solver if solver is not None else SolverOptions()
    t0 = time.perf_counter()
    k0 = max(int(surface.metadata.get("refinements", 0)), MIN_REFINEMENTS)
    first = surface_driver.minimize(surface, options=opts, refinements=k0, pressures=pressures)
    good = [s for s in first.level_solutions if s.success] if first.success else []
    sols = list(good)
    lm = [measured_values(s, measure) for s in good]
    ed = [2 ** k for k in range(len(good))]
    resid = [float(s.residual) for s in good]
    tol = float(opts.tol)

    def noise():
        return noise_floor(tol, resid[-4:])

    history = [dict(facets=s.scene.n_facets, edges=s.scene.n_edges, nit=int(s.nit),
                    seconds=float(s.levels[0]["seconds"]), errors={}) for s in good]
    for k in range(1, len(lm)):
        history[k]["errors"] = surface_best_levels(lm[:k + 1], ed[:k + 1], order=order,
                                           noise=noise_floor(tol, resid[max(0, k - 3):k + 1]))[1]
    targets, missed, met, reason = {}, {}, True, None
    quiet = opts.replace(check_stability=False)
    while first.success and accuracy is not None:
        best, err, _ = surface_best_levels(lm, ed, order=order, noise=noise())
        targets = absolute_tolerances(accuracy, surface_reported_names(best), best)
        missed = missed_targets(targets, err)
        if not missed:
            met, reason = True, None
            break
        met = False
        last = sols[-1].scene
        nxt = 2 * last.n_edges + 3 * last.n_facets         # edges after a 1->4 refinement
        if max_edges is not None and nxt > max_edges:
            reason = (f"the next level would have {nxt} edges, more than "
                      f"max_edges={max_edges}")
            break
        if max_seconds is not None and time.perf_counter() - t0 >= max_seconds:
            reason = f"max_seconds={max_seconds:g} reached ({time.perf_counter() - t0:.1f} s spent)"
            break
        if noise() >= min(t / abs(best[n]) if best[n] else math.inf
                          for n, (_, t) in missed.items()):
            reason = (f"the solver's noise floor ({noise():.1e} relative) is at the tolerance "
                      f"of {', '.join(missed)}")
            break
        t1 = time.perf_counter()
        new = surface_driver.rescue_refined_level(surface_driver.refine_level(last),
                                                  pressures=dict(sols[-1].pressures),
                                                  options=quiet)
        if not new.success:
            reason = (f"the level with {nxt} edges {LEVEL_FAILED} ({new.message}"
                      f"{_rescue_note(new)}); the previous level is reported")
            break
        sols.append(new)
        lm.append(measured_values(new, measure))
        ed.append(2 * ed[-1])
        resid.append(float(new.residual))
        history.append(dict(facets=new.scene.n_facets, edges=new.scene.n_edges,
                            nit=int(new.nit), seconds=time.perf_counter() - t1,
                            errors=surface_best_levels(lm, ed, order=order, noise=noise())[1]))
    sol = first
    if len(sols) > len(good):
        extra = sols[len(good):]
        sol = replace(extra[-1], levels=tuple(first.levels) + tuple(s.levels[0] for s in extra),
                      history=tuple(first.history) + tuple(h for s in extra for h in s.history),
                      level_solutions=tuple(first.level_solutions) + tuple(extra),
                      nit=int(first.nit) + sum(int(s.nit) for s in extra))
        if opts.check_stability:      # the true-minimum check on the finest level
            again = surface_driver.newton(sol.scene, pressures=dict(sol.pressures),
                                          options=opts)
            sol = replace(sol, min_reduced_eigenvalue=again.min_reduced_eigenvalue,
                          warnings=again.warnings)
    if first.success and len(lm) >= 2:
        best, err, asym = surface_best_levels(lm, ed, order=order, noise=noise())
        est = estimate_levels(lm, ed, levels=max(levels, 2), order=order, noise=noise())
    else:
        best, err, asym, est = {}, {}, {}, {}
    if accuracy is not None and not first.success:
        met, reason = False, "the solve failed"
    k = max(levels, 2)
    return dict(
        solution=sol, measures=MappingProxyType(dict(lm[-1]) if lm else {}),
        estimates=MappingProxyType(est), level_measures=tuple(lm[-k:]), edges=(),
        seconds=time.perf_counter() - t0, best_values=MappingProxyType(best),
        best_errors=MappingProxyType(err), asymptotic=MappingProxyType(asym),
        targets=MappingProxyType(targets), target_met=bool(met), reason=reason,
        missed=MappingProxyType(missed), history=tuple(history), accuracy=accuracy)


__all__ = ["solve_surface_with_error", "surface_reported_names", "stopped_at_a_failed_level"]
