"""Richardson extrapolation: a value and its error estimate from values coarse to fine.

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

:func:`best_estimate` chooses between the extrapolant and the finest value with its error;
:func:`estimate_levels` and :func:`best_levels` do so for every quantity measured at the levels.
Pure numerics on sequences of values: no solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np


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


def observed_order(d1: float, d2: float, r1: float, r2: float) -> float:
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
        p_obs = observed_order(d1, d2, float(r[-2]), r2)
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


def relative_noise(noise, name):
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
    formal order, at least 1/2; so at least ``|d|``), and at least the estimate of the three
    values before when those were asymptotic (a convergence that broke down at the last
    level proves no improvement). Where it agrees, ``best`` is the
    Richardson extrapolant ``E_N = v_N + (v_N - v_{N/2}) / (r^2 - 1)`` and ``error`` is
    estimated from the last extrapolants: with four values, ``E_{N/4}, E_{N/2}, E_N`` give the
    order ``q`` at which the extrapolants converge, and ``error = 1.25 |E_N - E_{N/2}| /
    (r^min(q, 2) - 1)``, where ``q`` above ``p + 2`` (faster than the next even term of the
    expansion allows: the last two extrapolants lie on either side of the limit, their
    difference a cancellation; measured on 3D LIS droplets at 8-64 edges) takes
    ``|E_{N/2} - E_{N/4}| / r^(p + 2)`` in place of ``|E_N - E_{N/2}|``; extrapolants that do
    not converge (changing direction, or ``q < 1``)
    mean the extrapolation is not trusted and the finest value is reported instead, its
    error the finest value's estimate plus the noise floor. With three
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
        err = last.error
        if len(v) >= 4:
            # the convergence broke down at the last level (the noise of a tiny ridge's
            # quantities at thousands of edges: measured h 3.5e-7 then 2.8e-7 off, a last
            # difference of 7e-8): refining proved nothing, so the error is at least the one
            # estimated a level before, when the levels were still asymptotic
            prev = richardson(v[-4:-1], r[-3:-1], order, floor=floor)
            if prev.asymptotic:
                err = max(err, prev.error)
        return last.value, err, False
    p = last.order_used

    def extrap(k):      # the extrapolant from levels k - 1 and k
        return v[k] + (v[k] - v[k - 1]) / (r[k - 1] ** p - 1)

    n = len(v) - 1
    e_last, e_prev = extrap(n), extrap(n - 1)
    db = e_last - e_prev
    q = p
    if len(v) >= 4 and abs(db) > floor:
        da = e_prev - extrap(n - 2)
        if da * db <= 0 or abs(da) <= abs(db) or math.log(abs(da) / abs(db)) < math.log(r[-1]):
            # the extrapolants do not converge (the noise is at their differences): the finest
            # value, its error the discretisation's estimate plus the noise, not the larger
            return last.value, last.error + floor, False
        q = math.log(abs(da) / abs(db)) / math.log(r[-1])
        if q > p + 2:
            # faster than the next even term allows: the last two extrapolants straddle the
            # limit (a cancellation), so |db| understates their error; the previous
            # difference at order p + 2 bounds it
            db = abs(da) / r[-1] ** (p + 2)
    err = max(1.25 * abs(db) / (r[-1] ** min(q, p) - 1), floor)
    return e_last, min(err, last.error), True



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
        floor = None if noise is None else max(relative_noise(noise, name)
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
                                                          noise=relative_noise(noise, name))
    return best, err, asym
