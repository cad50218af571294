"""Mesh control for the surface model: Surface Evolver's ``r``, ``u``, ``V``, ``t`` on a
:class:`~lisfem.model.surface.Surface`, and quality measures.

Pure NumPy operations on the topology arrays (no library: trimesh and the like do not carry
constraints, fixed flags, interfaces or bodies, which is the hard part; the rest is short).
Every operation returns a new :class:`Surface` carrying every field: facet tension, interface,
fixed and ``no_refine`` flags, bodies' facet lists and signs, vertex and edge constraints,
landmarks. New vertices, edges and facets are appended, so the indices of the old ones (and
landmarks) stay valid, except where an operation removes elements (:func:`delete_short_edges`
renumbers and remaps landmarks).

- :func:`refine` (``r``): every edge split at its midpoint, facets 1 -> 4 (or 2 or 3 where
  edges are ``no_refine`` or not selected), midpoints projected onto their edge's constraints;
- :func:`equiangulate` (``u``): edge flips towards the Delaunay criterion;
- :func:`average_vertices` (``V``): volume-keeping tangential smoothing of free vertices;
- :func:`delete_short_edges` (``t``): edge collapses that keep a valid manifold surface;
- :func:`project_points`: Newton projection onto the constraints' level sets (JAX gradients);
- quality: :func:`facet_angles`, :func:`min_angle_deg`, :func:`facet_quality`,
  :func:`edge_length_stats`, :func:`euler_characteristic`.

Lengths are in the surface's units, angles in radians unless the name says ``deg``.
"""

from __future__ import annotations

import weakref
from dataclasses import replace

import numpy as np

from lisfem.model.surface import Surface

# --- projection onto constraints --------------------------------------------------------------

_KERNELS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()

#: Newton stops when every constraint's distance estimate ``|f| / |grad f|`` is below this
#: fraction of the surface's size (bounding-box diagonal).
PROJECTION_TOL = 1e-13


def _kernel(constraint):
    """The jitted batched ``(values, gradients)`` of one constraint's formula (cached per
    constraint object): ``(n, 3) -> ((n,), (n, 3))``."""
    k = _KERNELS.get(constraint)
    if k is None:
        from lisfem.runtime.kernels import jax, jnp

        def f(q):
            return constraint.formula(q[0], q[1], q[2], jnp)

        k = jax.jit(jax.vmap(jax.value_and_grad(f)))
        _KERNELS[constraint] = k
    return k


def constraint_values(constraint, points):
    """``formula`` and its gradient (by ``jax.grad``) at ``points`` (n, 3): ((n,), (n, 3))."""
    from lisfem.runtime.kernels import jnp
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(pts):
        return np.zeros(0), np.zeros((0, 3))
    val, grad = _kernel(constraint)(jnp.asarray(pts))
    return np.asarray(val, dtype=np.float64), np.asarray(grad, dtype=np.float64)


