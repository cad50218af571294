"""Mesh control for the surface model: Surface Evolver's ``r``, ``u``, ``V``, ``t``, ``w``, ``K``
on a :class:`~lisfem.model.surface.Surface`, and quality measures.

Pure NumPy operations on the topology arrays (no library: trimesh and the like do not carry
constraints, fixed flags, interfaces or bodies, which is the hard part; the rest is short).
Every operation returns a new :class:`Surface` carrying every field: facet tension, interface,
fixed and ``no_refine`` flags, bodies' facet lists and signs, vertex and edge constraints,
landmarks. New vertices, edges and facets are appended, so the indices of the old ones (and
landmarks) stay valid, except where an operation removes elements (:func:`delete_short_edges`
and :func:`remove_thin_facets` renumber compactly and remap landmarks).

- :func:`refine` (``r``): every edge split at its midpoint, facets 1 -> 4 (or 2 or 3 where
  edges are ``no_refine`` or not selected), midpoints projected onto their edge's constraints,
  or put on their edge's parametric boundary (:func:`boundary_midpoints`);
- :func:`equiangulate` (``u``): edge flips towards the Delaunay criterion;
- :func:`average_vertices` (``V``): volume-keeping tangential smoothing of free vertices;
- :func:`delete_short_edges` (``t``), :func:`remove_thin_facets` (``w``): edge collapses that
  keep a valid manifold surface; :func:`refine_skinny` (``K``): long edges of skinny facets split;
- :func:`project_points`: Newton projection onto the constraints' level sets (JAX gradients);
- quality: :func:`facet_angles`, :func:`min_angle_deg`, :func:`facet_quality`,
  :func:`edge_length_stats`, :func:`euler_characteristic`, :func:`opposite_angle_sums`,
  :func:`delaunay_defects`.

Lengths are in the surface's units, angles in radians unless the name says ``deg``.
"""

from __future__ import annotations

import weakref
from dataclasses import replace
from types import SimpleNamespace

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
                if polished:
                    break             # on the level sets already; no step can improve it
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
    edge's constraints (and is projected onto them) and is fixed when the edge is; on an edge
    on a parametric boundary it is the curve's point at the mean parameter
    (:func:`boundary_midpoints`), on that boundary, and both halves are on it. A facet whose
    three edges are split becomes four: its corner at vertex 0 keeps the facet's index, the
    other two corners and the centre facet are appended. Where only some of a facet's edges are
    split (``no_refine`` edges, a selection) it is split as far as it can be, as Surface Evolver
    does: one split edge gives two facets (the new edge from the midpoint to the opposite
    vertex), two split edges give three (the corner between them, then the remaining
    quadrilateral cut by the diagonal from the midpoint of the split edge with the lower index
    to the vertex opposite that edge: Surface Evolver's choice, checked against it; a fixed
    rule, so the mesh does not depend on round-off). The edges made inside a facet get the
    constraints shared by all three of the facet's edges (a facet whose whole boundary is on a
    constraint lies on it, and Surface Evolver gives a facet's constraints to the edges made
    inside it), so none for a facet with a free edge (Surface Evolver's rule for a facet on no
    constraint); they are fixed when the facet is and ``no_refine`` when it is. Children inherit
    the facet's tension, interface, fixed and ``no_refine`` flags and its place in every body
    with the same sign. Orientation is kept.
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

    mid_b = s.edge_boundary[sid]
    mid_p = np.full(ns, np.nan)
    if np.any(mid_b >= 0):
        on = np.flatnonzero(mid_b >= 0)
        mids[on], mid_p[on] = boundary_midpoints(s, sid[on])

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
            if fe[f, k1] < fe[f, k]:
                # the diagonal from m_k1 (the lower edge's midpoint) to its opposite vertex v_k
                d = inner(int(fv[f, k]), m[k1], f)
                children = [[first(f, k), (c, 1), (d, -1)],
                            [second(f, k), first(f, k1), (c, -1)],
                            [(d, 1), second(f, k1), whole(f, j)]]
            else:
                # the diagonal from m_k to its opposite vertex v_j
                d = inner(m[k], int(fv[f, j]), f)
                children = [[first(f, k), (d, 1), whole(f, j)],
                            [second(f, k), first(f, k1), (c, -1)],
                            [(c, 1), second(f, k1), (d, -1)]]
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
        vertex_boundary=np.concatenate([s.vertex_boundary, mid_b]),
        vertex_parameter=np.concatenate([s.vertex_parameter, mid_p]),
        edge_boundary=np.concatenate([s.edge_boundary, mid_b,
                                      np.full(len(in_arr), -1, np.int64)]),
        **_facet_fields(s, parent),
        bodies=_carry_bodies(s.bodies, parent, F))


