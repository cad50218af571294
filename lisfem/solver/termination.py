"""The termination test: scaled residuals with their float64 round-off floors.

Convergence: the scaled KKT residual ``max|dL/dX| / F`` (F = largest tension, times the size of
the scene in the axisymmetric model) below ``tol`` (1e-10), every relative volume error below
``vol_rtol`` (1e-12), and every level-set value below ``tol`` times the scene size -- or below the
round-off floor where that is larger: float64 coordinates move the forces by up to
``10 eps |x| max|H_ii|`` and a body's volume by ``10 eps |x| sum|dV/dx|``, which a ridge 1e-8 of
the droplet's area at 256 edges per interface reaches first (its edges are 1e-6 long). The
floor is recorded in ``history`` (``residual_floor``). The floor is an estimate: on the largest
meshes (2e5 vertices) the round-off of the summed forces reaches a few times it, and Newton then
wanders at that level; :class:`FloorStall` accepts such a state as converged when the residual is
within ``FLOOR_FACTOR`` of the floor, the volumes and constraints are met, and three more full
Newton steps have not halved the best residual (marked ``stalled_at_floor`` in ``history``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lisfem.solver.kkt_step import EPS


@dataclass(frozen=True)
class Residuals:
    """How far one iterate is from a KKT point.

    residual          scaled KKT residual ``max|dL/dX| / F``
    volume_error      largest relative volume error
    constraint_error  largest level-set (and equal-edge, active wall) value / scene size
    residual_floor    the round-off floor of the residual; ``residual_tol`` = max(tol, floor)
    volumes_ok        every volume error below ``vol_rtol`` or its round-off floor
    """

    residual: float
    volume_error: float
    constraint_error: float
    residual_floor: float
    residual_tol: float
    volumes_ok: bool

    @property
    def stationary(self) -> bool:
        return self.residual <= self.residual_tol

    def converged(self, tol: float) -> bool:
        return self.stationary and self.volumes_ok and self.constraint_error <= tol

    @property
    def local(self) -> bool:
        """Near the solution (the line search then accepts second-order merit rises)."""
        return self.residual < 1e-5 and self.volume_error < 1e-6 and self.constraint_error < 1e-6


def residuals(lin, C, nu_b, nu_call, cvol, *, L, F, vscale, tol, vol_rtol) -> Residuals:
    """The residuals of ``lin`` (at coordinates ``C``) with multipliers ``nu_b`` (volumes) and
    ``nu_call`` (level sets, equal edges, active walls); ``cvol`` = volumes - targets."""
    n = lin.grad.shape[0]
    r = lin.grad - lin.volume_jac.T @ nu_b - lin.cons_jac.T @ nu_call
    res = float(np.max(np.abs(r)) / F) if n else 0.0
    verr = float(np.max(np.abs(cvol) / vscale)) if len(cvol) else 0.0
    cerr = float(np.max(np.abs(lin.cons)) / L) if len(lin.cons) else 0.0
    # round-off floors: coordinates carry a relative error eps, which moves the forces by
    # up to eps |x| max|H_ii| and the volumes by eps |x| sum|dV/dx| (tiny ridges next to a
    # large droplet reach these before the requested tolerances)
    xmax = float(np.max(np.abs(C))) if len(C) else 1.0
    res_floor = 10 * EPS * xmax * float(np.max(np.abs(lin.hess.diagonal()))) / F if n else 0.0
    vol_floor = (10 * EPS * xmax * np.abs(lin.volume_jac).sum(axis=1) / vscale
                 if len(cvol) else np.zeros(0))
    vol_ok = bool(np.all(np.abs(cvol) / vscale <= np.maximum(vol_rtol, vol_floor)))
    return Residuals(res, verr, cerr, res_floor, max(tol, res_floor), vol_ok)


FLOOR_FACTOR = 10.0     # a residual this close to the round-off floor may be round-off itself


class FloorStall:
    """Detects Newton iterations that stall at the round-off level (see the module docstring):
    counts the consecutive iterates that meet the volumes and constraints with a residual
    within ``FLOOR_FACTOR`` of its floor, and reports a stall once ``patience`` of them have
    not halved the best residual among them."""

    def __init__(self, patience: int = 3):
        self.patience = patience
        self.best = float("inf")
        self.since = -1

    def update(self, res: Residuals, tol: float) -> bool:
        """Record one iterate; True when it is stalled at the round-off floor."""
        near_floor = (res.residual <= FLOOR_FACTOR * res.residual_floor and res.volumes_ok
                      and res.constraint_error <= tol)
        if not near_floor:
            self.best, self.since = float("inf"), -1
            return False
        if res.residual < 0.5 * self.best:
            self.best, self.since = res.residual, 0
        else:
            self.since += 1
        return self.since >= self.patience
