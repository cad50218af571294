"""The round-off noise floor of measured quantities: the residual floor and the Newton probe.

No error estimate goes below the solver's noise: :func:`noise_floor` (``NOISE_PER_RESIDUAL`` times
the largest scaled KKT residual, at least the tolerance) for every quantity, or, where that
floor keeps a quantity from its accuracy target, the noise :func:`roundoff_noise` measures for
that quantity from a few more Newton steps at the finest equilibrium; and
:func:`newton_correction`, the convergence error a level still has (its change when re-solved
to a thousandth of the tolerance), which the accuracy loop adds to its estimates. Also here:
:func:`measured_values`, a solution's measured quantities as ``name -> float`` (the probe and the
accuracy loop, :mod:`lisfem.accuracy.loop`, measure alike).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np


def measured_values(sol, measure) -> dict:
    """name -> float: the float fields of ``measure(sol)`` (None: none), ``energy`` and
    ``pressure_<body>`` (the quantities the accuracy loop estimates)."""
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


#: the solver's noise, relative: ``max(tol, NOISE_PER_RESIDUAL * the largest final scaled KKT
#: residual of the levels used)``; every error estimate is at least ``noise * |value|``, unless
#: :func:`roundoff_noise` measured a smaller noise for that quantity on the finest level (done
#: only where this floor keeps a quantity from its accuracy target).
#: Measured: 3D pressure ratios scatter by 1e-11 relative between levels at ``tol=1e-10``; on
#: 2048-4096 edges the residual's round-off floor reaches 1e-10-1e-9 and 2D ridge pressures
#: scatter by up to 5 times the residual.
NOISE_PER_RESIDUAL = 10.0


def noise_floor(tol, residuals) -> float:
    """The solver's relative noise: ``max(tol, NOISE_PER_RESIDUAL * max(residuals))``."""
    return max(float(tol), NOISE_PER_RESIDUAL * max(residuals, default=0.0))


#: full Newton steps taken from the finest equilibrium to measure each quantity's own
#: round-off noise (:func:`roundoff_noise`: the first one corrects what convergence left, the
#: three after it scatter by round-off), and the factor on the scatter they show. The
#: scatter of a few steps misses the part of the noise that the floating-point evaluation
#: of the equations repeats at every step (its bias), which another CPU, BLAS or sum order
#: changes: under LISFEM_PERTURB (:mod:`lisfem.runtime.roundoff`) the extrapolant of a tiny ridge's
#: pressure was off by up to 11x the scatter (docs/accuracy.md, "Round-off"), so 30.
PROBE_STEPS = 4
PROBE_SAFETY = 30.0
_EPS = float(np.finfo(float).eps)


def _probe(sol, measure, options, steps: int):
    """``(Q, [Q_1, ..., Q_k])``: the measured quantities at ``sol`` and at the states that
    ``steps`` more full Newton steps reach from it (empty list if the probe could not step)."""
    from lisfem.solver.driver import newton
    from lisfem.solver.options import SolverOptions
    opts = SolverOptions.resolve(options).replace(check_stability=False)
    probe = newton(sol.scene, pressures=dict(sol.pressures), options=opts, probe=steps)
    q0 = measured_values(sol, measure)
    if not probe.success or not probe.probes:
        return q0, []
    qs = [measured_values(replace(sol, x=p["x"], scene=sol.scene.with_state(p["x"]),
                                energy=p["energy"], pressures=p["pressures"]), measure)
          for p in probe.probes]
    return q0, qs


def _finite(q0, qs, name):
    v = q0[name]
    vals = [q.get(name) for q in qs]
    if not math.isfinite(v) or any(x is None or not math.isfinite(x) for x in vals):
        return None
    return v, vals


#: :func:`newton_correction` re-solves a converged level to this fraction of its tolerance
CORRECTION_TOL = 1e-3


