"""Parameter continuation (homotopy): walk an equilibrium from one scene's data to another's.

A datafile's vertices are a crude guess fitted to its own PARAMETER values. When a user changes
the parameters (``--set``), that guess may lie far outside the basin of the new minimum, or in
the basin of an unphysical one. The robust route is the one a careful Surface Evolver user
takes by hand: solve at the values the guess was made for, then change the parameters in steps,
re-solving from the previous equilibrium each time.

:func:`scene_path` builds the scenes between a start and an end scene of the same topology;
:func:`walk` follows the path with step control. Everything here is generic: what changes is
whatever the two scenes declare differently (tensions, body targets and prescribed pressures,
densities, gravity, point-term weights and functions, the generic terms' moduli and targets:
:meth:`lisfem.model.terms.Physics.blend`); nothing names a body or an interface.

Interpolation, for ``t`` from 0 (start) to 1 (end):

* tensions, densities, gravity and prescribed pressures: linearly. The conditions for a
  physical triple junction (the triangle inequalities of the tensions) and for a contact angle
  (``|wetting coefficient| < tension``) are linear inequalities, so they hold along the path
  when they hold at both ends;
* body targets: geometrically when both ends have the same sign (a lubricant volume changing by
  decades changes by the same factor per step), else linearly;
* point terms (wetting energies, contents): the start's function with weights ``(1 - t) w0``
  plus the end's function with weights ``t w1`` (two terms when the functions differ, so no new
  kernel is compiled along the path; one when they are the same).

Fixed vertices are data, not unknowns: a PARAMETER in their coordinates moves them, linearly
along the path (each step's solve keeps the path's fixed vertices and starts its free ones from
the previous equilibrium); a fixed vertex on a BOUNDARY whose curve parameter changes has no
path (``ValueError``).

Level-set constraints must be the same at both ends (a changed constraint formula has no
interpolation without new kernels): :func:`scene_path` raises ``ValueError`` otherwise.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from lisfem.model.scene import Scene

log = logging.getLogger(__name__)


def _same_topology(a: Scene, b: Scene) -> str | None:
    """Why two scenes cannot be joined by a path (None: they can): the mesh must be the same,
    and the physical data match by name (:meth:`lisfem.model.terms.Physics.mismatch`)."""
    if a.model != b.model:
        return f"models differ ({a.model} and {b.model})"
    if a.n_vertices != b.n_vertices or not np.array_equal(a.edges, b.edges):
        return "the meshes differ"
    if not np.array_equal(a.fixed, b.fixed) or a.vertex_constraints != b.vertex_constraints:
        return "fixed vertices or vertex constraints differ"
    pa_, pb_ = (getattr(x, "vertex_parameter", None) for x in (a, b))
    if pa_ is not None and pb_ is not None and not np.array_equal(
            np.asarray(pa_)[a.fixed], np.asarray(pb_)[b.fixed]):
        return "a fixed vertex on a BOUNDARY moves"
    pa, pb = _physics_pair(a, b)
    if not pa.same_constraints(pb):
        return "constraint formulas differ"
    for x, y in zip(pa.terms, pb.terms):          # one mesh: the terms' mesh indices agree
        if (x.storage, x.name) == (y.storage, y.name) and x.mesh_data() != y.mesh_data():
            return f"{x.label} differ"
    return pa.mismatch(pb)


def _physics_pair(a: Scene, b: Scene) -> tuple:
    """The two scenes' physics, the line tension per edge in both when one of them has an
    interface with several tensions (one mesh: the per-edge data of both applies)."""
    pa, pb = a.physics(), b.physics()
    if (pa.line_tension.per_interface is None) != (pb.line_tension.per_interface is None):
        pa, pb = a.physics(per_edge=True), b.physics(per_edge=True)
    return pa, pb


def scene_path(start: Scene, end: Scene) -> Callable[[float], Scene]:
    """``path(t)``: the scene with ``end``'s mesh data and the physical data blended from
    ``start`` (t = 0) to ``end`` (t = 1) (:meth:`lisfem.model.terms.Physics.blend`; see the module
    docstring). The coordinates are ``end``'s (callers replace them by the current
    equilibrium). Raises ``ValueError`` when the two scenes do not share a topology."""
    why = _same_topology(start, end)
    if why:
        raise ValueError(f"no parameter path between the scenes: {why}")
    p0, p1 = _physics_pair(start, end)
    fixed = np.flatnonzero(end.fixed)
    x0, x1 = (np.asarray(sc.vertices, dtype=float)[fixed] for sc in (start, end))
    moves = not np.array_equal(x0, x1)

    def path(t: float) -> Scene:
        t = float(t)
        if t >= 1.0:
            return end
        sc = end.with_physics(p0.blend(p1, t))
        if moves:
            S = np.array(sc.state, dtype=float)
            S[fixed] = (1.0 - t) * x0 + t * x1
            sc = sc.with_state(S)
        return sc

    return path


def same_fixed_vertices(previous: Scene, fresh: Scene) -> bool:
    """Do the two scenes hold the same FIXED vertices at the same places (in index order; the
    meshes may differ)? A PARAMETER in a fixed vertex's coordinates moves them: then
    ``previous``'s shape, which keeps its own, is no start for ``fresh``."""
    a = np.asarray(previous.vertices, dtype=float)[np.asarray(previous.fixed, bool)]
    b = np.asarray(fresh.vertices, dtype=float)[np.asarray(fresh.fixed, bool)]
    return a.shape == b.shape and np.array_equal(a, b)


