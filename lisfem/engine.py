"""The engine behind Surface Evolver's command language: lisfem operations on a mutable state.

:func:`lisfem.fe.execute` runs parsed ``.fe`` commands against an engine; :class:`Engine` is
lisfem's real one. It holds the current :class:`~lisfem.scene.Scene` (scenes are immutable; every
operation replaces it) and the last pressures, and maps the commands onto lisfem:

``g n``
    **lisfem uses Newton's method for** ``g``: up to ``n`` Newton/KKT iterations on the current
    mesh (:func:`lisfem.solver.newton`, with its line search and Levenberg shift), stopping early
    at convergence. Surface Evolver's ``g`` is a gradient-descent step, so ``g 10`` in lisfem
    usually reaches the discrete equilibrium that takes Surface Evolver hundreds of steps; the
    equilibrium itself is the same discrete problem.
``hessian``
    One Newton step (lisfem's globalised step; near the solution a full Newton step).
``hessian_seek [s]``
    One Newton step with a line search (lisfem's Newton step always has one; ``s`` is ignored).
``r``
    Split every edge (except ``NO_REFINE`` edges) at a new vertex. Vertex and edge indices are
    stable: edge ``k`` keeps its tail half, the head half and the new vertex are appended. The new
    vertex inherits its edge's constraints (and is projected onto them) and ``FIXED`` flag, as in
    Surface Evolver; a new vertex on a constraint also joins that constraint's ``ENERGY`` term. A
    free new vertex is placed on the circle through its edge and the neighbouring vertices along
    the curve (so refining a converged arc does not disturb it); a constrained or fixed one at the
    chord midpoint (then projected), as Surface Evolver does.
``l len`` / ``t len``
    Split every edge longer than ``len`` once / delete edges shorter than ``len`` by merging a
    plain end vertex (degree 2, free, on no constraint, no landmark or point term, both edges
    alike) into the other end; edges that cannot be deleted that way are kept.
``V``
    Vertex averaging: every plain vertex moves along the chord of its two neighbours to the
    projection of their midpoint (a tangential redistribution: it keeps a 2D body's area exactly
    and the curve's shape to second order). Surface Evolver's ``V`` also smooths normally.
``u``
    A no-op (equiangulation is inoperative in the string model, as in Surface Evolver).
``v``, ``print``, ``printf``
    Volumes, targets and pressures (the executor prints them).

Pressures are the Lagrange multipliers of the last Newton solve (``P = dE*/dV``, Surface
Evolver's convention); 0 before the first one, as Surface Evolver reports.

The per-edge attributes the reader records in ``scene.metadata`` (``edge_constraints``,
``edge_fixed``, ``edge_no_refine``) are kept aligned with the edges by every operation here. After
a coarse-to-fine :meth:`Engine.solve` (whose mesh operations rebuild edges chain by chain) they are
re-derived chain by chain.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from lisfem.mesh import _arc_midpoint, _signed_curvature
from lisfem.scene import Scene

log = logging.getLogger(__name__)

EDGE_META = ("edge_constraints", "edge_fixed", "edge_no_refine")
_EDGE_DEFAULT = {"edge_constraints": (), "edge_fixed": False, "edge_no_refine": False}


# --- per-edge metadata ----------------------------------------------------------------------

def edge_meta(scene: Scene) -> dict:
    """The per-edge attribute lists of a scene (defaults where the metadata has none)."""
    m = scene.metadata
    out = {}
    for key in EDGE_META:
        vals = m.get(key)
        if vals is None or len(vals) != scene.n_edges:
            vals = [_EDGE_DEFAULT[key]] * scene.n_edges
        out[key] = [tuple(v) if key == "edge_constraints" else bool(v) for v in vals]
    return out


def _with_edge_meta(scene: Scene, meta: dict, **changes) -> Scene:
    md = dict(scene.metadata)
    for key in EDGE_META:
        md[key] = tuple(meta[key])
    return replace(scene, metadata=md, **changes)


def _extend_vertex_meta(md: dict, n_old: int, n_new: int) -> dict:
    out = dict(md)
    for k, v in md.items():
        if k.startswith("vertex_attribute.") and isinstance(v, tuple) and len(v) == n_old:
            out[k] = v + ((),) * (n_new - n_old)
    return out


# --- geometry helpers (the arc midpoint is mesh.py's, so `r` here and mesh.refine agree) ----

def _formula_value_and_grad(f, p):
    vg = getattr(f, "value_and_grad", None)
    if vg is not None:
        g, dg = vg(float(p[0]), float(p[1]))
        return float(g), np.asarray(dg, dtype=float)
    import jax
    import jax.numpy as jnp
    val, grad = jax.value_and_grad(lambda q: f(q[0], q[1]))(jnp.asarray(p, dtype=jnp.float64))
    return float(val), np.asarray(grad, dtype=float)


def project(point, levelsets, scale: float = 1.0):
    """Project a point onto the intersection of level sets (Newton along the gradients)."""
    p = np.array(point, dtype=float)
    for _ in range(50):
        vals, jac = zip(*(_formula_value_and_grad(ls.formula, p) for ls in levelsets))
        vals, jac = np.array(vals), np.array(jac)
        if np.max(np.abs(vals)) <= 1e-15 * max(scale, 1.0):
            break
        try:
            p = p - jac.T @ np.linalg.solve(jac @ jac.T, vals)
        except np.linalg.LinAlgError:
            break
    return p


def _plain_vertices(scene: Scene) -> np.ndarray:
    """Vertices that averaging and edge deletion may move or remove."""
    n = scene.n_vertices
    deg = scene.vertex_degree()
    plain = (deg == 2) & ~scene.fixed
    plain &= np.array([not scene.equality_constraints(v) for v in range(n)], dtype=bool)
    for pt in scene.point_terms:
        plain[list(pt.vertices)] = False
    for v in scene.landmarks.values():
        plain[v] = False
    return plain if n else np.zeros(0, bool)


def _incidence(scene: Scene):
    inc = [[] for _ in range(scene.n_vertices)]
    for e, (a, b) in enumerate(scene.edges):
        inc[a].append(e)
        inc[b].append(e)
    return inc


def _body_signs(scene: Scene) -> list:
    """For each edge, {body index: summed sign}."""
    out = [dict() for _ in range(scene.n_edges)]
    for j, b in enumerate(scene.bodies):
        for k, s in zip(b.edges, b.signs):
            out[k][j] = out[k].get(j, 0) + s
    return out


# --- mesh operations with stable indices ----------------------------------------------------

def split_edges(scene: Scene, which=None) -> Scene:
    """Split the marked edges (all by default) at new vertices, Surface Evolver style.

    See the module docstring (``r``) for placement and inheritance. Returns a new scene whose
    first ``n_vertices`` vertices and first ``n_edges`` edges are the old ones (edge ``k`` now
    ends at its new vertex).
    """
    meta = edge_meta(scene)
    E = scene.n_edges
    which = np.ones(E, bool) if which is None else np.asarray(which, bool).copy()
    which &= ~np.array(meta["edge_no_refine"], dtype=bool)
    if not which.any():
        return scene
    V = np.asarray(scene.vertices)
    edges = [list(map(int, e)) for e in scene.edges]
    inc = _incidence(scene)
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    verts = [p for p in V]
    fixed = list(scene.fixed)
    vcons = list(scene.vertex_constraints)
    tens = list(scene.tensions)
    iface = list(scene.edge_interface)
    body_edges = [list(b.edges) for b in scene.bodies]
    body_signs = [list(b.signs) for b in scene.bodies]
    bsigns = _body_signs(scene)
    energy_terms = {pt.name: i for i, pt in enumerate(scene.point_terms) if pt.body is None}
    points = [list(pt.vertices) for pt in scene.point_terms]
    weights = [list(pt.weights) for pt in scene.point_terms]

    def alike(e1, e2):
        return (scene.tensions[e1] == scene.tensions[e2]
                and scene.edge_interface[e1] == scene.edge_interface[e2])

    def neighbour(v, e):
        """The vertex before v along a smooth curve through edge e, or None."""
        others = [f for f in inc[v] if f != e]
        if len(others) != 1 or not alike(e, others[0]):
            return None
        a, b = scene.edges[others[0]]
        return int(b if a == v else a)

    for e in np.flatnonzero(which):
        a, b = (int(i) for i in scene.edges[e])
        pa, pb = V[a], V[b]
        cons = tuple(meta["edge_constraints"][e])
        on = [scene.constraints[c] for c in cons if not scene.constraints[c].one_sided]
        efixed = meta["edge_fixed"][e]
        if on or efixed:
            p = 0.5 * (pa + pb)
            if on:
                p = project(p, on, size)
        else:
            ks = []
            pv = neighbour(a, e)
            if pv is not None:
                ks.append(_signed_curvature(V[pv], pa, pb))
            nx = neighbour(b, e)
            if nx is not None:
                ks.append(_signed_curvature(pa, pb, V[nx]))
            p = _arc_midpoint(pa, pb, float(np.mean(ks)) if ks else 0.0)
        # a wall of the edge holds the new vertex only where the arc would cross it
        crossed = [lv for lv in (scene.constraints[c] for c in cons) if lv.one_sided
                   and lv.side * _formula_value_and_grad(lv.formula, p)[0] < 0]
        if crossed:
            p = project(p, crossed + on, size)
        k = len(verts)
        verts.append(p)
        fixed.append(bool(efixed))
        vcons.append(cons)
        for c in cons:
            name = scene.constraints[c].name + ".energy"
            if name in energy_terms:
                i = energy_terms[name]
                points[i].append(k)
                weights[i].append(1.0)
        new_e = len(edges)
        edges[e] = [a, k]
        edges.append([k, b])
        tens.append(scene.tensions[e])
        iface.append(scene.edge_interface[e])
        for key in EDGE_META:
            meta[key].append(meta[key][e])
        for j, s in bsigns[e].items():
            if s:
                body_edges[j].append(new_e)
                body_signs[j].append(int(np.sign(s)))
    bodies = tuple(replace(b, edges=tuple(body_edges[j]), signs=tuple(body_signs[j]))
                   for j, b in enumerate(scene.bodies))
    pts = tuple(replace(pt, vertices=tuple(points[i]), weights=tuple(weights[i]))
                for i, pt in enumerate(scene.point_terms))
    md = _extend_vertex_meta(scene.metadata, scene.n_vertices, len(verts))
    out = replace(scene, vertices=np.array(verts), edges=np.array(edges, dtype=np.int64),
                  tensions=np.array(tens), fixed=np.array(fixed, bool),
                  vertex_constraints=tuple(vcons), bodies=bodies, point_terms=pts,
                  edge_interface=np.array(iface), metadata=md)
    return _with_edge_meta(out, meta)


def _compact(scene: Scene, meta: dict, keep_v: np.ndarray, keep_e: np.ndarray, edges) -> Scene:
    """Drop vertices/edges not kept and renumber everything that refers to them."""
    vmap = -np.ones(scene.n_vertices, dtype=np.int64)
    vmap[keep_v] = np.arange(int(keep_v.sum()))
    emap = -np.ones(scene.n_edges, dtype=np.int64)
    emap[keep_e] = np.arange(int(keep_e.sum()))
    new_edges = vmap[np.asarray(edges, dtype=np.int64)[keep_e]]
    bodies = []
    for b in scene.bodies:
        pairs = [(int(emap[k]), s) for k, s in zip(b.edges, b.signs) if emap[k] >= 0]
        bodies.append(replace(b, edges=tuple(p[0] for p in pairs),
                              signs=tuple(p[1] for p in pairs)))
    pts = tuple(replace(pt, vertices=tuple(int(vmap[v]) for v in pt.vertices))
                for pt in scene.point_terms)
    md = dict(scene.metadata)
    for k, v in scene.metadata.items():
        if k.startswith("vertex_attribute.") and isinstance(v, tuple) and len(v) == len(vmap):
            md[k] = tuple(x for x, keep in zip(v, keep_v) if keep)
    for key in EDGE_META:
        meta[key] = [x for x, keep in zip(meta[key], keep_e) if keep]
    out = replace(scene, vertices=np.asarray(scene.vertices)[keep_v], edges=new_edges,
                  tensions=np.asarray(scene.tensions)[keep_e],
                  fixed=np.asarray(scene.fixed)[keep_v],
                  vertex_constraints=tuple(c for c, k in zip(scene.vertex_constraints, keep_v)
                                           if k),
                  bodies=tuple(bodies), point_terms=pts,
                  edge_interface=np.asarray(scene.edge_interface)[keep_e],
                  landmarks={k: int(vmap[v]) for k, v in scene.landmarks.items()}, metadata=md)
    return _with_edge_meta(out, meta)


def delete_short_edges(scene: Scene, length: float) -> Scene:
    """Surface Evolver's ``t length``: delete edges shorter than ``length`` where possible."""
    while True:
        V = np.asarray(scene.vertices)
        E = scene.edges
        if not len(E):
            return scene
        L = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
        meta = edge_meta(scene)
        plain = _plain_vertices(scene)
        inc = _incidence(scene)
        bsigns = _body_signs(scene)
        used = np.zeros(scene.n_vertices, bool)
        keep_v = np.ones(scene.n_vertices, bool)
        keep_e = np.ones(scene.n_edges, bool)
        edges = np.array(E)
        for e in np.argsort(L, kind="stable"):
            if L[e] >= length:
                break
            if meta["edge_fixed"][e]:
                continue
            a, b = (int(i) for i in E[e])
            if used[a] or used[b]:
                continue
            for gone, kept in ((b, a), (a, b)):
                if not plain[gone]:
                    continue
                (other,) = [f for f in inc[gone] if f != e]
                if (scene.tensions[other] != scene.tensions[e]
                        or scene.edge_interface[other] != scene.edge_interface[e]
                        or meta["edge_fixed"][other] != meta["edge_fixed"][e]
                        or meta["edge_constraints"][other] != meta["edge_constraints"][e]
                        or set(bsigns[other]) != set(bsigns[e])):
                    continue
                if kept in edges[other]:      # would close a two-edge loop
                    continue
                edges[other] = [kept if v == gone else v for v in edges[other]]
                keep_v[gone] = False
                keep_e[e] = False
                used[[a, b]] = True
                for v in edges[other]:
                    used[v] = True
                break
        if keep_e.all():
            return scene
        scene = _compact(scene, meta, keep_v, keep_e, edges)