#: Gauss-Newton steps at most for a boundary midpoint's parameter where the mean parameter fails
BOUNDARY_NEWTON_STEPS = 60


def boundary_midpoints(surface: Surface, edges):
    """``(points (k, 3), parameters (k,))`` of the new vertices of the boundary edges ``edges``
    (each on ``surface.edge_boundary[e]``, both ends on that curve; a free edge's new vertex is
    free and slides on the curve, :mod:`lisfem.assembly.surface_boundary`).

    The new vertex is the curve's point at the **mean of the ends' parameters** (Surface
    Evolver's ``interp_bdry_param`` rule), checked: that point must lie within half the edge's
    length of the chord's midpoint. Where it does not, the parameters jump along the edge (a
    closed curve's parameter wrapping around, cat.fe's edge from ``5 pi/3`` to ``0``, whose mean
    ``5 pi/6`` is across the ring), and the parameter is instead the one of the curve's point
    nearest the chord's midpoint, by Gauss-Newton from the head's parameter (what Surface
    Evolver's default, extrapolation, does: it stops after a few steps, lisfem iterates to
    round-off; on cat.fe's rings, circles, both give the arc's midpoint, ``-pi/6``). A point
    that neither rule puts within half the edge's length raises ``ValueError`` naming the
    edge and the boundary."""
    s = surface
    edges = np.asarray(edges, dtype=np.int64).ravel()
    pts = np.zeros((len(edges), 3))
    params = np.zeros(len(edges))
    for i, e in enumerate(edges.tolist()):
        b = s.boundaries[int(s.edge_boundary[e])]
        a, h = (int(w) for w in s.edges[e])
        pa, ph = float(s.vertex_parameter[a]), float(s.vertex_parameter[h])
        chord = 0.5 * (s.vertices[a] + s.vertices[h])
        half = 0.5 * float(np.linalg.norm(s.vertices[h] - s.vertices[a]))
        p = 0.5 * (pa + ph)
        x = b.point(p)
        if not (np.all(np.isfinite(x)) and np.linalg.norm(x - chord) <= half):
            p = ph
            for _ in range(BOUNDARY_NEWTON_STEPS):
                xv, dx = (np.asarray(u, dtype=np.float64) for u in b.curve(p))
                dd = float(dx @ dx)
                if not (dd > 0 and np.all(np.isfinite(xv))):
                    break
                step = float(dx @ (chord - xv)) / dd
                p += step
                if abs(step) <= 4 * np.finfo(float).eps * max(1.0, abs(p)):
                    break
            x = b.point(p)
            if not (np.all(np.isfinite(x)) and np.linalg.norm(x - chord) <= half):
                raise ValueError(f"edge {e} on boundary {b.name!r}: no point of the curve near "
                                 f"the edge's midpoint (its ends' parameters {pa:g} and {ph:g})")
        pts[i], params[i] = x, p
    return pts, params


def refine_skinny(surface: Surface, min_angle_deg: float, project=None) -> Surface:
    """Surface Evolver's ``K``: split the longest edge of every facet whose smallest angle is
    below ``min_angle_deg`` (degrees) at its midpoint, by :func:`refine` with that selection
    (the facets on it are split 1 -> 2 or 1 -> 3; ``no_refine`` edges stay whole). Surface
    Evolver advises following it with :func:`delete_short_edges` and :func:`equiangulate`."""
    if not 0 < min_angle_deg < 60:
        raise ValueError(f"refine_skinny: min_angle_deg must be in (0, 60), not "
                         f"{min_angle_deg!r}")
    s = surface
    skinny = np.degrees(facet_angles(s).min(axis=1)) < min_angle_deg
    if not skinny.any():
        return s
    p = s.vertices[s.facet_vertices]
    sides = np.stack([np.linalg.norm(p[:, (k + 1) % 3] - p[:, k], axis=1) for k in range(3)],
                     axis=1)
    longest = s.facet_edges[np.arange(s.n_facets), np.argmax(sides, axis=1)]
    return refine(s, project=project, edges=np.unique(longest[skinny]))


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


