"""The line search: backtracking on an l1 merit function, iterates kept admissible.

Merit ``E + sum rho_i |c_i|`` (Armijo); the penalty weights grow to exceed the multipliers.
The full step is tried first, then with a second-order correction (the least-norm move back
onto the linearised constraints, against the Maratos effect), then halved. A step that would
shrink an edge to under 1/100 of its length, put an axisymmetric vertex at a negative radius,
or make two edges cross is shortened; every trial point is first projected back onto any wall
it crossed (:class:`~lisfem.solver.walls.WallActiveSet`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lisfem.assembly.problem import Problem
from lisfem.mesh.tangle import edges_cross
from lisfem.solver.kkt_step import min_norm_step


@dataclass(frozen=True)
class Merit:
    """The l1 merit at the start of a step and what the acceptance test needs.

    phi0    merit at the start; dphi its directional derivative along the step (< 0)
    rho     penalty weights (level-set, equal-edge, wall rows, then volumes)
    cvec    constraint values at the start (same order); cscale their scales
    local   near the solution: a full step whose merit rises only at second order while the
            constraints improve is accepted (Maratos)
    """

    phi0: float
    dphi: float
    rho: np.ndarray
    cvec: np.ndarray
    cscale: np.ndarray
    local: bool

    def acceptable(self, phi, cv_t, alpha: float) -> bool:
        if phi is None or not np.isfinite(phi):
            return False
        armijo = phi <= self.phi0 + 1e-4 * alpha * self.dphi
        flat = abs(phi - self.phi0) <= 1e-14 * max(1.0, abs(self.phi0))
        # near the solution accept a full step whose merit rises only at second order while
        # the constraints improve, never a wild one
        maratos = (self.local and phi - self.phi0 <= 1e-8 * max(1.0, abs(self.phi0))
                   and np.all(np.abs(cv_t) <= 10 * np.abs(self.cvec) + 1e-13 * self.cscale))
        return armijo or flat or maratos


@dataclass(frozen=True)
class LineSearchResult:
    """``alpha`` (0: no acceptable step), the new packed coordinates ``X`` (None if none),
    ``checked``: the new point passed the crossing test, ``hit``: the wall pairs whose vertex
    the accepted point was projected onto its wall."""

    alpha: float
    X: np.ndarray | None
    checked: bool
    hit: np.ndarray | None


def valid_step(prob: Problem, old: np.ndarray, new: np.ndarray, old_len: np.ndarray,
                start_tangled: bool) -> bool:
    """Is the trial position acceptable? The line search halves the step until it is.

    Rejected: non-finite coordinates; an edge shrinking to under 1/100 of its length; an
    axisymmetric vertex at a negative radius; and a step that makes two non-adjacent edges
    cross or touch (``lisfem.mesh.edges_cross``, about linear in the number of edges). The
    crossing check is skipped when the start of the step is already tangled (a crude initial
    guess), so such a mesh can still untangle; ``start_tangled`` is computed once per Newton
    iteration by the caller.
    """
    if not np.all(np.isfinite(new)):
        return False
    e = prob.scene.edges
    L = np.linalg.norm(new[e[:, 1]] - new[e[:, 0]], axis=1)
    if np.any(L < 1e-2 * old_len):
        return False
    if prob.scene.model == "axisymmetric":
        scale = max(1.0, float(np.max(np.abs(new))))   # the same bound as Scene.validate
        if np.any(new[: prob.nv][prob.free, 0] < -1e-12 * scale):
            return False
    if prob.nd:
        return _valid_arcs(prob, new, start_tangled)
    if not start_tangled and edges_cross(new, e):
        return False
    return True


def tangled(prob: Problem, C: np.ndarray) -> bool:
    """Do two edges of the state ``C`` cross (arc edges: their sampled polylines)?"""
    if not prob.nd:
        return edges_cross(C, prob.scene.edges)
    from lisfem.solver.admissibility import arc_segments
    P, E, _ = arc_segments(prob.scene.with_state(C))
    return edges_cross(P, E)


def _valid_arcs(prob: Problem, new: np.ndarray, start_tangled: bool) -> bool:
    """Arc edges: each turns by less than 1.9 pi, no arc bulges through a wall (or, axisymmetric,
    the axis) between its end points, and (unless the start was tangled) no two arcs cross (their sampled polylines)."""
    from lisfem.solver.admissibility import (WALL_TOL, arc_axis_values, arc_segments,
                                             arc_wall_values)

    sc = prob.scene
    if np.any(np.abs(new[prob.nv:, 0]) >= 1.9 * np.pi):
        return False
    trial = sc.with_state(new)
    V = trial.vertices
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    if any(v < -WALL_TOL * size for v in arc_wall_values(trial).values()):
        return False
    if sc.model == "axisymmetric" and any(v < -WALL_TOL * size
                                          for v in arc_axis_values(trial).values()):
        return False
    if not start_tangled:
        P, E, _ = arc_segments(trial)
        if edges_cross(P, E):
            return False
    return True


def line_search(prob: Problem, spacing, walls, X, d, base, C, old_len, lin, proj,
                merit: Merit, start_tangled=None) -> LineSearchResult:
    """Backtracking on the l1 merit from the packed coordinates ``X`` along ``d``.

    ``C``: the coordinates of ``X`` (``base`` for the fixed vertices); ``old_len``: its edge
    lengths; ``proj``: the lazy projector for the second-order correction; ``start_tangled``:
    whether ``C`` has crossing edges, if known (a point accepted by the previous line search
    after a crossing test is not); ``None`` computes it.
    """
    targets = prob.targets
    if start_tangled is None:
        start_tangled = tangled(prob, C)
    checked = not start_tangled
    rho = merit.rho
    found = {}

    def evaluate(Xt):
        Ct, hit = walls.project(prob.unpack(Xt, base))
        if not valid_step(prob, C, Ct, old_len, start_tangled):
            return None, None
        e_t, v_t, c_t = prob.values(Ct)
        cv_t = np.r_[c_t, spacing.values(Ct), walls.values(Ct), v_t - targets]
        found["point"] = (prob.pack(Ct), hit)
        return e_t + rho @ np.abs(cv_t), cv_t

    def accepted(alpha):
        return LineSearchResult(alpha, found["point"][0], checked, found["point"][1])

    phi, cv_t = evaluate(X + d)
    if merit.acceptable(phi, cv_t, 1.0):
        return accepted(1.0)
    if cv_t is not None and len(cv_t):
        X_soc = found["point"][0] + min_norm_step(lin, proj, cv_t)
        phi_s, cv_s = evaluate(X_soc)
        if merit.acceptable(phi_s, cv_s, 1.0):
            return accepted(1.0)
    alpha = 0.5
    while alpha > 1e-10:
        phi, cv_t = evaluate(X + alpha * d)
        if merit.acceptable(phi, cv_t, alpha):
            return accepted(alpha)
        alpha *= 0.5
    return LineSearchResult(0.0, None, False, None)