def average_vertices(scene: Scene) -> Scene:
    """Surface Evolver's ``V`` in lisfem: tangential vertex averaging (module docstring)."""
    plain = _plain_vertices(scene)
    if not plain.any():
        return scene
    V = np.asarray(scene.vertices)
    inc = _incidence(scene)
    new = V.copy()
    for v in np.flatnonzero(plain):
        e1, e2 = inc[v]
        if (scene.tensions[e1] != scene.tensions[e2]
                or scene.edge_interface[e1] != scene.edge_interface[e2]):
            continue
        n1 = [int(u) for u in scene.edges[e1] if u != v][0]
        n2 = [int(u) for u in scene.edges[e2] if u != v][0]
        t = V[n2] - V[n1]
        L = np.linalg.norm(t)
        if L == 0:
            continue
        t /= L
        new[v] = V[v] + ((0.5 * (V[n1] + V[n2]) - V[v]) @ t) * t
    if scene.model == "axisymmetric":
        new[:, 0] = np.maximum(new[:, 0], 0.0)
    return scene.with_vertices(new)


def remap_edge_meta(before: Scene, after: Scene) -> Scene:
    """Re-derive the per-edge metadata of ``after``, a chain-by-chain rebuild of ``before``.

    :mod:`lisfem.mesh` rebuilds chain ``i`` of ``before`` as chain ``i`` of ``after`` with the
    attributes of its first edge; the per-edge metadata follows the same rule.
    """
    meta = edge_meta(before)
    if all(not any(meta[k]) for k in EDGE_META):
        return _with_edge_meta(after, {k: [_EDGE_DEFAULT[k]] * after.n_edges
                                       for k in EDGE_META})
    from lisfem.mesh import chains
    new = {k: [_EDGE_DEFAULT[k]] * after.n_edges for k in EDGE_META}
    old_chains, new_chains = chains(before), chains(after)
    if len(old_chains) != len(new_chains):
        log.warning("edge attributes could not be carried through the mesh rebuild")
        return _with_edge_meta(after, new)
    for co, cn in zip(old_chains, new_chains):
        for e in cn.edges:
            for k in EDGE_META:
                new[k][e] = meta[k][co.edges[0]]
    return _with_edge_meta(after, new)


