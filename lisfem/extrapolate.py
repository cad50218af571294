"""Error estimates from the coarse-to-fine levels: Richardson extrapolation.

Each level of a coarse-to-fine solve is a converged equilibrium at ``N/4``, ``N/2``, ``N`` edges
per interface, and the solver is second order (docs/validation.md: theta_app, the pressures and the
energy improve 4.00x per doubling in 2D). From the last three levels :func:`richardson` returns the
observed order, the extrapolated value and an error estimate of the finest value:

    p   = log(|d_1| / |d_2|) / log(r)          d_1 = v_{N/2} - v_{N/4},  d_2 = v_N - v_{N/2}
    v*  = v_N + d_2 / (r^p - 1)
    err = F_s |d_2| / (r^p - 1)                F_s = 1.25 in the asymptotic range, 3 outside

(Roache's grid convergence index). With ``order=2`` the formal order is used for ``v*`` and the
observed one only decides whether the levels are in the asymptotic range (observed within 25%
of formal); outside it the estimate takes the smaller of the two orders and ``F_s = 3``. The
error of ``v*`` itself is estimated from the two last extrapolants. Estimates never go below a
round-off floor.

:func:`solve_levels` is :func:`lisfem.minimize` with every level kept (the minimiser keeps them,
and retries from a finer coarse level if a level fails); :func:`solve_with_error` measures every
level and extrapolates each measured quantity, the energy and the pressures.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numpy as np

from lisfem import kinds
from lisfem.mesh import chain_edge_counts
from lisfem.scene import Scene

log = logging.getLogger(__name__)

_DEFAULT_COARSE = 8


@dataclass(frozen=True)
class Richardson:
    """Result of :func:`richardson`.

    value               the finest value (unextrapolated)
    extrapolated        the Richardson-extrapolated value
    error               estimate of ``|value - exact|``
    extrapolated_error  estimate of ``|extrapolated - exact|`` (nan from two values only)
    order               observed order (nan when it cannot be computed)
    order_used          the order used for the extrapolation
    asymptotic          whether the observed order agrees with the formal one (within 25%)
    """

    value: float
    extrapolated: float
    error: float
    extrapolated_error: float
    order: float
    order_used: float
    asymptotic: bool


def _observed_order(d1: float, d2: float, r1: float, r2: float) -> float:
    """Order p with d1/d2 = r2^p (r1^p - 1)/(r2^p - 1) (Roache's fixed point; r1 = r2 closed)."""
    if d1 == 0 or d2 == 0 or d1 * d2 < 0:
        return math.nan
    q = abs(d1 / d2)
    if q <= 1:
        return math.nan
    if abs(r1 - r2) < 1e-12 * r2:
        return math.log(q) / math.log(r2)
    p = math.log(q) / math.log(r2)
    for _ in range(100):
        p_new = abs(math.log(q) + math.log((r2 ** p - 1) / (r1 ** p - 1))) / math.log(r1)
        if abs(p_new - p) < 1e-12:
            break
        p = p_new
    return p


def richardson(values: Sequence[float], ratios: float | Sequence[float] = 2,
               order: float | None = None, *, safety: float = 1.25,
               floor: float | None = None) -> Richardson:
    """Richardson extrapolation of ``values`` (coarse to fine; the last two or three are used).

    ``ratios``: refinement ratio between consecutive values (a number, or one per step).
    ``order``: the formal order of convergence (2 for lisfem's 2D solver); ``None`` uses the
    observed order, which needs three values. ``floor``: the smallest error reported (default
    ``1e-13 * max|values|``, about round-off of a converged solve).
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if len(v) < 2:
        raise ValueError("Richardson extrapolation needs at least two values")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"non-finite value among {v.tolist()}")
    r = np.broadcast_to(np.asarray(ratios, dtype=np.float64), (len(v) - 1,))
    if np.any(r <= 1):
        raise ValueError(f"refinement ratios must exceed 1, got {r.tolist()}")
    if order is not None and not order > 0:
        raise ValueError(f"order must be positive, got {order!r}")
    if floor is None:
        floor = 1e-13 * float(np.max(np.abs(v)) or 1.0)
    d2 = float(v[-1] - v[-2])
    r2 = float(r[-1])
    p_obs = math.nan
    if len(v) >= 3:
        d1 = float(v[-2] - v[-3])
        p_obs = _observed_order(d1, d2, float(r[-2]), r2)
    if order is None:
        if not math.isfinite(p_obs):
            if len(v) < 3:
                raise ValueError("the observed order needs three values; pass order=")
            # differences change sign or grow: no convergence seen; be conservative
            p_used, asymptotic = 1.0, False
        else:
            p_used, asymptotic = p_obs, True
        p_err = p_used
    else:
        p_used = float(order)
        asymptotic = math.isfinite(p_obs) and abs(p_obs - p_used) <= 0.25 * p_used
        if len(v) < 3 and abs(d2) <= floor:
            asymptotic = True
        p_err = p_used if asymptotic else max(0.5, min(p_used, p_obs if math.isfinite(p_obs) else 1.0))
    fs = safety if asymptotic else 3.0
    if len(v) >= 3 and order is not None and not math.isfinite(p_obs) \
            and abs(d2) <= floor and abs(float(v[-2] - v[-3])) <= 10 * floor:
        fs = safety   # at round-off: the differences are noise
    extrap = float(v[-1] + d2 / (r2 ** p_used - 1))
    err = max(fs * abs(d2) / (r2 ** p_err - 1), floor)
    if len(v) >= 3:
        prev = float(v[-2] + (v[-2] - v[-3]) / (float(r[-2]) ** p_used - 1))
        e_ex = max(fs * abs(extrap - prev) / (r2 ** p_used - 1), floor)
        e_ex = min(e_ex, err) if asymptotic else max(e_ex, abs(extrap - v[-1]))
    else:
        e_ex = math.nan
    return Richardson(value=float(v[-1]), extrapolated=extrap, error=float(err),
                      extrapolated_error=float(e_ex), order=float(p_obs),
                      order_used=float(p_used), asymptotic=bool(asymptotic))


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
    from lisfem.solver import SolverOptions, minimize

    opts = SolverOptions.resolve(options, **option_keywords)
    t0 = time.perf_counter()
    sol = minimize(scene, options=opts, coarse=coarse, retry=retry, counts=counts,
                   pressures=pressures, start=start)
    return LevelsResult(solution=sol, level_solutions=sol.level_solutions,
                        coarse=sol.attempts[-1]["coarse"], attempts=sol.attempts,
                        seconds=time.perf_counter() - t0)


# --- measured quantities with error estimates -------------------------------------------------

def _measure_dict(sol, measure) -> dict:
    out = {}
    if measure is not None:
        m = measure(sol)
        items = m.asdict() if hasattr(m, "asdict") else dict(m)
        out.update({k: float(v) for k, v in items.items()
                    if isinstance(v, (int, float, np.floating)) and not isinstance(v, bool)})
    out["energy"] = float(sol.energy)
    for name, p in sol.pressures.items():
        out[f"pressure_{name}"] = float(p)
    return out


def _default_measure(scene):
    """The measure hook of the scene's problem kind (:mod:`lisfem.kinds`), or None."""
    kind = kinds.kind_of(scene)
    return None if kind is None else kind.measure


#: the largest number of edges per interface :func:`solve_with_error` refines to for an
#: accuracy target (a cap; the result says when it stopped there)
DEFAULT_MAX_EDGES = 8192

#: with an accuracy target, the first coarse-to-fine pass ends at no fewer than
#: ``coarse * 2**START_DOUBLINGS`` edges on the largest chain (8, 16, 32, 64 by default), so the
#: first estimate already has four levels
START_DOUBLINGS = 3


#: the solver's noise, relative: ``max(tol, NOISE_PER_RESIDUAL * the largest final scaled KKT
#: residual of the levels used)``; every error estimate is at least ``noise * |value|``, unless
#: :func:`roundoff_noise` measured a smaller noise for that quantity on the finest level (done
#: only where this floor keeps a quantity from its accuracy target).
#: Measured: 3D pressure ratios scatter by 1e-11 relative between levels at ``tol=1e-10``; on
#: 2048-4096 edges the residual's round-off floor reaches 1e-10-1e-9 and 2D ridge pressures
#: scatter by up to 5 times the residual.
NOISE_PER_RESIDUAL = 10.0


def _noise(tol, residuals) -> float:
    return max(float(tol), NOISE_PER_RESIDUAL * max(residuals, default=0.0))


#: full Newton steps taken from the finest equilibrium to measure each quantity's own
#: round-off noise (:func:`roundoff_noise`), and the factor on the scatter they show
PROBE_STEPS = 3
PROBE_SAFETY = 10.0
_EPS = float(np.finfo(float).eps)


def roundoff_noise(sol, measure=None, options=None, **option_keywords) -> dict:
    """Each measured quantity's round-off noise at the converged ``sol``, relative: ``name ->
    PROBE_SAFETY * max_k |Q_k - Q| / |Q|`` (at least ``8 eps``), ``Q_k`` measured at the states
    that :data:`PROBE_STEPS` more full Newton steps reach from ``sol``
    (:func:`lisfem.solver.iteration.roundoff_probe`); empty if the probe could not step.

    Why: the residual floor (:data:`NOISE_PER_RESIDUAL` times the scaled KKT residual) is one
    number for every quantity, set by the worst component of the residual; beside a ridge
    1e-8 of the droplet's area that is the ridge's round-off, 1e2-1e4 times the noise it
    leaves in the angle or the pressures. A Newton step from a converged state solves the
    KKT system with that round-off as its right-hand side, so the scatter of a quantity over
    a few steps samples the noise in that very quantity (measured on the 2D LIS sets of
    ``docs/accuracy.md``: 3 steps, estimates never below the true error with the factor 10).
    """
    from lisfem.solver import SolverOptions, newton
    opts = SolverOptions.resolve(options, **option_keywords).replace(check_stability=False)
    probe = newton(sol.scene, pressures=dict(sol.pressures), options=opts, probe=PROBE_STEPS)
    if not probe.success or not probe.probes:
        return {}
    q0 = _measure_dict(sol, measure)
    qs = [_measure_dict(replace(sol, x=p["x"], scene=sol.scene.with_state(p["x"]),
                                energy=p["energy"], pressures=p["pressures"]), measure)
          for p in probe.probes]
    out = {}
    for name, v in q0.items():
        vals = [q.get(name) for q in qs]
        if not math.isfinite(v) or any(x is None or not math.isfinite(x) for x in vals):
            continue
        spread = max(abs(x - v) for x in vals)
        out[name] = max(PROBE_SAFETY * spread / max(abs(v), 1e-300), 8 * _EPS)
    return out


def _relative_noise(noise, name):
    """The relative noise of ``name``: ``noise`` itself, or its entry where it is a mapping."""
    if isinstance(noise, Mapping):
        return noise[name]
    return noise


def best_estimate(values: Sequence[float], ratios: float | Sequence[float] = 2,
                  order: float | None = 2.0, *, noise: float = 1e-10) -> tuple:
    """``(best, error, asymptotic)`` of one quantity from its values coarse to fine.

    ``noise``: the relative size of the solver's noise; no error estimate is smaller than
    ``noise * max|values|``.

    The last three values decide (:func:`richardson`): unless their observed order agrees with
    the formal one (within 25%), ``best`` is the finest value and ``error`` its estimate
    ``3 |d| / (r^p - 1)`` (``d`` the last difference, ``p`` the smaller of the observed and the
    formal order, at least 1/2; so at least ``|d|``). Where it agrees, ``best`` is the
    Richardson extrapolant ``E_N = v_N + (v_N - v_{N/2}) / (r^2 - 1)`` and ``error`` is
    estimated from the last extrapolants: with four values, ``E_{N/4}, E_{N/2}, E_N`` give the
    order ``q`` at which the extrapolants converge, and ``error = 1.25 |E_N - E_{N/2}| /
    (r^min(q, 2) - 1)``; extrapolants that do not converge (changing direction, or ``q < 1``)
    mean the extrapolation is not trusted and the finest value is reported instead. With three
    values only, ``q = 2`` is assumed. The error of the extrapolant is never more than the
    finest value's.
    """
    v = [float(x) for x in values]
    r = [float(x) for x in np.broadcast_to(np.asarray(ratios, dtype=float),
                                           (max(len(v) - 1, 0),))]
    if len(v) < 2:
        raise ValueError("an error estimate needs at least two levels")
    floor = max(noise * max(abs(x) for x in v), 1e-300)
    last = richardson(v[-3:], r[-2:], order, floor=floor)
    if not last.asymptotic or len(v) < 3:
        return last.value, last.error, False
    p = last.order_used

    def extrap(k):      # the extrapolant from levels k - 1 and k
        return v[k] + (v[k] - v[k - 1]) / (r[k - 1] ** p - 1)

    n = len(v) - 1
    e_last, e_prev = extrap(n), extrap(n - 1)
    db = e_last - e_prev
    q = p
    if len(v) >= 4 and abs(db) > floor:
        da = e_prev - extrap(n - 2)
        if da * db <= 0 or abs(da) <= abs(db):
            return last.value, last.error, False
        q = math.log(abs(da) / abs(db)) / math.log(r[-1])
        if q < 1:
            return last.value, last.error, False
    err = max(1.25 * abs(db) / (r[-1] ** min(q, p) - 1), floor)
    return e_last, min(err, last.error), True


@dataclass(frozen=True)
class ErrorEstimate:
    """Result of :func:`solve_with_error`.

    solution     the finest Solution (as :func:`lisfem.minimize` returns; its ``levels`` cover
                 every level, each with ``edges``, ``nit``, ``residual`` and ``seconds``)
    measures     the measured quantities at the finest level (name -> value): every float field of
                 the measure (the problem kind's, see :mod:`lisfem.kinds`), ``energy``,
                 ``pressure_<body>``
    estimates    name -> :class:`Richardson` over the last three levels (empty when fewer than
                 two levels converged); ``estimates[name].error`` is the error of the *finest*
                 value
    level_measures   the same quantities at every level used, coarse to fine
    edges        edges per interface (largest chain) at those levels
    targets      name -> absolute tolerance asked (empty without an accuracy target)
    target_met   whether every targeted quantity met its tolerance (True without a target)
    reason       why the refinement stopped short of the target (None when it was met)
    missed       name -> ``(error, tolerance)`` of the quantities that missed it
    history      one record per level, coarse to fine: ``edges`` (per chain), ``nit``,
                 ``seconds``, ``errors`` (name -> the estimated error of ``best(name)`` with the
                 levels up to that one; empty for the first)
    accuracy     the target as asked (a number, a mapping, or None)

    :meth:`best` is the value to report: Richardson-extrapolated where the levels are in the
    asymptotic range, else the finest (:func:`best_estimate`); :meth:`error` its estimated
    absolute error.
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


def estimate_levels(level_measures: Sequence[Mapping], edges: Sequence[int], *, levels: int = 3,
                    order: float | None = 2.0, noise=None) -> dict:
    """Richardson estimates of every quantity present at all of the last ``levels`` levels
    (``noise``: no error below ``noise * max|values|``; a number, or a mapping name -> number;
    default: :func:`richardson`'s)."""
    lm = list(level_measures)[-levels:]
    ed = np.asarray(list(edges)[-levels:], dtype=float)
    if len(lm) < 2:
        return {}
    ratios = ed[1:] / ed[:-1]
    out = {}
    for name in lm[-1]:
        vals = [m.get(name) for m in lm]
        if any(x is None or not np.isfinite(x) for x in vals):
            continue
        floor = None if noise is None else max(_relative_noise(noise, name)
                                               * max(abs(x) for x in vals), 1e-300)
        out[name] = richardson(vals, ratios, order, floor=floor)
    return out


def best_levels(level_measures: Sequence[Mapping], edges: Sequence[int], *,
                order: float | None = 2.0, noise=1e-10) -> tuple:
    """``(best, error, asymptotic)`` dicts of every quantity present at the last four (or
    fewer) levels (:func:`best_estimate`; ``noise`` a number or a mapping name -> number)."""
    lm = list(level_measures)[-4:]
    ed = np.asarray(list(edges)[-4:], dtype=float)
    best, err, asym = {}, {}, {}
    if len(lm) < 2:
        return best, err, asym
    ratios = ed[1:] / ed[:-1]
    for name in lm[-1]:
        vals = [m.get(name) for m in lm]
        k = len(vals)
        while k > 0 and vals[k - 1] is not None and np.isfinite(vals[k - 1]):
            k -= 1
        vals, rr = vals[k:], ratios[k:]
        if len(vals) < 2:
            continue
        best[name], err[name], asym[name] = best_estimate(vals, rr, order,
                                                          noise=_relative_noise(noise, name))
    return best, err, asym


def reported_names(scene, measures: Mapping) -> tuple:
    """The quantities an accuracy target applies to: ``energy``, every ``pressure_<body>`` and
    the problem kind's ``estimated`` names (for LIS scenes theta_app, pressure_ratio, h, r)."""
    kind = kinds.kind_of(scene)
    extra = kind.estimated if kind is not None else ()
    names = ["energy", *(n for n in measures if n.startswith("pressure_")), *extra]
    return tuple(n for n in dict.fromkeys(names) if n in measures)


def _tolerances(accuracy, names, best) -> dict:
    if isinstance(accuracy, Mapping):
        out = {}
        for n, t in accuracy.items():
            if n not in best:
                raise ValueError(f"accuracy names {n!r}, which is not measured here; known: "
                                 f"{', '.join(sorted(best))}")
            out[n] = float(t)
        return out
    return {n: float(accuracy) * abs(best[n]) for n in names if n in best}


def _check_accuracy(accuracy):
    if accuracy is None:
        return
    vals = accuracy.values() if isinstance(accuracy, Mapping) else [accuracy]
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) \
                or not math.isfinite(v) or not v > 0:
            raise ValueError(f"accuracy must be a positive number (or a mapping name -> "
                             f"positive absolute tolerance), got {accuracy!r}")


def solve_with_error(scene: Scene, *, accuracy=None, max_edges: int | None = DEFAULT_MAX_EDGES,
                     max_seconds: float | None = None, coarse: int = _DEFAULT_COARSE,
                     levels: int = 3, order: float | None = 2.0,
                     measure: Callable | None | str = "auto", pressures: Mapping | None = None,
                     retry: bool = True, counts=None, start: Scene | None = None, options=None,
                     **option_keywords) -> ErrorEstimate:
    """Solve coarse to fine and return the measured quantities with error estimates.

    Without ``accuracy`` the scene is solved coarse to fine up to its own mesh (or ``counts``)
    exactly as :func:`lisfem.minimize` does, and every quantity gets its estimates from the
    levels. With ``accuracy=A`` the resolution keeps doubling until the estimated error of
    every reported quantity (:func:`reported_names`: the energy, each body's pressure and the
    problem kind's names, for LIS scenes theta_app, h, r and the pressure ratio) is at most
    ``A |best|``; ``accuracy={name: tol}`` asks absolute tolerances of the named quantities
    only. The first pass ends at no fewer than ``coarse * 2**3`` edges on the largest chain
    (the scene's counts doubled as needed); each further level refines the previous finest
    equilibrium (:func:`lisfem.mesh.refine`, every chain doubled) and re-solves it with
    :func:`lisfem.newton` from the previous pressures; no restart from coarse. It stops when the
    target is met, when the next level would exceed ``max_edges`` edges on a chain, when
    ``max_seconds`` have passed, or when a finer level fails to converge (the finest good
    level is kept). A missed target leaves ``success`` true (the solve itself converged);
    ``target_met``, ``missed``, ``missed_by`` and ``reason`` say by how much and why.

    ``best(name)``: the Richardson-extrapolated value where the levels are in the asymptotic
    range (observed order within 25% of the formal ``order``), else the finest value;
    ``error(name)``: its estimated absolute error (:func:`best_estimate`, measured against
    exact solutions in ``docs/accuracy.md``). ``estimates[name]`` keeps the plain Richardson
    record of the last ``levels`` levels (``.error`` bounds the finest value).

    ``measure``: a function of a Solution returning a record with ``asdict()`` or a mapping;
    ``"auto"`` uses the measure hook of the scene's problem kind (:mod:`lisfem.kinds`; e.g.
    :func:`lisfem.measure_lis` for LIS scenes) and nothing otherwise (the energy and pressures
    are always estimated). ``start``: the parameter continuation's start scene
    (:func:`lisfem.minimize`). ``options``: the :class:`lisfem.solver.SolverOptions` of every
    solve (keywords of its field names, ``tol``, ``vol_rtol``, ``max_iter``, ``spacing``,
    ``check_stability``, override it).
    """
    from lisfem.solver import SolverOptions
    opts = SolverOptions.resolve(options, **option_keywords)
    if levels < 2:
        raise ValueError("levels must be at least 2")
    _check_accuracy(accuracy)
    if measure == "auto":
        measure = _default_measure(scene)
    t0 = time.perf_counter()
    tol = float(opts.tol)
    if accuracy is not None:
        from lisfem.mesh import refinable_chains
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
    lm = [_measure_dict(s, measure) for s in good]
    resid = [float(s.residual) for s in good]

    # level index -> roundoff_noise there (measured only where the residual floor binds); the
    # floor of a quantity is then the smaller of the two (docs/accuracy.md: with it no estimate
    # fell below the true error over 72 random 2D sets, smallest ratio 1.3)
    probed: dict = {}

    def noise(k=None):     # the noise of the (last four) levels up to k
        k = len(resid) if k is None else k
        base = _noise(tol, resid[max(0, k - 4):k])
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
    targets: dict = {}
    met, reason, missed = True, None, {}
    quiet = opts.replace(check_stability=False)      # the further levels' Newton runs
    extra_levels = []
    while res.success and accuracy is not None:
        nz = noise()
        best, err, _ = best_levels(lm, ed, order=order, noise=nz)
        targets = _tolerances(accuracy, reported_names(sol.scene, lm[-1]), best)
        missed = {n: (err.get(n, math.inf), t) for n, t in targets.items()
                  if not err.get(n, math.inf) <= t}
        if not missed:
            met, reason = True, None
            break
        met = False

        def floor_of(n):   # the absolute error floor of n on the current levels
            return _relative_noise(nz, n) * max(abs(m[n]) for m in lm[-4:])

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
            continue
        if len(at_floor) == len(missed):
            if probed.get(len(lm) - 1):
                why = (f"each one's scatter over {PROBE_STEPS} more Newton steps from the "
                       f"finest equilibrium, times {PROBE_SAFETY:g}; the edges of a tiny ridge "
                       f"lose digits to the size of its coordinates")
            else:
                why = (f"{_noise(tol, resid[-4:]):.1e} relative: tol={tol:g}, or "
                       f"{NOISE_PER_RESIDUAL:g} times the final KKT residuals, whose round-off "
                       f"grows with the mesh")
            reason = (f"the round-off noise of {', '.join(at_floor)} is already at their "
                      f"tolerance ({why}), and it grows with the mesh")
            break
        from lisfem.mesh import refinable_chains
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
        from lisfem.mesh import refine
        from lisfem.solver import newton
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
        lm.append(_measure_dict(new, measure))
        ed.append(max(nxt))
        resid.append(float(new.residual))
        history.append(dict(edges=list(nxt), nit=int(new.nit), seconds=secs,
                            errors=best_levels(lm, ed, order=order, noise=noise())[1]))
    if extra_levels:
        sol = _merged_solution(res.solution, extra_levels)
    if accuracy is not None and check and sol.success:
        sol = _with_stability(sol, opts.spacing)
    if res.success and lm:
        best, err, asym = best_levels(lm, ed, order=order, noise=noise())
    else:
        best, err, asym = {}, {}, {}
    if accuracy is not None and not res.success:
        met, reason = False, "the solve failed"
    k = max(levels, 2)
    est = estimate_levels(lm, ed, levels=k, order=order, noise=noise()) if res.success else {}
    finest = lm[-1] if lm and res.success else {}
    return ErrorEstimate(
        solution=sol, measures=MappingProxyType(dict(finest)), estimates=MappingProxyType(est),
        level_measures=tuple(lm[-k:]), edges=tuple(ed[-k:]), attempts=res.attempts,
        seconds=time.perf_counter() - t0, levels_result=res,
        best_values=MappingProxyType(best), best_errors=MappingProxyType(err),
        asymptotic=MappingProxyType(asym), targets=MappingProxyType(targets),
        target_met=bool(met), reason=reason, missed=MappingProxyType(missed),
        history=tuple(history), accuracy=accuracy)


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
    from lisfem.solver import check_stability
    min_eig, text = check_stability(sol, spacing=spacing)   # warns (SaddleWarning) on a saddle
    return replace(sol, min_reduced_eigenvalue=min_eig,
                   warnings=tuple(sol.warnings) + ((text,) if text else ()))