def project_points(surface: Surface, points, constraint_sets, what=None, max_iter: int = 50):
    """Move each point onto the level sets of its constraints by least-norm Newton steps.

    ``constraint_sets[i]`` is a tuple of indices into ``surface.constraints``. Equalities
    (``side == 0``) are always enforced; a wall (``side = +-1``) only where the point starts on
    its wrong side (``side * f < 0``), as Surface Evolver does. Gradients are exact (``jax.grad``
    of the formula). Newton stops when every ``|f| / |grad f|`` (the distance to the level set,
    to first order) is below :data:`PROJECTION_TOL` times the surface's size, then takes one
    more step (quadratic convergence takes that to round-off); a point where that
    is not reached in ``max_iter`` steps, where a value is not finite or the gradients are
    dependent raises ``ValueError`` naming ``what[i]`` (e.g. "midpoint of edge 7") and the
    constraints. Returns the (n, 3) projected points."""
    pts = np.array(points, dtype=np.float64).reshape(-1, 3)
    cons = surface.constraints
    what = what if what is not None else [f"point {i}" for i in range(len(pts))]
    lo, hi = surface.vertices.min(axis=0), surface.vertices.max(axis=0)
    tol = PROJECTION_TOL * max(float(np.linalg.norm(hi - lo)), np.finfo(float).tiny)
    # the active set of each point: its equalities and the walls it violates
    active = [[c for c in cs if cons[c].side == 0] for cs in constraint_sets]
    walls = sorted({c for cs in constraint_sets for c in cs if cons[c].side != 0})
    for c in walls:
        idx = [i for i, cs in enumerate(constraint_sets) if c in cs]
        val, _ = constraint_values(cons[c], pts[idx])
        for i, v in zip(idx, val):
            if not np.isfinite(v):
                raise ValueError(f"{what[i]}: constraint {cons[c].name!r} is not finite there")
            if cons[c].side * v < 0:
                active[i].append(c)
    groups: dict = {}
    for i, a in enumerate(active):
        if a:
            groups.setdefault(tuple(sorted(a)), []).append(i)
    for key, idx in groups.items():
        idx = np.asarray(idx)
        p = pts[idx]
        names = ", ".join(repr(cons[c].name) for c in key)
        polished = False
        for it in range(max_iter + 1):
            vals, grads = zip(*(constraint_values(cons[c], p) for c in key))
            f = np.stack(vals, axis=1)                      # (n, k)
            J = np.stack(grads, axis=1)                     # (n, k, 3)
            bad = ~(np.all(np.isfinite(f), axis=1) & np.all(np.isfinite(J), axis=(1, 2)))
            if bad.any():
                i = int(idx[np.flatnonzero(bad)[0]])
                raise ValueError(f"{what[i]}: constraint(s) {names} not finite at "
                                 f"{pts[i].tolist()}")
            g = np.linalg.norm(J, axis=2)
            with np.errstate(divide="ignore", invalid="ignore"):
                dist = np.where(f == 0, 0.0, np.abs(f) / g)
            if polished:
                break
            if np.all(dist <= tol):
                polished = True       # one more step: Newton's last step reaches round-off
            elif it == max_iter:
                i = int(idx[np.argmax(np.max(dist, axis=1))])
                raise ValueError(f"{what[i]}: projection onto constraint(s) {names} did not "
                                 f"converge in {max_iter} Newton steps")
            JJ = np.einsum("nki,nli->nkl", J, J)
            with np.errstate(all="ignore"):
                det_ok = np.linalg.cond(JJ) < 1e14
            if not det_ok.all():
                i = int(idx[np.flatnonzero(~det_ok)[0]])
                raise ValueError(f"{what[i]}: the gradients of constraint(s) {names} vanish or "
                                 "are dependent; cannot project onto them")
            lam = np.linalg.solve(JJ, f[..., None])[..., 0]
            p = p - np.einsum("nki,nk->ni", J, lam)
        pts[idx] = p
    return pts


def _user_projection(surface, points, constraint_sets, what, project):
    out = np.array(points, dtype=np.float64)
    for i, cs in enumerate(constraint_sets):
        if cs:
            q = np.asarray(project(out[i].copy(), tuple(cs)), dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(q)):
                raise ValueError(f"{what[i]}: the projection returned a non-finite point")
            out[i] = q
    return out


# --- refine (Surface Evolver's r) -------------------------------------------------------------


