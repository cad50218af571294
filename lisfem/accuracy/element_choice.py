"""Which element meets an accuracy target at the least cost, and the solve with it.

With an accuracy target and no element asked for, :func:`solve_with_element` tries every
element of the scene's model on a short pilot (three coarse-to-fine levels, a few edges per
curve: :data:`PILOT_EDGES`), measures on it each reported quantity's convergence order and error
constant, predicts the edges per curve each element needs for the target (``N (e / tol)^(1/p)``
from the pilot's finest error estimate ``e`` at ``N`` edges, order ``p``) and what that costs
(:func:`predicted_cost`: a fixed model of one Newton iteration's cost per level, an overhead
plus a cost per edge for each element, summed over the final solve's levels), and solves with
the cheapest. The cost is predicted from counts and the model's constants, never from timings,
so the choice (and every number after it) is the same on a fast or a slow, an idle or a loaded
machine, and with or without compiled kernels in the cache (a choice by measured seconds once
flipped the bundled triple junction between elements from one run to the next). A quantity whose pilot differences are already at the
solver's noise is resolved (the element is exact for it: circular-arc edges on a 2D droplet
without gravity). The final solve
(:func:`lisfem.accuracy.solve_with_error`) is given the *measured* order (the median over the
quantities: 2 for straight edges, 4 for axisymmetric arcs and for 2D arcs with gravity), so its
Richardson estimates neither assume 2 where the error falls as h^4 nor report 1e-8 where the
error is 1e-13; the choice, the trials and why are kept in the estimate's ``element_choice``
(:class:`ElementChoice`), and ``lisfem run``/``lis`` print it.

With an element given (``element="linear"`` or ``"arc"``) the scene is converted to it
(:func:`lisfem.mesh.with_element`, same edges per curve) and solved with that element's
measured order when an accuracy target is given (the pilot then runs for that element only).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from lisfem.model.elements import element_for, element_names, element_of
from lisfem.model.scene import Scene
from lisfem.solver.status import SolveError

log = logging.getLogger(__name__)

#: the pilot's finest level, in edges on the largest refinable curve, per element order
#: (straight edges: 8, 16, 32; arcs: 2, 4, 8): about the same cost for either element
PILOT_EDGES = {2.0: 32, 4.0: 8}
#: first-pass coarse level of the final solve, per element order (its first estimate then has
#: levels coarse, 2 coarse, 4 coarse, 8 coarse)
COARSE_EDGES = {2.0: 8, 4.0: 2}
#: the largest relative probe scatter taken as round-off (:func:`_cover_round_off`); the
#: largest measured is 1e-7 (a ridge 1e-4 of the droplet's height)
ROUND_OFF_CAP = 1e-6


#: the cost model of one Newton iteration, (model, element) -> (overhead, per edge), in ms of
#: this project's reference machine (warm, one process; benchmarks/bench_curved.py's kind of
#: scene, a sessile drop at 64-1024 edges; docs/curved-elements.md). Only the ratios matter: the
#: element with the lowest predicted cost is chosen. A model or element not listed costs as
#: straight edges.
ITERATION_COST = {("string", "linear"): (10.0, 0.017), ("string", "arc"): (16.0, 0.13),
                  ("axisymmetric", "linear"): (13.0, 0.015),
                  ("axisymmetric", "arc"): (18.0, 0.29)}
#: Newton iterations per level assumed by the cost model (the same for every element)
ITERATIONS_PER_LEVEL = 3


def predicted_cost(model: str, element: str, edges_finest: float, levels: int) -> float:
    """The cost model's prediction (ms of the reference machine) of a coarse-to-fine solve with
    ``levels`` levels ending at ``edges_finest`` edges in all (each level half the next)."""
    overhead, per_edge = ITERATION_COST.get((model, element),
                                            ITERATION_COST.get((model, "linear"), (10.0, 0.017)))
    edges = sum(edges_finest / 2 ** k for k in range(max(1, levels)))
    return ITERATIONS_PER_LEVEL * (max(1, levels) * overhead + per_edge * edges)


@dataclass(frozen=True)
class ElementTrial:
    """One element's pilot.

    element          its name
    edges            edges per curve (largest refinable chain) at the pilot's levels
    seconds          the pilot's wall time
    orders           quantity -> observed order on the pilot's last three levels (nan: not
                     measurable, e.g. at round-off)
    order            the order used for the final solve: the median of the finite observed
                     orders, or the element's formal one when none is finite
    resolved         the quantities already at the solver's noise on the pilot
    predicted_edges  edges per curve predicted to meet the target
    predicted_cost   the cost model's prediction for the final solve (:func:`predicted_cost`):
                     what the elements are compared by
    failed           why the pilot failed (None: it converged)
    """

    element: str
    edges: tuple = ()
    seconds: float = 0.0
    orders: Mapping = None
    order: float = math.nan
    resolved: tuple = ()
    predicted_edges: int = 0
    predicted_cost: float = math.inf
    failed: str | None = None

    def line(self) -> str:
        if self.failed:
            return f"{self.element}: pilot failed ({self.failed})"
        exact = f", exact for {len(self.resolved)} of the quantities" if self.resolved else ""
        return (f"{self.element}: measured order {self.order:.2f} on {self.edges[0]}-"
                f"{self.edges[-1]} edges per curve{exact}; needs about "
                f"{self.predicted_edges} edges per curve, predicted cost {self.predicted_cost:.3g}")


@dataclass(frozen=True)
class ElementChoice:
    """The element a solve used and why (``ErrorEstimate.element_choice``).

    element   the element's name
    order     the convergence order given to the error estimates (measured)
    asked     True when the element was asked for, False when the accuracy target chose it
    trials    the pilots (:class:`ElementTrial`), one per element tried
    reason    one sentence: why this element
    """

    element: str
    order: float
    asked: bool
    trials: tuple = ()
    reason: str = ""

    def lines(self) -> list[str]:
        return [f"element: {self.element} ({self.reason})"] + \
            [f"  pilot {t.line()}" for t in self.trials]

    def asdict(self) -> dict:
        return dict(element=self.element, order=self.order, asked=self.asked,
                    reason=self.reason,
                    trials=[dict(element=t.element, edges=list(t.edges), seconds=t.seconds,
                                 order=t.order, orders=dict(t.orders or {}),
                                 resolved=list(t.resolved), predicted_edges=t.predicted_edges,
                                 predicted_cost=t.predicted_cost, failed=t.failed)
                            for t in self.trials])


def _option_names():
    from lisfem.solver.options import SolverOptions
    return SolverOptions.names()


def _options(kw):
    """The solver options of the keywords ``kw``: ``solver=`` (or a SolverOptions as
    ``options=``, the older form) and any solver option keywords."""
    from lisfem.accuracy.options import split_options
    from lisfem.solver.options import SolverOptions
    opts = kw.get("options")
    return split_options(opts if isinstance(opts, SolverOptions) else None, kw.get("solver"),
                         {k: kw[k] for k in _option_names() if k in kw})[1]


def _record(kw):
    """The :class:`lisfem.accuracy.options.AccuracyOptions` given as ``options=``, or None."""
    from lisfem.accuracy.options import AccuracyOptions
    opts = kw.get("options")
    return opts if isinstance(opts, AccuracyOptions) else None


def _asked(kw, name) -> bool:
    """Did the caller ask for the accuracy option ``name``: a keyword, or a field of the
    ``options=`` record that differs from the default?"""
    from lisfem.accuracy.options import AccuracyOptions
    rec = _record(kw)
    return name in kw or (rec is not None and getattr(rec, name) != getattr(AccuracyOptions(),
                                                                            name))


def _value(kw, name):
    """The accuracy option ``name`` the final solve uses (keyword, else record, else default)."""
    from lisfem.accuracy.options import AccuracyOptions
    return kw[name] if name in kw else getattr(_record(kw) or AccuracyOptions(), name)


def _pilot_counts(scene: Scene, top: int) -> list[int]:
    """Edges per chain for a pilot whose largest refinable chain has ``top`` edges."""
    from lisfem.mesh.resampling import chain_edge_counts, refinable_chains
    return [top if g else c for c, g in zip(chain_edge_counts(scene), refinable_chains(scene))]


def _order_of(el) -> float:
    return float(el.order)


def trial(scene: Scene, element: str, accuracy, *, measure="auto", pressures=None,
          **solver_kw) -> tuple:
    """The pilot of one element: ``(ElementTrial, scene with that element)``; three levels
    ending at :data:`PILOT_EDGES` edges on the largest curve."""
    from lisfem.accuracy.loop import absolute_tolerances, reported_names, solve_with_error
    from lisfem.accuracy.noise import NOISE_PER_RESIDUAL
    from lisfem.mesh.resampling import with_element

    t0 = time.perf_counter()
    try:
        start = with_element(scene, element)
        el = element_of(start)
        p_formal = _order_of(el)
        top = PILOT_EDGES.get(p_formal, 32)
        for _ in range(3):     # a coarse level that fails is retried finer: then pilot finer
            counts = _pilot_counts(start, top)
            est = solve_with_error(start, counts=counts, coarse=max(1, top // 4), levels=3,
                                   order=p_formal, measure=measure, pressures=pressures,
                                   check_stability=False, **solver_kw)
            if not est.success or len(est.level_measures) >= 3:
                break
            top *= 2
    except (ValueError, RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return ElementTrial(element, seconds=time.perf_counter() - t0, failed=str(exc)), None
    secs = time.perf_counter() - t0
    if not est.success or len(est.level_measures) < 3:
        why = est.solution.message if not est.success else "fewer than three levels"
        return ElementTrial(element, seconds=secs, failed=why), None
    lm, ed = est.level_measures, est.edges
    tol = float(_options(solver_kw).tol)
    resid = [float(s.residual) for s in est.levels_result.level_solutions[-3:]]
    noise = max(tol, NOISE_PER_RESIDUAL * max(resid, default=0.0))
    names = reported_names(est.solution.scene, lm[-1])
    targets = absolute_tolerances(accuracy, names, lm[-1])
    orders, resolved, need = {}, [], []
    for n, t in targets.items():
        v = [float(m[n]) for m in lm]
        d1, d2 = v[1] - v[0], v[2] - v[1]
        floor = 10 * noise * max(abs(x) for x in v)
        if abs(d1) <= floor and abs(d2) <= floor:
            orders[n] = math.nan
            resolved.append(n)
            need.append(ed[-1])
            continue
        p = math.log(abs(d1 / d2)) / math.log(ed[-1] / ed[-2]) if d2 and d1 * d2 > 0 \
            else math.nan
        orders[n] = p
        if abs(d2) <= floor:       # reached the noise on the finest level
            resolved.append(n)
            need.append(ed[-1])
            continue
        q = p if math.isfinite(p) and p > 0.5 else min(p_formal, 1.0)
        err = abs(d2) / ((ed[-1] / ed[-2]) ** q - 1)
        if t > 0:          # (a zero tolerance, of a zero value, says nothing of the cost)
            need.append(ed[-1] * max(1.0, (err / t) ** (1.0 / q)))
    finite = [p for p in orders.values() if math.isfinite(p) and p > 0.5]
    order = float(np.median(finite)) if finite else p_formal
    n_need = max(need) if need else ed[-1]
    scale = max(1.0, n_need / ed[-1]) if math.isfinite(n_need) else math.inf
    coarse = COARSE_EDGES.get(p_formal, 8)
    levels = 1 + max(0, math.ceil(math.log2(max(1.0, ed[-1] * scale / coarse)))) \
        if math.isfinite(scale) else 1
    pred_cost = predicted_cost(scene.model, element,
                               len(est.solution.scene.edges) * scale, levels)
    n_pred = int(2 ** math.ceil(math.log2(max(n_need, 1)))) if math.isfinite(n_need) else 0
    return ElementTrial(element, edges=tuple(int(e) for e in ed), seconds=secs,
                        orders=dict(orders), order=order, resolved=tuple(resolved),
                        predicted_edges=n_pred,
                        predicted_cost=pred_cost), start


def choose_element(scene: Scene, accuracy, *, elements=None, **kw) -> tuple:
    """``(ElementChoice, scene with that element)`` for the accuracy target ``accuracy``
    (relative, or a mapping name -> absolute tolerance): the pilot of every element of the
    scene's model (or of ``elements``), the cheapest predicted one chosen. Raises
    :class:`lisfem.SolveError` (naming every pilot's failure) when no pilot converged."""
    names = list(elements) if elements is not None else element_names(scene.model)
    on_curve = elements is None and bool((scene.edge_boundary >= 0).any())
    if on_curve:     # curved edges do not follow a BOUNDARY curve (lisfem.mesh.resampling.rebuild)
        names = [n for n in names if not element_for(scene.model, n).n_dofs]
    trials, scenes = [], {}
    for name in names:
        t, s = trial(scene, name, accuracy, **kw)
        trials.append(t)
        scenes[name] = s
        log.info("element pilot %s", t.line())
    ok = [t for t in trials if not t.failed]
    if not ok:
        # a solve that did not converge (exit 3 on the command line), not an internal error
        raise SolveError("no element's pilot converged: "
                         + "; ".join(t.line() for t in trials))
    best = min(ok, key=lambda t: t.predicted_cost)      # ties: the first of the model's
    others = [t for t in ok if t is not best]
    if on_curve and len(names) == 1:
        reason = ("edges on a BOUNDARY curve: straight edges only (curved ones would not "
                  "follow the curve); order measured on its pilot")
    elif len(names) == 1:
        reason = "asked for; order measured on its pilot"
    elif others:
        reason = (f"chosen by the accuracy target: predicted cost {best.predicted_cost:.3g} "
                  f"against " + ", ".join(f"{t.element} {t.predicted_cost:.3g}"
                                          for t in others))
    else:
        reason = "the only element whose pilot converged"
    choice = ElementChoice(best.element, best.order, asked=len(names) == 1 and not on_curve,
                           trials=tuple(trials),
                           reason=reason)
    return choice, scenes[best.element]


def solve_with_element(scene: Scene, *, accuracy=None, element: str | None = None,
                       **kw):
    """:func:`lisfem.accuracy.solve_with_error` with the element chosen (module docstring).

    ``element=None`` with ``accuracy``: the cheapest element for the target (its measured
    order for the estimates); ``element=None`` without ``accuracy``: the scene's own element
    and the formal order, as before. ``element`` given: the scene converted to it (same edges
    per curve), and with ``accuracy`` its measured order. The estimate's ``element_choice``
    says which and why. Other keywords go to ``solve_with_error``: an
    :class:`~lisfem.accuracy.options.AccuracyOptions` as ``options=`` gives the target when
    ``accuracy`` is not given, and its ``coarse`` and ``order``, where they differ from the
    defaults, win over the element's (as those keywords do); ``solver=`` reaches the pilots
    too."""
    from lisfem.accuracy.loop import solve_with_error
    from lisfem.mesh.resampling import chain_edge_counts, with_element

    if accuracy is None and _record(kw) is not None:     # the target given in the record
        accuracy = _record(kw).accuracy
    if accuracy is None:
        if element is None:           # the scene's own element, as before: nothing to report
            return solve_with_error(scene, **kw)
        scene = with_element(scene, element, chain_edge_counts(scene))
        el = element_of(scene)
        if not _asked(kw, "order"):
            kw["order"] = _order_of(el)
        if kw.get("start") is not None:
            kw["start"] = with_element(kw["start"], el.name, chain_edge_counts(scene))
        est = solve_with_error(scene, **kw)
        choice = ElementChoice(el.name, float(_value(kw, "order")), asked=True,
                               reason="asked for")
        return replace(est, element_choice=choice)
    # the pilots take the solver's options, never the final solve's accuracy record
    pilot_kw = {k: kw[k] for k in ("measure", "pressures", "options", "solver",
                                   *_option_names())
                if k in kw and k != "check_stability" and not (k == "options" and _record(kw))}
    choice, start = choose_element(scene, accuracy,
                                   elements=None if element is None else [element], **pilot_kw)
    el = element_of(start)
    kw = dict(kw)
    kw.pop("counts", None)
    if kw.get("start") is not None:   # the parameter continuation's start, of the same element
        kw["start"] = with_element(kw["start"], el.name, chain_edge_counts(start))
    if not _asked(kw, "coarse"):
        kw["coarse"] = COARSE_EDGES.get(_order_of(el), 8)
    est = solve_with_error(start, accuracy=accuracy, order=choice.order, **kw)
    if element is None:
        log.info("element %s: %s", choice.element, choice.reason)
    chosen = next(t for t in choice.trials if t.element == choice.element)
    if chosen.resolved and est.success:
        est = _cover_round_off(est, chosen.resolved, kw)
    return replace(est, element_choice=choice)


def _cover_round_off(est, resolved, kw):
    """The estimate with the errors of the quantities the element resolves exactly raised to
    their measured round-off noise (:func:`lisfem.accuracy.roundoff_noise`: the scatter over
    a few full Newton steps from the finest equilibrium, times 10).

    Why: an exact element's levels differ by noise only, and every level starts from the
    previous one, so the differences can miss the common offset the solver's tolerance leaves
    (measured: 2.3e-7 in a tiny ridge's pressure, 8.5e-9 relative, against differences of
    4e-9); the probe steps past that tolerance and sees it. The target is then re-checked.
    A probe scatter above :data:`ROUND_OFF_CAP` is not round-off (full Newton steps wander
    along a true zero mode, e.g. a free closed curve's translation) and is ignored."""
    from lisfem.accuracy.loop import default_measure
    from lisfem.accuracy.options import missed_targets
    from lisfem.accuracy.noise import roundoff_noise
    measure = kw.get("measure", "auto")
    if measure == "auto":
        measure = default_measure(est.solution.scene)
    noise = roundoff_noise(est.solution, measure, options=_options(kw))
    err = dict(est.best_errors)
    for n in resolved:
        if n in err and noise.get(n, math.inf) <= ROUND_OFF_CAP:
            err[n] = max(err[n], noise[n] * abs(est.best_values[n]))
    missed = missed_targets(est.targets, err)
    out = replace(est, best_errors=err, missed=missed)
    if missed and est.target_met:
        out = replace(out, target_met=False, reason=(
            f"the round-off noise of {', '.join(missed)} (measured by Newton steps from the "
            f"finest equilibrium, which an exact element cannot refine away) is above the "
            f"tolerance"))
    return out