# --- equiangulation (Surface Evolver's u) -------------------------------------------------------

#: an edge is flipped when its two opposite angles sum to more than pi + FLIP_TOL (radians): a
#: margin far above round-off, so that cocircular quadrilaterals (a regular grid's squares) are
#: left as they are whatever the last digits say.
FLIP_TOL = 1e-9


def _angle(p, a, b):
    """The angle at ``p`` between ``a - p`` and ``b - p`` (radians; robust near 0 and pi)."""
    u, w = a - p, b - p
    return float(np.arctan2(np.linalg.norm(np.cross(u, w)), np.dot(u, w)))


def equiangulate(surface: Surface, max_sweeps: int = 100):
    """Surface Evolver's ``u``: flip edges towards the Delaunay criterion until none flips.

    An edge is flipped (replaced by the other diagonal of its two facets' quadrilateral) when
    its two opposite angles sum to more than ``pi + FLIP_TOL`` and it is eligible: exactly two
    facets use it, in opposite directions; they have the same interface, tension, ``fixed`` and
    ``no_refine`` flags and belong to the same bodies with the same signs (so an edge on a
    boundary between bodies or on a triple line never flips); the edge is not fixed, not
    ``no_refine`` and on no constraint; the new edge would not duplicate an existing one; both
    new facets have positive area and keep the side of the old pair's normal (no fold). The
    edge keeps its index (stored from the first new facet's opposite vertex to the second's),
    the two facets keep theirs and their place in every body, so body lists stay valid and a
    volume changes only by the flip's own tetrahedron (zero for a coplanar pair).

    Returns ``(surface, n_flips)``. Raises ``RuntimeError`` if flips go on for more than
    ``max_sweeps`` times the number of edges (a cycle, possible on strongly curved meshes)."""
    s = surface
    v = s.vertices
    edges = s.edges.copy()
    fe = s.facet_edges.copy()
    fsg = s.facet_signs.copy()
    body_key = [[] for _ in range(s.n_facets)]
    for bi, b in enumerate(s.bodies):
        for f, g in zip(b.facets, b.signs):
            body_key[f].append((bi, g))
    body_key = [tuple(sorted(k)) for k in body_key]
    uses = [[] for _ in range(s.n_edges)]
    for f in range(s.n_facets):
        for k in range(3):
            uses[fe[f, k]].append(f)
    pair = {(min(a, b), max(a, b)): e for e, (a, b) in enumerate(edges.tolist())}
    locked = s.edge_fixed | s.edge_no_refine | np.array([bool(c) for c in s.edge_constraints],
                                                        bool).reshape(-1)

    def same_kind(f, g):
        return (s.facet_interface[f] == s.facet_interface[g]
                and s.facet_tension[f] == s.facet_tension[g]
                and not s.facet_fixed[f] and not s.facet_fixed[g]
                and s.facet_no_refine[f] == s.facet_no_refine[g]
                and body_key[f] == body_key[g])

    def loop(f):
        """(slot of each edge, tails) of facet f's loop."""
        e = edges[fe[f]]
        return np.where(fsg[f] > 0, e[:, 0], e[:, 1])

    def oriented(f, e):
        """(p, q, c, k): facet f runs e from p to q, c is its opposite vertex, k e's slot."""
        k = int(np.flatnonzero(fe[f] == e)[0])
        t = loop(f)
        return int(t[k]), int(t[(k + 1) % 3]), int(t[(k + 2) % 3]), k

    def edge_to(f, a, b):
        """The slot in facet f of the edge between a and b."""
        e = pair[(min(a, b), max(a, b))]
        return int(np.flatnonzero(fe[f] == e)[0])

    def try_flip(e):
        if locked[e] or len(uses[e]) != 2:
            return False
        f, g = uses[e]
        if not same_kind(f, g):
            return False
        p, q, c, kf = oriented(f, e)
        q2, p2, d, kg = oriented(g, e)
        if (p2, q2) != (p, q) or c == d:
            return False                      # not run in opposite directions, or a pinch
        if _angle(v[c], v[p], v[q]) + _angle(v[d], v[p], v[q]) <= np.pi + FLIP_TOL:
            return False
        if (min(c, d), max(c, d)) in pair:
            return False                      # the flip would duplicate an edge
        n_old = np.cross(v[q] - v[p], v[c] - v[p]) + np.cross(v[p] - v[q], v[d] - v[q])
        n1 = np.cross(v[d] - v[p], v[c] - v[p])          # facet (p, d, c)
        n2 = np.cross(v[q] - v[d], v[c] - v[d])          # facet (d, q, c)
        scale = np.dot(n_old, n_old)
        if not (np.dot(n1, n_old) > 1e-12 * scale and np.dot(n2, n_old) > 1e-12 * scale):
            return False                      # degenerate or folded new facets
        e_pd, e_dq = fe[g, edge_to(g, p, d)], fe[g, edge_to(g, d, q)]
        e_qc, e_cp = fe[f, edge_to(f, q, c)], fe[f, edge_to(f, c, p)]
        s_pd, s_dq = fsg[g, edge_to(g, p, d)], fsg[g, edge_to(g, d, q)]
        s_qc, s_cp = fsg[f, edge_to(f, q, c)], fsg[f, edge_to(f, c, p)]
        del pair[(min(p, q), max(p, q))]
        edges[e] = (c, d)
        pair[(min(c, d), max(c, d))] = e
        fe[f], fsg[f] = (e_pd, e, e_cp), (s_pd, -1, s_cp)       # p -> d -> c -> p
        fe[g], fsg[g] = (e_dq, e_qc, e), (s_dq, s_qc, 1)        # d -> q -> c -> d
        uses[e_pd] = [f if x == g else x for x in uses[e_pd]]
        uses[e_qc] = [g if x == f else x for x in uses[e_qc]]
        queue.extend((e_pd, e_dq, e_qc, e_cp))
        return True

    sums = opposite_angle_sums(s)
    queue = np.flatnonzero(sums > np.pi + FLIP_TOL).tolist()   # the others wait for a neighbour
    flips, limit = 0, max_sweeps * max(s.n_edges, 1)
    while queue:
        e = queue.pop()
        if try_flip(int(e)):
            flips += 1
            if flips > limit:
                raise RuntimeError(f"equiangulate: more than {limit} flips; the flips cycle "
                                   "(a strongly curved or folded mesh?)")
    if not flips:
        return s, 0
    return replace(s, edges=edges, facet_edges=fe, facet_signs=fsg), flips


