"""The round-off noise floor of measured quantities: the residual floor and the Newton probe.

No error estimate goes below the solver's noise: :func:`_noise` (``NOISE_PER_RESIDUAL`` times
the largest scaled KKT residual, at least the tolerance) for every quantity, or, where that
floor keeps a quantity from its accuracy target, the noise :func:`roundoff_noise` measures for
that quantity from a few more Newton steps at the finest equilibrium. Also here:
:func:`_measure_dict`, a solution's measured quantities as ``name -> float`` (the probe and the
accuracy loop, :mod:`lisfem.accuracy.loop`, measure alike).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np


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
#: round-off noise (:func:`roundoff_noise`), and the factor on the scatter they show. The
#: scatter of a few steps misses the part of the noise that the floating-point evaluation
#: of the equations repeats at every step (its bias), which another CPU, BLAS or sum order
#: changes: under LISFEM_PERTURB (:mod:`lisfem.runtime.roundoff`) the extrapolant of a tiny ridge's
#: pressure was off by up to 11x the scatter (docs/accuracy.md, "Round-off"), so 30.
PROBE_STEPS = 3
PROBE_SAFETY = 30.0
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
    ``docs/accuracy.md``: 3 steps; the factor, see :data:`PROBE_SAFETY`).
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