def newton_correction(sol, measure=None, options=None, **option_keywords) -> dict:
    """Each measured quantity's convergence error at the converged ``sol``, absolute: ``name ->
    |Q' - Q|``, ``Q'`` measured after :func:`lisfem.newton` re-converges ``sol`` to
    :data:`CORRECTION_TOL` times its ``tol`` (or to the residual's round-off floor, whichever
    is larger); empty if that solve fails.

    Why: a level is converged when its scaled KKT residual is below ``tol`` (1e-10), and a
    pressure sums the residual over every vertex: on a 2D circle of 512 edges a residual of
    3e-11 left the pressure 1.9e-9 (relative) from the level's own equilibrium, six times
    :data:`NOISE_PER_RESIDUAL` times the residual. Newton converges quadratically, so one or
    two more iterations remove that error to round-off, and the change they make measures
    it. (The solver's own iterations, not bare full steps: those wander along exact null
    modes such as a free bubble's rotation and change its energy by 1e-7.)
    """
    from lisfem.solver.driver import newton
    opts = _resolve(options, option_keywords).replace(check_stability=False)
    opts = opts.replace(tol=float(opts.tol) * CORRECTION_TOL)
    new = newton(sol.scene, pressures=dict(sol.pressures), options=opts)
    if not new.success:
        return {}
    q0, q1 = measured_values(sol, measure), measured_values(new, measure)
    return {n: abs(q1[n] - v) for n, v in q0.items()
            if n in q1 and math.isfinite(v) and math.isfinite(q1[n])}


def _resolve(options, option_keywords):
    from lisfem.solver.options import SolverOptions
    return SolverOptions.resolve(options, **option_keywords)


def roundoff_noise(sol, measure=None, options=None, **option_keywords) -> dict:
    """Each measured quantity's noise at the converged ``sol``, relative: ``name -> (|Q_1 - Q|
    + PROBE_SAFETY * max_{k>=2} |Q_k - Q_1|) / |Q|`` (at least ``8 eps``), ``Q_k`` measured at
    the states that :data:`PROBE_STEPS` more full Newton steps reach from ``sol``
    (:func:`lisfem.solver.iteration.roundoff_probe`); empty if the probe could not step.

    The first step's change is the convergence error ``sol`` still has (the correction a
    residual just below ``tol`` leaves, :func:`newton_correction`), taken as it is; the
    scatter of the states after it is the round-off, taken :data:`PROBE_SAFETY` times (it
    misses the bias the evaluation repeats at every step). Scaling the first step's change
    by 30 as well counted a convergence error of 7e-11 (a 2D LIS droplet of arcs, residual
    1.6e-11) as a round-off noise of 2e-9, above a 1e-9 target, under two of three seeds of
    the perturbation mode (docs/accuracy.md, "Round-off").

    Why: the residual floor (:data:`NOISE_PER_RESIDUAL` times the scaled KKT residual) is one
    number for every quantity, set by the worst component of the residual; beside a ridge
    1e-8 of the droplet's area that is the ridge's round-off, 1e2-1e4 times the noise it
    leaves in the angle or the pressures. A Newton step from a converged state solves the
    KKT system with that round-off as its right-hand side, so the scatter of a quantity over
    a few steps samples the noise in that very quantity (measured on the 2D LIS sets of
    ``docs/accuracy.md``; the factor, see :data:`PROBE_SAFETY`).
    """
    opts = _resolve(options, option_keywords)
    q0, qs = _probe(sol, measure, opts, PROBE_STEPS)
    if not qs:
        return {}
    out = {}
    for name in q0:
        got = _finite(q0, qs, name)
        if got is None:
            continue
        v, vals = got
        spread = max((abs(x - vals[0]) for x in vals[1:]), default=0.0)
        noise = abs(vals[0] - v) + PROBE_SAFETY * spread
        out[name] = max(noise / max(abs(v), 1e-300), 8 * _EPS)
    return out
