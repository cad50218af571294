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
from dataclasses import dataclass, field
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


def solve_levels(scene: Scene, *, coarse: int = _DEFAULT_COARSE, pressures: Mapping | None = None,
                 retry: bool = True, counts=None, tol: float = 1e-10, vol_rtol: float = 1e-12,
                 max_iter: int = 50, check_stability: bool = True,
                 start: Scene | None = None) -> LevelsResult:
    """:func:`lisfem.minimize` (coarse to fine, with its retry from a finer coarse level and its
    parameter continuation from ``start``), returned with every level's solution, the tries and
    the wall time."""
    from lisfem.solver import minimize

    t0 = time.perf_counter()
    sol = minimize(scene, coarse=coarse, retry=retry, counts=counts, pressures=pressures,
                   tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                   check_stability=check_stability, start=start)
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


@dataclass(frozen=True)
class ErrorEstimate:
    """Result of :func:`solve_with_error`.

    solution     the finest Solution (as :func:`lisfem.minimize` returns)
    measures     the measured quantities at the finest level (name -> value): every float field of
                 the measure (the problem kind's, see :mod:`lisfem.kinds`), ``energy``,
                 ``pressure_<body>``
    estimates    name -> :class:`Richardson` over the last levels (empty when fewer than two
                 levels converged)
    level_measures   the same quantities at every level used, coarse to fine
    edges        edges per interface (largest chain) at those levels
    """

    solution: object
    measures: Mapping
    estimates: Mapping
    level_measures: tuple
    edges: tuple
    attempts: tuple = ()
    seconds: float = 0.0
    levels_result: object = field(default=None, repr=False, compare=False)

    @property
    def success(self) -> bool:
        return bool(self.solution.success)

    def value(self, name: str) -> float:
        return float(self.measures[name])

    def extrapolated(self, name: str) -> float:
        return self.estimates[name].extrapolated

    def error(self, name: str) -> float:
        return self.estimates[name].error


def estimate_levels(level_measures: Sequence[Mapping], edges: Sequence[int], *, levels: int = 3,
                    order: float | None = 2.0) -> dict:
    """Richardson estimates of every quantity present at all of the last ``levels`` levels."""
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
        out[name] = richardson(vals, ratios, order)
    return out


def solve_with_error(scene: Scene, *, coarse: int = _DEFAULT_COARSE, levels: int = 3,
                     order: float | None = 2.0, measure: Callable | None | str = "auto",
                     pressures: Mapping | None = None, retry: bool = True, counts=None,
                     **solver_kw) -> ErrorEstimate:
    """Solve coarse to fine and return the measured quantities with Richardson error estimates.

    ``levels``: how many of the finest levels enter the extrapolation (3: N/4, N/2, N).
    ``order``: the formal order (2 for lisfem's linear elements; ``None``: observed order).
    ``measure``: a function of a Solution returning a record with ``asdict()`` or a mapping;
    ``"auto"`` uses the measure hook of the scene's problem kind (:mod:`lisfem.kinds`; e.g.
    :func:`lisfem.measure_lis` for LIS scenes) and nothing otherwise (the energy and pressures
    are always estimated). The estimate of a quantity is honest only where its
    levels converge at the formal order; ``estimates[name].asymptotic`` says whether they do.
    """
    if levels < 2:
        raise ValueError("levels must be at least 2")
    if measure == "auto":
        measure = _default_measure(scene)
    res = solve_levels(scene, coarse=coarse, pressures=pressures, retry=retry, counts=counts,
                       **solver_kw)
    good = [s for s in res.level_solutions if s.success]
    lm = tuple(_measure_dict(s, measure) for s in good[-levels:])
    ed = tuple(max(chain_edge_counts(s.scene)) for s in good[-levels:])
    est = estimate_levels(lm, ed, levels=levels, order=order) if res.success else {}
    finest = lm[-1] if lm and res.success else {}
    return ErrorEstimate(solution=res.solution, measures=MappingProxyType(dict(finest)),
                         estimates=MappingProxyType(est), level_measures=lm, edges=ed,
                         attempts=res.attempts, seconds=res.seconds, levels_result=res)