def _facet_kinds(s: Surface):
    """A hashable 'kind' per facet: interface, tension, flags and the bodies (with signs) it is
    in. Two facets of one kind may be merged, flipped or smoothed across."""
    body_key = [[] for _ in range(s.n_facets)]
    for bi, b in enumerate(s.bodies):
        for f, g in zip(b.facets, b.signs):
            body_key[f].append((bi, g))
    return [(int(s.facet_interface[f]), float(s.facet_tension[f]), bool(s.facet_fixed[f]),
             bool(s.facet_no_refine[f]), tuple(sorted(body_key[f]))) for f in range(s.n_facets)]


def _vertex_stars(s: Surface):
    """For each vertex the list of facets around it."""
    star = [[] for _ in range(s.n_vertices)]
    for f, row in enumerate(s.facet_vertices.tolist()):
        for a in row:
            star[a].append(f)
    return star


def _plain_interior_vertices(s: Surface) -> np.ndarray:
    """(N,) bool: free (not fixed), unconstrained vertices whose every edge is on exactly two
    facets of one kind (:func:`_facet_kinds`) and on no constraint, not fixed, not no_refine:
    no boundary, triple line, interface or body border passes through them."""
    kinds = _facet_kinds(s)
    ok = ~s.fixed.copy()
    ok &= np.array([not c for c in s.vertex_constraints], bool).reshape(-1)
    for e, u in enumerate(edge_facets(s)):
        bad = (len(u) != 2 or kinds[u[0][0]] != kinds[u[1][0]] or bool(s.edge_constraints[e])
               or s.edge_fixed[e] or s.edge_no_refine[e])
        if bad:
            ok[s.edges[e]] = False
    return ok


