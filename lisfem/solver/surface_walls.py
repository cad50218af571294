"""The active set of walls (one-sided constraints) for the surface model: an outer loop around
the surface Newton/KKT iteration (:func:`lisfem.solver.tangential.run`).

The semantics are those of the 2D models (:mod:`lisfem.solver.walls`): every (free vertex,
wall) pair has the signed value ``c = side f(x_v)``, allowed where ``c >= 0``; a pair is
*active* while the wall pushes its vertex, and is then an equality row ``f = 0`` whose
multiplier, times ``side``, is the contact force ``mu`` (``grad E = mu grad c`` at the vertex:
``mu >= 0`` where the wall pushes). Here the active set changes between Newton solves rather
than inside one (the surface iteration's rows are compiled per problem,
:class:`~lisfem.assembly.surface_problem.SurfaceProblem`):

1. the start: every vertex through a wall (``c < 0``) is projected onto it (Newton along the
   wall's gradient) and its pair activated; so is every pair on its wall (``c`` within
   :data:`ON_WALL` of the surface's size: the midpoints refinement puts on a wall, so a
   pressed base stays pressed; starting them free let a drop's base balloon through its floor
   in the first solve and fail, measured);
2. the Newton solve with the active pairs as rows, to convergence; a step that carries a
   vertex through a wall of an inactive pair (more than :data:`WALL_TOL`) ends the solve
   there (``stop_if`` of :func:`lisfem.solver.tangential.run`), the vertex is projected onto
   the wall, its pair activated, and the solve goes on (the energy without the wall can be
   unbounded beyond it);
3. a solve that does not converge in :data:`ROUND_ITERATIONS` iterations while walls pull (their least-squares contact forces at its
   last iterate below ``-MU_FLOOR`` times the largest gradient entry) releases them and goes
   on from that iterate (with none pulling it goes on to the full ``max_iter``, and fails
   with its status if it does not converge then);
4. at a converged end, every inactive pair through its wall by more than :data:`WALL_TOL` (relative to
   the surface's size) is projected and activated; if none, every active pair whose contact
   force is below ``-MU_FLOOR`` times the largest vertex force (the wall pulls) is released;
   then back to 2. A state with neither is the answer: it satisfies the KKT conditions on the
   active set with every wall force ``>= 0`` and every vertex on the allowed side, and the
   driver's inertia test on the active set's rows decides whether it is a true minimum.

A contact line is held, not released: a vertex that ends a boundary edge of an open surface on
a wall (the drop's edge on the wall it wets; an edge on no equality constraint) stays on the wall once it is on it, whatever the
sign of its multiplier. Its multiplier is not a contact force: it holds the line against the
surface tension's pull off the wall (``tension sin(theta)`` per length, which a real solid
supplies by adhesion) and, for an open surface, its split between the vertices depends on the
volume's content field (measured on the quarter sphere of :func:`~lisfem.mesh.start_shapes.
open_box`: with every wall pair held, the floor corners' multipliers are -0.37 and the top
corners' +0.37, summing to 0 as the translation along the wall requires); releasing by it would
let the line leave the wall, where the open surface no longer encloses its volume.

A pair whose wall gradient lies in the span of the vertex's equality constraints (a contact
vertex on ``z = 0`` that also declares the wall ``z >= 0``) is never activated (its row would be
dependent); it is checked: such a vertex through its wall fails the solve. The loop fails,
naming the reason, when the active set repeats (cycling) or after :data:`MAX_ROUNDS` rounds; a
failed Newton solve ends it with that solve's status.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.assembly.problem import kernel_size
from lisfem.assembly.surface_boundary import surface_problem
from lisfem.assembly.surface_problem import SurfaceProblem, level_set_kernel
from lisfem.solver import tangential
from lisfem.solver.options import SolverOptions
from lisfem.solver.status import INADMISSIBLE, MAX_ITER

#: a vertex this far through a wall (relative to the surface's bounding-box diagonal) is through
WALL_TOL = 1e-9
#: a start vertex this close to its wall (relative to the size) starts active
ON_WALL = 1e-10
#: a contact force below -MU_FLOOR times the largest vertex force releases its pair
MU_FLOOR = 1e-8
#: active-set rounds (Newton solves) at most
MAX_ROUNDS = 30
#: Newton iterations of a round before its walls' forces are looked at (a solve that does not
#: converge in them with no wall pulling gets the full ``max_iter``)
ROUND_ITERATIONS = 15


def _size(coords) -> float:
    c = np.asarray(coords)
    return float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0


def _movable(prob: SurfaceProblem, coords) -> np.ndarray:
    """Mask of the wall pairs that may be activated: the wall's gradient is not (to 1e-6) in
    the span of the gradients of the vertex's equality constraints (nor of its other walls
    already counted: at most three independent rows per vertex)."""
    W = prob.n_walls
    ok = np.ones(W, bool)
    if not W:
        return ok
    _, gw = prob.wall_values(coords)
    c = np.asarray(coords, dtype=np.float64)
    eq: dict = {}
    cons = prob.surface.constraints
    for v, cs in enumerate(prob.surface.vertex_constraints):
        for k in cs:
            if not cons[k].side:
                pts = np.repeat(c[v][None], kernel_size(1), axis=0)
                g = np.asarray(level_set_kernel(cons[k].formula)(pts)[1])[0]
                eq.setdefault(v, []).append(g)
    for i, v in enumerate(prob.wall_vertex):
        rows = eq.get(int(v), [])
        if not rows:
            continue
        A = np.array(rows)
        A = A / np.linalg.norm(A, axis=1, keepdims=True)
        b = gw[i] / (np.linalg.norm(gw[i]) or 1.0)
        coef = np.linalg.lstsq(A.T, b, rcond=None)[0]
        ok[i] = bool(np.linalg.norm(A.T @ coef - b) > 1e-6)
    return ok


def contact_line_pairs(prob: SurfaceProblem, coords) -> np.ndarray:
    """Mask of the wall pairs whose vertex ends a boundary edge (an edge of one facet) that
    carries the wall and no equality constraint and lies on it (both ends within
    :data:`ON_WALL` of the size) at ``coords``: a contact line of an open surface on its wall
    (module docstring). (A boundary edge on an equality constraint, the contact line on the
    floor, is held by that constraint; a wall it also touches is then an ordinary wall.)"""
    s = prob.surface
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    c_all, _ = prob.wall_values(coords)
    near = {(int(v), int(c)) for v, c, val in zip(prob.wall_vertex, prob.wall_constraint, c_all)
            if abs(val) <= ON_WALL * _size(coords)}
    on: set = set()
    for e, cs in enumerate(s.edge_constraints):
        if count[e] == 1 and all(s.constraints[c].side for c in cs):
            for c in cs:
                ends = [(int(v), int(c)) for v in s.edges[e]]
                if all(p in near for p in ends):
                    on.update(ends)
    return np.array([(int(v), int(c)) in on for v, c in zip(prob.wall_vertex,
                                                             prob.wall_constraint)], bool)


def project_onto_walls(prob: SurfaceProblem, coords, which) -> np.ndarray:
    """``coords`` with the vertices of the wall pairs ``which`` (mask) moved onto their walls:
    Newton along each wall's gradient, to round-off (up to 20 steps)."""
    C = np.array(coords, dtype=np.float64)
    sel = np.flatnonzero(which)
    for _ in range(20):
        if not len(sel):
            break
        c, g = prob.wall_values(C)
        c, g = c[sel], g[sel]
        if np.all(np.abs(c) <= 1e-15 * _size(C)):
            break
        step = -(c / np.maximum(np.sum(g ** 2, axis=1), 1e-300))[:, None] * g
        np.add.at(C, prob.wall_vertex[sel], step)
    return C