def refine(surface: Surface, project=None, edges=None) -> Surface:
    """Surface Evolver's ``r``: split edges at their midpoints and each facet into 4.

    Parameters
    ----------
    surface : Surface
    project : callable, optional
        ``project(point, constraint_indices) -> point`` moves a midpoint onto its constraints;
        default :func:`project_points` (Newton onto the level sets, walls only when violated).
    edges : array of int or bool mask, optional
        Split only these edges (``re := {refine edges where ...}``); default every edge.

    Returns the refined Surface. An edge is split unless it is ``no_refine``; old edge ``e``
    becomes its tail half and its head half is appended, with the edge's constraints, ``fixed``
    and ``no_refine``. The midpoint vertex (appended, in the order of the split edges) gets the
    edge's constraints (and is projected onto them) and is fixed when the edge is. A facet whose
    three edges are split becomes four: its corner at vertex 0 keeps the facet's index, the
    other two corners and the centre facet are appended. Where only some of a facet's edges are
    split (``no_refine`` edges, a selection) it is split as far as it can be, as Surface Evolver
    does: one split edge gives two facets (the new edge from the midpoint to the opposite
    vertex), two split edges give three (the corner between them, then the remaining
    quadrilateral cut by the diagonal from the first split edge's tail to the second one's
    midpoint, in loop order: a fixed rule, so that the mesh does not depend on round-off). The
    edges made inside a facet get the constraints shared by all three of the facet's edges (a
    facet whose whole boundary is on a constraint lies on it, and Surface Evolver gives a
    facet's constraints to the edges made inside it), so none for a facet with a free edge
    (Surface Evolver's rule for a facet on no constraint); they are fixed when the facet is and
    ``no_refine`` when it is. Children inherit the facet's tension, interface, fixed and
    ``no_refine`` flags and its place in every body with the same sign. Orientation is kept.
    """
    s = surface
    N, E, F = s.n_vertices, s.n_edges, s.n_facets
    split = ~s.edge_no_refine.copy()
    if edges is not None:
        sel = np.asarray(edges)
        mask = np.zeros(E, bool)
        if sel.dtype == bool:
            if sel.shape != (E,):
                raise ValueError(f"refine: the edge mask has shape {sel.shape}, not ({E},)")
            mask = sel.copy()
        else:
            sel = sel.astype(np.int64).ravel()
            if len(sel) and (sel.min() < 0 or sel.max() >= E):
                raise ValueError(f"refine: edge indices outside 0..{E - 1}")
            mask[sel] = True
        split &= mask
    sid = np.flatnonzero(split)
    ns = len(sid)
    mid_of = np.full(E, -1, np.int64)
    mid_of[sid] = N + np.arange(ns)
    half_of = np.full(E, -1, np.int64)
    half_of[sid] = E + np.arange(ns)

    # midpoints and their attributes
    ev = s.edges
    mids = 0.5 * (s.vertices[ev[sid, 0]] + s.vertices[ev[sid, 1]])
    mid_cons = [s.edge_constraints[e] for e in sid.tolist()]
    if any(mid_cons):
        what = [f"midpoint of edge {e}" for e in sid.tolist()]
        if project is None:
            mids = project_points(s, mids, mid_cons, what)
        else:
            mids = _user_projection(s, mids, mid_cons, what, project)

    new_edges = ev.copy()
    new_edges[sid, 1] = mid_of[sid]
    half_edges = np.stack([mid_of[sid], ev[sid, 1]], axis=1)
    e_cons = list(s.edge_constraints) + mid_cons
    e_fixed = np.concatenate([s.edge_fixed, s.edge_fixed[sid]])
    e_norefine = np.concatenate([s.edge_no_refine, s.edge_no_refine[sid]])

    fe, fsg = s.facet_edges, s.facet_signs
    fv = s.facet_vertices
    inner_edges: list = []        # (tail, head, parent facet)
    child_edges = fe.copy()
    child_signs = fsg.copy()
    extra_edges: list = []        # rows for appended facets
    extra_signs: list = []
    extra_parent: list = []

    def whole(f, k):
        return int(fe[f, k]), int(fsg[f, k])

    def first(f, k):              # v_k -> m_k
        e, sg = int(fe[f, k]), int(fsg[f, k])
        return (e if sg > 0 else int(half_of[e])), sg

    def second(f, k):             # m_k -> v_{k+1}
        e, sg = int(fe[f, k]), int(fsg[f, k])
        return (int(half_of[e]) if sg > 0 else e), sg

    def put(f, children):
        rows = [[c[0] for c in ch] for ch in children]
        sgs = [[c[1] for c in ch] for ch in children]
        child_edges[f], child_signs[f] = rows[0], sgs[0]
        for r, g in zip(rows[1:], sgs[1:]):
            extra_edges.append(r)
            extra_signs.append(g)
            extra_parent.append(f)

    nsplit = split[fe]
    # facets with all three edges split, at once: corners k = 0, 1, 2 and the centre
    full = np.flatnonzero(nsplit.all(axis=1))
    e3, s3 = fe[full], fsg[full]
    m3, h3 = mid_of[e3], half_of[e3]
    first3 = np.where(s3 > 0, e3, h3)
    second3 = np.where(s3 > 0, h3, e3)
    ii = E + ns + 3 * np.arange(len(full))[:, None] + np.arange(3)     # (m_k, m_k+1)
    block_edges = np.stack([m3, np.roll(m3, -1, axis=1)], axis=2).reshape(-1, 2)
    block_parent = np.repeat(full, 3)
    corner_e = np.stack([first3, np.roll(ii, 1, axis=1), np.roll(second3, 1, axis=1)], axis=2)
    corner_s = np.stack([s3, -np.ones_like(s3), np.roll(s3, 1, axis=1)], axis=2)  # (n, k, 3)
    child_edges[full], child_signs[full] = corner_e[:, 0], corner_s[:, 0]
    block_fe = np.concatenate([corner_e[:, 1:], ii[:, None, :]], axis=1).reshape(-1, 3)
    block_fs = np.concatenate([corner_s[:, 1:], np.ones_like(s3)[:, None, :]],
                              axis=1).reshape(-1, 3)
    n_block = len(block_edges)

    def inner(a, b, f):
        inner_edges.append((a, b, f))
        return E + ns + n_block + len(inner_edges) - 1

    partial = np.flatnonzero(nsplit.any(axis=1) & ~nsplit.all(axis=1))
    for f in partial.tolist():
        ks = np.flatnonzero(nsplit[f]).tolist()
        m = [int(mid_of[fe[f, k]]) for k in range(3)]
        if len(ks) == 1:
            k = ks[0]
            d = inner(m[k], int(fv[f, (k + 2) % 3]), f)
            children = [[first(f, k), (d, 1), whole(f, (k + 2) % 3)],
                        [second(f, k), whole(f, (k + 1) % 3), (d, -1)]]
        else:
            j = ({0, 1, 2} - set(ks)).pop()           # the unsplit edge
            k, k1 = (j + 1) % 3, (j + 2) % 3
            c = inner(m[k], m[k1], f)
            d = inner(int(fv[f, k]), m[k1], f)
            children = [[first(f, k), (c, 1), (d, -1)],
                        [second(f, k), first(f, k1), (c, -1)],
                        [(d, 1), second(f, k1), whole(f, j)]]
        put(f, children)

    in_arr = np.concatenate([block_edges, np.array([(a, b) for a, b, _ in inner_edges],
                                                   np.int64).reshape(-1, 2)])
    in_parent = np.concatenate([block_parent, np.array([p for _, _, p in inner_edges],
                                                       np.int64)])
    all_edges = np.concatenate([new_edges, half_edges, in_arr])
    if any(s.edge_constraints):
        common = {}
        for f in set(in_parent.tolist()):
            sets = [set(s.edge_constraints[e]) for e in fe[f].tolist()]
            common[f] = tuple(sorted(sets[0] & sets[1] & sets[2]))
        e_cons = e_cons + [common[f] for f in in_parent.tolist()]
    else:
        e_cons = e_cons + [()] * len(in_parent)
    e_fixed = np.concatenate([e_fixed, s.facet_fixed[in_parent]])
    e_norefine = np.concatenate([e_norefine, s.facet_no_refine[in_parent]])

    extra_edges = block_fe.tolist() + extra_edges
    extra_signs = block_fs.tolist() + extra_signs
    extra_parent = np.repeat(full, 3).tolist() + extra_parent
    parent = np.concatenate([np.arange(F), np.array(extra_parent, np.int64)])
    facet_edges = np.concatenate([child_edges, np.array(extra_edges, np.int64).reshape(-1, 3)])
    facet_signs = np.concatenate([child_signs, np.array(extra_signs, np.int64).reshape(-1, 3)])
    return replace(
        s,
        vertices=np.concatenate([s.vertices, mids]),
        edges=all_edges, facet_edges=facet_edges, facet_signs=facet_signs,
        fixed=np.concatenate([s.fixed, s.edge_fixed[sid]]),
        vertex_constraints=tuple(s.vertex_constraints) + tuple(mid_cons),
        edge_constraints=tuple(e_cons), edge_fixed=e_fixed, edge_no_refine=e_norefine,
        **_facet_fields(s, parent),
        bodies=_carry_bodies(s.bodies, parent, F))