def with_free_state(scene: Scene, state) -> Scene:
    """``scene`` at ``state`` (another equilibrium of its mesh) except its FIXED vertices,
    which stay where ``scene`` has them (they are data: a step along a path may move them)."""
    fixed = np.flatnonzero(scene.fixed)
    S = np.array(state, dtype=float)
    S[fixed] = np.asarray(scene.vertices, dtype=float)[fixed]
    return scene.with_state(S)


@dataclass(frozen=True)
class PathResult:
    """The outcome of :func:`walk`.

    solution  the last successful solve (at ``t``; at the end scene when ``success``)
    t         how far along the path it got (1.0 = the end)
    steps     one record per attempted step: t_from, t_to, success, nit
    nit       Newton iterations, all steps
    """

    solution: object
    t: float
    steps: tuple
    nit: int

    @property
    def success(self) -> bool:
        return self.t >= 1.0 and self.solution is not None and self.solution.success


def walk(path: Callable[[float], Scene], solve: Callable, first, *, first_step: float = 1.0,
         min_step: float = 1.0 / 4096, max_steps: int = 200) -> PathResult:
    """Follow ``path`` from ``first`` (a converged Solution at ``t = 0``) to ``t = 1``.

    ``solve(scene, previous_solution)`` solves one scene from the previous equilibrium's
    coordinates and pressures and returns a Solution. Step control: the first try is
    ``first_step`` (1: straight to the end, which succeeds from a good start at no extra cost);
    a failed step is halved (down to ``min_step``, then the walk stops), a successful step
    doubles the next one.
    """
    current, t, dt = first, 0.0, min(1.0, first_step)
    steps, nit = [], 0
    while t < 1.0 and len(steps) < max_steps:
        t_new = min(1.0, t + dt)
        scene = with_free_state(path(t_new), current.scene.state)
        sol = solve(scene, current)
        nit += sol.nit
        steps.append(dict(t_from=t, t_to=t_new, success=bool(sol.success), nit=sol.nit))
        log.debug("continuation t %.6g -> %.6g: %s (%d Newton iterations)", t, t_new,
                  sol.message, sol.nit)
        if sol.success:
            current, t = sol, t_new
            dt = min(1.0, 2 * dt)
        else:
            dt /= 2
            if dt < min_step:
                break
    return PathResult(solution=current, t=t, steps=tuple(steps), nit=nit)