def _cross(a, b):
    """Row-wise cross products of (k, 3) arrays (``np.cross`` costs more for small k)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def average_vertices(surface: Surface) -> Surface:
    """Surface Evolver's ``V``: volume-keeping vertex averaging of the plain interior vertices.

    Only vertices that are free (not fixed), on no constraint and interior to one kind of
    surface (every edge at them on exactly two facets of the same interface, tension, flags and
    bodies, on no constraint, not fixed or ``no_refine``) move; boundary, triple-line,
    interface-border and constrained vertices stay where they are (Surface Evolver also averages
    vertices on constraints and triple lines; this does not). Each such vertex ``v``, in index
    order with its neighbours' current positions (Gauss-Seidel, so each move sees the last):

    1. ``c = sum_f A_f c_f / sum_f A_f`` over the facets ``f`` around ``v`` (areas ``A_f``,
       centroids ``c_f``);
    2. the move ``d = c - x_v`` loses its component along ``N = sum_f A_f n_f`` (the facets'
       area vectors; ``N / 3`` is the gradient of every body's volume with respect to ``x_v``,
       in either content field): ``x_v += d - (d . N) N / |N|^2``. Each body's volume is affine
       in one vertex's position, so this keeps every volume exactly (up to round-off), not only
       to first order;
    3. a move that would turn a facet around ``v`` over (its normal against the old one) is not
       made.

    Returns the new Surface (topology and every other field unchanged)."""
    s = surface
    x = s.vertices.copy()
    fv = s.facet_vertices
    star = _vertex_stars(s)
    movable = _plain_interior_vertices(s)
    for v in np.flatnonzero(movable).tolist():
        fs = star[v]
        if not fs:
            continue
        p = x[fv[fs]]                                        # (k, 3, 3)
        area_vec = 0.5 * _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        A = np.linalg.norm(area_vec, axis=1)
        if not A.sum() > 0:
            continue
        c = (A[:, None] * p.mean(axis=1)).sum(axis=0) / A.sum()
        N = area_vec.sum(axis=0)
        d = c - x[v]
        nn = N @ N
        if nn > 0:
            d = d - (d @ N) / nn * N
        old = x[v].copy()
        x[v] = old + d
        q = x[fv[fs]]
        new_vec = 0.5 * _cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
        if np.any(np.einsum("fi,fi->f", new_vec, area_vec) <= 0):
            x[v] = old
    return s.with_vertices(x)


# --- short edges (Surface Evolver's t) ---------------------------------------------------------


def refine_averaged(surface: Surface, sweeps: int = 5) -> Surface:
    """:func:`refine`, then ``sweeps`` rounds of :func:`average_vertices` (Surface Evolver's
    ``r; V; V; ...``): a refine hook (``metadata["refine"]`` of :func:`lisfem.minimize`) for
    meshes whose refined start Newton leaves into a collapse. Measured on a drop pinned by
    fixed vertices on a square (docs/surface-model.md): from the plain refined start the
    384-facet level merges two vertices at a corner; after 5 sweeps it converges to a true
    minimum (after 1 sweep to a nearby one whose smallest angle is 1.2 degrees)."""
    if int(sweeps) != sweeps or sweeps < 0:
        raise ValueError(f"refine_averaged: sweeps must be a non-negative integer, not {sweeps!r}")
    s = refine(surface)
    for _ in range(int(sweeps)):
        s = average_vertices(s)
    return s


def _collapser(s: Surface, project):
    """The state of a run of edge collapses on ``s`` and its operations (a namespace:
    ``try_pair(a, b) -> bool``, ``root(v)``, ``x``, ``tri``, ``alive_f``, ``finish()``); the
    rules are :func:`delete_short_edges`'s."""
    x = s.vertices.copy()
    tri = [list(t) for t in s.facet_vertices.tolist()]
    alive_f = [True] * s.n_facets
    alive_v = [True] * s.n_vertices
    vstar = [set(fs) for fs in _vertex_stars(s)]
    kinds = _facet_kinds(s)
    vcons = [set(c) for c in s.vertex_constraints]
    fixed = s.fixed.copy()
    merged_into = list(range(s.n_vertices))
    # edge records by vertex pair: original index, stored (tail, head), attributes
    rec = {}
    for e, (a, b) in enumerate(s.edges.tolist()):
        rec[frozenset((a, b))] = {"index": e, "tail": a, "cons": set(s.edge_constraints[e]),
                                  "fixed": bool(s.edge_fixed[e]),
                                  "no_refine": bool(s.edge_no_refine[e]),
                                  "boundary": int(s.edge_boundary[e])}

    def common_facets(a, b):
        return [f for f in vstar[a] & vstar[b]]

    def nbrs(v):
        return {w for f in vstar[v] for w in tri[f] if w != v}

    def edge_special(a, b):
        fs = common_facets(a, b)
        r = rec[frozenset((a, b))]
        return (len(fs) != 2 or kinds[fs[0]] != kinds[fs[1]] or bool(r["cons"]))

    def vertex_special(v):
        return any(edge_special(v, w) for w in nbrs(v))

    def normals(fs, pos):
        p = pos[np.array([tri[f] for f in fs])]
        return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    def plan(a, b):
        """(keep, drop, position) for collapsing (a, b), or None where it is refused."""
        r = rec[frozenset((a, b))]
        fs = common_facets(a, b)
        if len(fs) not in (1, 2) or r["fixed"] or r["no_refine"]:
            return None
        if fixed[a] and fixed[b]:
            return None
        opp = {w for f in fs for w in tri[f] if w != a and w != b}
        if len(opp) != len(fs) or nbrs(a) & nbrs(b) != opp:
            return None
        boundary = edge_special(a, b)
        sa, sb = (not boundary) and vertex_special(a), (not boundary) and vertex_special(b)
        if sa and sb:
            return None
        ca, cb = vcons[a], vcons[b]
        if not (ca <= cb or cb <= ca):
            return None
        # who stays: fixed, then more constraints, then on a special line
        score_a = (bool(fixed[a]), len(ca), sa)
        score_b = (bool(fixed[b]), len(cb), sb)
        if score_a == score_b:
            pos = 0.5 * (x[a] + x[b])
            cons = tuple(sorted(ca))
            if cons:
                what = [f"vertex merged from edge ({a}, {b})"]
                pos = (project_points(s, pos[None], [cons], what)[0] if project is None
                       else _user_projection(s, pos[None], [cons], what, project)[0])
            return a, b, pos
        keep, drop = (a, b) if score_a > score_b else (b, a)
        return keep, drop, x[keep].copy()

    def collapse(keep, drop, pos, fs):
        drop_pairs = [frozenset((drop, w)) for w in nbrs(drop)]
        around = sorted((vstar[keep] | vstar[drop]) - set(fs))
        before = normals(around, x)
        trial = x.copy()
        trial[keep] = pos
        new_tri = {f: [keep if w == drop else w for w in tri[f]] for f in around}
        keys = [frozenset(t) for t in new_tri.values()]
        if len(set(keys)) != len(keys) or any(len(k) < 3 for k in keys):
            return False
        saved = {f: tri[f] for f in around}
        for f in around:
            tri[f] = new_tri[f]
        after = normals(around, trial)
        if np.any(np.einsum("fi,fi->f", after, before) <= 0):
            for f, t in saved.items():
                tri[f] = t
            return False
        x[keep] = pos
        for f in fs:
            alive_f[f] = False
            for w in tri[f]:
                vstar[w].discard(f)
        for f in vstar[drop]:
            vstar[keep].add(f)
        vstar[drop] = set()
        alive_v[drop] = False
        merged_into[drop] = keep
        fixed[keep] |= fixed[drop]
        del rec[frozenset((keep, drop))]
        for w in [w for w in drop_pairs if w in rec]:
            other = next(iter(w - {drop}))
            r = rec.pop(w)
            if r["tail"] == drop:
                r["tail"] = keep
            key = frozenset((keep, other))
            if key in rec:                            # two edges become one
                k = rec[key]
                k["fixed"] |= r["fixed"]
                k["no_refine"] |= r["no_refine"]
                k["cons"] &= r["cons"]
            else:
                rec[key] = r
        return True

    def root(v):
        while merged_into[v] != v:
            v = merged_into[v]
        return v

    def try_pair(a, b):
        if a == b or frozenset((a, b)) not in rec:
            return False
        p = plan(a, b)
        return p is not None and collapse(*p, common_facets(a, b))

    def finish():
        return _rebuild(s, x, tri, alive_f, alive_v, rec, fixed, merged_into)

    return SimpleNamespace(try_pair=try_pair, root=root, x=x, tri=tri, alive_f=alive_f,
                           finish=finish)