# --- the engine -----------------------------------------------------------------------------

class Engine:
    """Surface Evolver's commands on a lisfem scene (see the module docstring).

    ``scene``      the current mesh (replaced by every operation)
    ``pressures``  body name -> pressure of the last solve (0 before any)
    ``solution``   the last :class:`~lisfem.solver.Solution` (None before any solve)
    ``nit``        Newton iterations done so far
    ``progress``   optional callable ``progress(text)`` told about each operation (the CLI's
                   terminal display)
    """

    def __init__(self, scene: Scene, *, progress=None):
        self.scene = scene
        self.pressures = {b.name: (0.0 if b.pressure is None else float(b.pressure))
                          for b in scene.bodies}
        self.solution = None
        self.nit = 0
        self.progress = progress
        self.toggles: dict = {}
        self.parameters: dict = {}
        self._values = None

    # -- state ------------------------------------------------------------------------------
    def _set_scene(self, scene: Scene):
        self.scene = scene
        self._values = None

    def _tell(self, text: str):
        log.debug(text)
        if self.progress is not None:
            self.progress(text)

    def _evaluate(self):
        if self._values is None:
            from lisfem.assembly import evaluate
            self._values = evaluate(self.scene)
        return self._values

    def _adopt(self, sol):
        self.solution = sol
        self.nit += sol.nit
        self.pressures.update({k: float(v) for k, v in sol.pressures.items()})
        self._set_scene(sol.scene)
        self._values = (float(sol.energy), dict(sol.volumes))
        if not sol.success and sol.status != 1:   # 1 = iteration limit: normal for "g n"
            log.warning("Newton iterations stopped: %s", sol.message)

    # -- protocol -------------------------------------------------------------------------
    def iterate(self, n: int = 1):
        """``g n``: up to ``n`` Newton iterations (stops early at convergence)."""
        if n <= 0 or not self.scene.n_vertices:
            return
        from lisfem.solver import newton
        self._tell(f"g {n}: Newton on {self.scene.n_vertices} vertices")
        sol = newton(self.scene, max_iter=int(n), pressures=self._seed(), check_stability=False,
                     spacing=False)   # every coordinate free, as SE with hessian_normal off
        self._adopt(sol)

    def _seed(self):
        return None if self.solution is None else dict(self.pressures)

    def hessian(self):
        """``hessian``: one Newton step."""
        self.iterate(1)

    def hessian_seek(self, scale=None):
        """``hessian_seek``: one Newton step with a line search (lisfem's step always has one)."""
        self.iterate(1)

    def refine(self):
        self._tell("r")
        self._set_scene(split_edges(self.scene))

    def refine_long(self, length: float):
        V = np.asarray(self.scene.vertices)
        E = self.scene.edges
        L = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
        self._set_scene(split_edges(self.scene, L > length))

    def delete_short(self, length: float):
        self._set_scene(delete_short_edges(self.scene, length))

    def average(self):
        self._set_scene(average_vertices(self.scene))

    def equiangulate(self):
        """``u``: inoperative in the string model."""

    def recalc(self):
        self._values = None

    def toggle(self, name, state):
        self.toggles[name] = state
        log.info("toggle %s %s has no effect in lisfem", name, "on" if state else "off")

    def set_parameter(self, name, value):
        self.parameters[name] = value

    @property
    def total_energy(self) -> float:
        return float(self._evaluate()[0])

    @property
    def vertex_count(self) -> int:
        return self.scene.n_vertices

    @property
    def edge_count(self) -> int:
        return self.scene.n_edges

    @property
    def total_length(self) -> float:
        V = np.asarray(self.scene.vertices)
        E = self.scene.edges
        return float(np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1).sum())

    def volume(self, body: str) -> float:
        return float(self._evaluate()[1][body])

    def pressure(self, body: str) -> float:
        return float(self.pressures.get(body, 0.0))

    def target(self, body: str) -> float | None:
        """The body's target volume (None for a body with a prescribed pressure)."""
        b = self.scene.body(body)
        return None if b.pressure is not None else float(b.target)

    def set_target(self, body: str, value: float):
        """``set body[n] target v``: a prescribed-pressure body becomes a fixed-volume one."""
        b = self.scene.body(body)
        if b.pressure is not None:
            self._set_scene(replace(self.scene, bodies=tuple(
                replace(x, pressure=None) if x.name == body else x for x in self.scene.bodies)))
        self._set_scene(self.scene.with_targets({body: float(value)}))

    # -- lisfem's default ---------------------------------------------------------------------
    def refine_to(self, resolution: int):
        """Refine (on circles) every refinable chain to at least ``resolution`` edges.

        Chains whose edges carry (two-sided) constraints, ``FIXED`` or ``NO_REFINE`` are left alone, so their
        attributes never need inheriting; each step at most doubles a chain (longest edges first).
        """
        from lisfem.mesh import chains, refine
        lvs = self.scene.constraints

        def on_level_set(cons):      # walls do not pin an edge: its new vertices inherit them
            return any(not lvs[c].one_sided for c in cons)

        while True:
            meta = edge_meta(self.scene)
            counts, grow = [], False
            for ch in chains(self.scene):
                ne = len(ch.edges)
                special = any(on_level_set(meta["edge_constraints"][e]) or meta["edge_fixed"][e]
                              or meta["edge_no_refine"][e] for e in ch.edges)
                target = ne if special else min(2 * ne, max(ne, int(resolution)))
                grow |= target > ne
                counts.append(target)
            if not grow:
                return
            before = self.scene
            self._set_scene(remap_edge_meta(before, refine(before, counts)))

    def solve(self, *, resolution: int | None = None, **kw):
        """lisfem's default: refine to ``resolution`` edges per chain (if given), then minimise
        coarse to fine (:func:`lisfem.solver.minimize`, which retries from a finer coarse level
        by itself if a level fails) on that mesh."""
        from lisfem.solver import minimize
        if resolution:
            self.refine_to(resolution)
        before = self.scene
        self._tell(f"solving coarse to fine, {before.n_vertices} vertices")
        sol = minimize(before, **kw)
        self.solution = None
        self._adopt(sol)
        self._set_scene(remap_edge_meta(before, sol.scene))
        self._values = (float(sol.energy), dict(sol.volumes))
        return sol