def contact_forces(prob: SurfaceProblem, nu_c) -> np.ndarray:
    """The contact force ``mu = side * nu_c[row]`` of every wall pair (0 for inactive pairs;
    force units, energy per length)."""
    mu = np.zeros(prob.n_walls)
    if nu_c is None or not prob.active_walls:
        return mu
    rows = prob.wall_rows()
    for i, (v, c) in enumerate(zip(prob.wall_vertex, prob.wall_constraint)):
        r = rows.get((int(v), int(c)))
        if r is not None:
            mu[i] = prob.wall_side[i] * float(nu_c[r])
    return mu


def _pulling(prob: SurfaceProblem, out, releasable) -> np.ndarray:
    """Mask of the ``releasable`` pairs whose contact force at ``out``'s end (least-squares
    multipliers) is below ``-MU_FLOOR`` times the largest entry of the energy gradient."""
    mu = contact_forces(prob, out.nu_c)
    g = out.lin.grad if out.lin is not None else np.zeros(1)
    scale = float(np.abs(g).max()) or 1.0
    return releasable & (mu < -MU_FLOOR * scale)


def run(surface, coords, nu_b=None, *, history=None, level: int = 0, **kw):
    """Solve ``surface`` from ``coords`` with its walls' active set (module docstring).

    Returns ``(prob, result)``: the :class:`SurfaceProblem` of the final active set (its rows
    the equality constraints and the active walls) and the
    :class:`~lisfem.solver.solution.NewtonResult` of its last solve, whose ``problems`` name
    what failed (a failed Newton solve, a vertex through a wall it cannot be held on, a
    cycling or unfinished active set). ``kw`` goes to :func:`lisfem.solver.tangential.run`.
    A surface without walls is one plain solve.

    Raises
    ------
    ValueError
        A start vertex through a wall that it cannot be projected onto (its equality
        constraints fix the wall's direction).
    """
    prob = surface_problem(surface)
    if not prob.n_walls:
        return prob, tangential.run(prob, coords, nu_b, history=history, level=level, **kw)
    coords = np.array(coords, dtype=np.float64)
    movable = _movable(prob, coords)
    size = _size(coords)
    c, _ = prob.wall_values(coords)
    stuck = ~movable & (c < -WALL_TOL * size)
    if stuck.any():
        i = int(np.flatnonzero(stuck)[0])
        raise ValueError(f"the start has vertex {int(prob.wall_vertex[i])} through wall "
                         f"{surface.constraints[prob.wall_constraint[i]].name!r} (value "
                         f"{c[i]:.3e}), and its other constraints keep it from being projected "
                         "onto it")
    start = movable & (c <= ON_WALL * size)
    coords = project_onto_walls(prob, coords, start & (c < 0))
    line = contact_line_pairs(prob, coords)
    pairs = list(zip(prob.wall_vertex.tolist(), prob.wall_constraint.tolist()))
    active = {pairs[i] for i in np.flatnonzero(start)}
    seen = {frozenset(active)}
    nit, out, nu = 0, None, nu_b
    opts = kw.pop("options", None) or SolverOptions()
    budget = min(ROUND_ITERATIONS, opts.max_iter)
    for _ in range(MAX_ROUNDS):
        prob = surface_problem(surface, active_walls=active)
        is_active = np.array([p in active for p in pairs], bool)
        free_pairs = movable & ~is_active

        def through_walls(x, prob=prob, free_pairs=free_pairs):
            return free_pairs & (prob.wall_values(x)[0] < -WALL_TOL * _size(x))

        out = tangential.run(prob, coords, nu, history=history, level=level,
                             options=replace(opts, max_iter=budget),
                             stop_if=lambda x: bool(through_walls(x).any()), **kw)
        nit += out.nit
        hit = through_walls(out.coords)
        if not out.converged and hit.any():
            # a step carried vertices through their walls: onto them, held, and on
            coords = project_onto_walls(prob, out.coords, hit)
            active |= {pairs[i] for i in np.flatnonzero(hit)}
            seen.add(frozenset(active))
            continue
        if not out.converged:
            pull = (_pulling(prob, out, is_active & ~line) if out.lin is not None
                    else np.zeros(len(pairs), bool))
            if not pull.any() and out.status == MAX_ITER and budget < opts.max_iter:
                budget = opts.max_iter        # the active set holds: the full budget
                coords = out.coords
                continue
            if not pull.any():
                return prob, replace(out, nit=nit, problems=out.problems + (
                    f"with {len(active)} of {prob.n_walls} wall pairs active",))
            # a solve that did not converge with walls that pull: release them, go on from
            # its last iterate
            active -= {pairs[i] for i in np.flatnonzero(pull)}
            coords = out.coords
            key = frozenset(active)
            if key in seen:
                return prob, replace(out, nit=nit, problems=out.problems + (
                    f"the walls' active set cycles ({len(active)} of {prob.n_walls} pairs "
                    "active)",))
            seen.add(key)
            continue
        coords, nu = out.coords, out.nu_b
        size = _size(coords)
        c, _ = prob.wall_values(coords)
        through = ~is_active & (c < -WALL_TOL * size)
        stuck = through & ~movable
        if stuck.any():
            i = int(np.flatnonzero(stuck)[0])
            return prob, replace(out, nit=nit, status=INADMISSIBLE, problems=out.problems + (
                f"vertex {int(prob.wall_vertex[i])} is through wall "
                f"{surface.constraints[prob.wall_constraint[i]].name!r} (value "
                f"{c[i]:.3e}) and cannot be held on it (its other constraints fix that "
                "direction)",))
        through &= movable
        if through.any():
            coords = project_onto_walls(prob, coords, through)
            active |= {pairs[i] for i in np.flatnonzero(through)}
        else:
            pull = _pulling(prob, out, is_active & ~line)
            if not pull.any():
                return prob, replace(out, nit=nit)
            active -= {pairs[i] for i in np.flatnonzero(pull)}
        key = frozenset(active)
        if key in seen:
            return prob, replace(out, nit=nit, status=MAX_ITER, problems=out.problems + (
                f"the walls' active set cycles ({len(active)} of {prob.n_walls} pairs active)",))
        seen.add(key)
    return prob, replace(out, nit=nit, status=MAX_ITER, problems=out.problems + (
        f"the walls' active set did not settle in {MAX_ROUNDS} rounds",))


__all__ = ["run", "contact_forces", "project_onto_walls", "WALL_TOL", "MU_FLOOR"]