def _facet_fields(s: Surface, parent) -> dict:
    """Per-facet fields of new facets taken from their parent facets (``parent[f']``)."""
    return {"facet_tension": s.facet_tension[parent], "facet_interface": s.facet_interface[parent],
            "facet_fixed": s.facet_fixed[parent], "facet_no_refine": s.facet_no_refine[parent]}


def _carry_bodies(bodies, parent, n_old):
    """Each body keeps its facets and gains every appended facet whose parent it holds, with
    the parent's sign."""
    children: dict = {}
    for fn in range(n_old, len(parent)):
        children.setdefault(int(parent[fn]), []).append(fn)
    out = []
    for b in bodies:
        facets, signs = list(b.facets), list(b.signs)
        for f, sg in zip(b.facets, b.signs):
            for c in children.get(f, ()):
                facets.append(c)
                signs.append(sg)
        out.append(replace(b, facets=tuple(facets), signs=tuple(signs)))
    return tuple(out)


# --- topology helpers and quality -------------------------------------------------------------


def euler_characteristic(surface: Surface) -> int:
    """V - E + F (2 for a closed sphere-like surface, 1 for a disc)."""
    return surface.n_vertices - surface.n_edges + surface.n_facets


def edge_facets(surface: Surface):
    """For each edge the list of ``(facet, slot)`` pairs that use it."""
    out = [[] for _ in range(surface.n_edges)]
    for f, row in enumerate(surface.facet_edges.tolist()):
        for k, e in enumerate(row):
            out[e].append((f, k))
    return out