def delete_short_edges(surface: Surface, length: float, project=None):
    """Surface Evolver's ``t``: collapse every edge shorter than ``length`` where that keeps a
    valid, manifold surface.

    Edges are taken shortest first (ties by index); each is re-measured when its turn comes.
    An edge ``(a, b)`` is collapsed into one vertex only if:

    - it is on one facet (a boundary) or two facets (an interior edge), not fixed, not
      ``no_refine``, and the two ends are not both fixed;
    - the link condition holds (the vertices adjacent to both ends are exactly the opposite
      vertices of the edge's facets), so no non-manifold edge or vertex appears, and no
      duplicate or degenerate facet results;
    - an end that is fixed, on more constraints, or on a boundary/triple line/interface or body
      border (when the edge is not) is kept where it is and the other end is merged into it;
      ends on different constraints (neither set holding the other) or both on such a line
      across an interior edge are refused; otherwise the merged vertex goes to the midpoint,
      projected onto the ends' constraints (``project`` as in :func:`refine`);
    - no facet around the merged vertex turns over.

    The edge's facets disappear (from the bodies too); of the two edges that become one at each
    removed facet the one at the kept vertex stays, ``fixed``/``no_refine`` OR-ed and with the
    constraints both had (the intersection). Vertices, edges and facets are renumbered compactly in their old
    order; a landmark on a removed vertex moves to the vertex it was merged into.

    Returns ``(surface, n_collapsed)``. Volumes change by the geometry of each collapse (as in
    Surface Evolver)."""
    s = surface
    if not length > 0:
        raise ValueError(f"delete_short_edges: length must be positive, not {length!r}")
    c = _collapser(s, project)
    lengths = edge_lengths(s)
    count = 0
    for e in np.lexsort((np.arange(s.n_edges), lengths)).tolist():
        if lengths[e] >= length:
            break
        a, b = (c.root(int(w)) for w in s.edges[e])
        if a != b and np.linalg.norm(c.x[a] - c.x[b]) < length and c.try_pair(a, b):
            count += 1
    return (c.finish(), count) if count else (s, 0)