def facet_angles(surface: Surface) -> np.ndarray:
    """(F, 3) interior angles (radians) of each facet at its vertices ``facet_vertices``."""
    p = surface.vertices[surface.facet_vertices]
    out = np.empty((surface.n_facets, 3))
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("fi,fi->f", a, b))
    return out


def min_angle_deg(surface: Surface) -> float:
    """The smallest interior angle of any facet, in degrees."""
    return float(np.degrees(facet_angles(surface).min())) if surface.n_facets else float("nan")


def facet_quality(surface: Surface) -> np.ndarray:
    """(F,) ``4 sqrt(3) A / (l0^2 + l1^2 + l2^2)``: 1 for an equilateral facet, 0 for a
    degenerate one."""
    p = surface.vertices[surface.facet_vertices]
    l2 = sum(np.sum((p[:, (k + 1) % 3] - p[:, k]) ** 2, axis=1) for k in range(3))
    return 4.0 * np.sqrt(3.0) * surface.facet_areas() / l2


def edge_lengths(surface: Surface) -> np.ndarray:
    """(E,) edge lengths."""
    v = surface.vertices
    return np.linalg.norm(v[surface.edges[:, 1]] - v[surface.edges[:, 0]], axis=1)


def edge_length_stats(surface: Surface) -> dict:
    """min, max, mean and the ratio max/min of the edge lengths."""
    ln = edge_lengths(surface)
    return {"min": float(ln.min()), "max": float(ln.max()), "mean": float(ln.mean()),
            "ratio": float(ln.max() / ln.min())}


__all__ = ["refine", "project_points", "constraint_values", "euler_characteristic",
           "edge_facets", "facet_angles", "min_angle_deg", "facet_quality", "edge_lengths",
           "edge_length_stats"]