def remove_thin_facets(surface: Surface, area: float, project=None):
    """Surface Evolver's ``w``: eliminate facets of area below ``area`` by collapsing one of
    their edges, tried shortest first, by :func:`delete_short_edges`' rules (an edge that
    cannot be collapsed is skipped; a facet none of whose edges can be is left). Facets are
    taken smallest first, each re-measured when its turn comes. Returns ``(surface,
    n_collapsed)``; with a bound much above the facets' typical area it will eliminate most
    of the surface, as Surface Evolver warns."""
    s = surface
    if not area > 0:
        raise ValueError(f"remove_thin_facets: area must be positive, not {area!r}")
    c = _collapser(s, project)
    areas = s.facet_areas()
    count = 0
    for f in np.lexsort((np.arange(s.n_facets), areas)).tolist():
        if areas[f] >= area:
            break
        if not c.alive_f[f]:
            continue
        t = c.tri[f]
        p = c.x[t]
        if 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0])) >= area:
            continue
        sides = sorted(((float(np.linalg.norm(p[(k + 1) % 3] - p[k])), k) for k in range(3)))
        for _, k in sides:
            if c.try_pair(t[k], t[(k + 1) % 3]):
                count += 1
                break
    return (c.finish(), count) if count else (s, 0)


def _rebuild(s, x, tri, alive_f, alive_v, rec, fixed, merged_into) -> Surface:
    """A Surface from the surviving vertices, facets (vertex loops) and edge records."""
    vkeep = np.flatnonzero(alive_v)
    vnew = -np.ones(len(alive_v), np.int64)
    vnew[vkeep] = np.arange(len(vkeep))
    fkeep = np.flatnonzero(alive_f)
    fnew = -np.ones(len(alive_f), np.int64)
    fnew[fkeep] = np.arange(len(fkeep))
    recs = [(k, r) for k, r in sorted(rec.items(), key=lambda kv: kv[1]["index"])
            if all(alive_v[w] for w in k)]
    eidx = {k: i for i, (k, _) in enumerate(recs)}
    edges = np.array([(vnew[r["tail"]], vnew[next(iter(k - {r["tail"]}))]) for k, r in recs],
                     np.int64).reshape(-1, 2)
    fe = np.zeros((len(fkeep), 3), np.int64)
    fs = np.zeros((len(fkeep), 3), np.int64)
    for i, f in enumerate(fkeep.tolist()):
        t = tri[f]
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            key = frozenset((a, b))
            fe[i, k] = eidx[key]
            fs[i, k] = 1 if rec[key]["tail"] == a else -1
    bodies = []
    for b in s.bodies:
        pairs = [(int(fnew[f]), g) for f, g in zip(b.facets, b.signs) if fnew[f] >= 0]
        bodies.append(replace(b, facets=tuple(p for p, _ in pairs),
                              signs=tuple(g for _, g in pairs)))

    def root(v):
        while merged_into[v] != v:
            v = merged_into[v]
        return v

    landmarks = {}
    for name, v in s.landmarks.items():
        try:
            landmarks[name] = int(vnew[root(int(v))])
        except (TypeError, ValueError):
            landmarks[name] = v
    return replace(
        s, vertices=x[vkeep], edges=edges, facet_edges=fe, facet_signs=fs,
        fixed=fixed[vkeep], vertex_constraints=tuple(s.vertex_constraints[v] for v in vkeep),
        edge_constraints=tuple(tuple(sorted(r["cons"])) for _, r in recs),
        edge_fixed=np.array([r["fixed"] for _, r in recs], bool),
        edge_no_refine=np.array([r["no_refine"] for _, r in recs], bool),
        vertex_boundary=s.vertex_boundary[vkeep], vertex_parameter=s.vertex_parameter[vkeep],
        edge_boundary=np.array([r.get("boundary", -1) for _, r in recs], np.int64),
        **_facet_fields(s, fkeep), bodies=tuple(bodies), landmarks=landmarks)


def opposite_angle_sums(surface: Surface) -> np.ndarray:
    """(E,) for each edge on exactly two facets the sum of the two angles opposite it
    (radians); NaN for the other edges."""
    s = surface
    ang = facet_angles(s)
    opp = ang[:, [2, 0, 1]]             # edge slot k runs v_k -> v_k+1; v_k+2 is opposite
    total = np.zeros(s.n_edges)
    np.add.at(total, s.facet_edges.ravel(), opp.ravel())
    count = np.bincount(s.facet_edges.ravel(), minlength=s.n_edges)
    return np.where(count == 2, total, np.nan)


def delaunay_defects(surface: Surface, tol: float = FLIP_TOL):
    """The edges on exactly two facets whose opposite angles sum to more than ``pi + tol``
    (whether or not they may be flipped), as a list of edge indices."""
    with np.errstate(invalid="ignore"):
        return np.flatnonzero(opposite_angle_sums(surface) > np.pi + tol).tolist()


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


__all__ = ["refine", "refine_averaged", "boundary_midpoints", "refine_skinny", "equiangulate", "delaunay_defects", "opposite_angle_sums", "average_vertices",
           "delete_short_edges", "remove_thin_facets", "project_points", "constraint_values", "euler_characteristic",
           "edge_facets", "facet_angles", "min_angle_deg", "facet_quality", "edge_lengths",
           "edge_length_stats"]
