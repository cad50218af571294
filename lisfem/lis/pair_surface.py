"""Half of a symmetric pair of 3D LIS drops: one drop next to its mirror plane (issue 34, item 3).

Two equal drops on a liquid-infused substrate, their centroids ``s`` apart along ``x``, are
symmetric about the plane midway between them. The half scene is ONE drop of
:func:`lisfem.lis.droplet_surface.lis_droplet_surface` (interfaces ``wg``, ``ow``, ``og``, bodies
``droplet`` and ``oil``), its centroid's ``x`` held at 0 by a
:class:`~lisfem.model.surface_centroid.SurfaceCentroid` named :data:`CENTROID`, and the mirror
plane ``x = s/2`` (:data:`MIRROR`, a level set with no energy). Where the lubricant ridge reaches
the plane it is clipped by it (:func:`lis_drop_mirror`): the oil-gas interface ends on the plane
and its vertices there slide in it (the mirror image's ridge continues it, so the two ridges are
merged: one lubricant body for the pair). A free boundary on a level set with no contact energy
meets it at 90 degrees at equilibrium, as the symmetry requires.

Volumes and moments: the content fields ``(0, 0, z)`` and ``(0, 0, x z)`` are tangent to every
vertical plane, so the open side of the oil body on the mirror plane adds nothing to its volume
(nor to the droplet's moment), and the half pair's oil volume is the body's. The wetting energy
``w = (-c y, 0, 0)`` of the outer contact line (module :mod:`~lisfem.lis.droplet_surface`) adds
nothing along the mirror plane's trace ``x = s/2`` (``dx = 0``), so the clipped contact arc gives
``c`` times the area between it and the plane (Green's theorem): the substrate under the oil of
the half pair, exactly.

**The force** (the pressures' convention, ``gamma_wg = 1``, energy per length): the drop's
centroid multiplier is ``lambda = dE*/dc`` (``c`` the held centroid). The half scene's energy is
``E_half(s/2 - c) = E_pair / 2``, so ``lambda = -dE_pair/ds`` and the pair force
:func:`pair_force` is ``f = -lambda = dE_pair/ds`` (``f > 0``: pulling the drops apart raises the
energy, they attract): the force on one drop from the other, which reaches it through the shared
meniscus. Far apart (the ridge short of the plane) the plane holds nothing and ``f = 0``.

Exactness of ``f = dE_pair/ds`` on a mesh: with free vertices (``meridians=False``) translating
everything but the plane is a symmetry, so ``lambda = -dE*_half/d(s/2)`` is an identity of the
KKT system on each mesh. With ``meridians=True`` (vertices held in planes through the ``z`` axis,
as the single drop's finer levels need) the meridian rows also carry a (tangential) part of the
balance, so the identity holds only in the limit ``h -> 0``: the two derivatives then differ by
a discretisation error (measured on the merged ridge's quarter: 2.9% at 48 azimuths, 0.75% at
96, falling as ``h^2``; the algebra in docs/forces.md).

**The merged ridge** converges on the quarter (:func:`quarter`: the half cut by ``y = 0`` too)
from :func:`bridge_start` (the plane's vertices held in their meridians, the bridge lifted, the
plane built at a smaller separation so that it cuts as many meridians as the bridge is wide),
then by continuation in ``s`` (:func:`with_separation`): docs/forces.md, where the attempts
that failed are listed. Its second level (the builder's mesh at half the spacing) converges
with the plane's vertices on rays instead of their meridians (:func:`hold_on_rays`,
``bridge_start(..., rays=True)``). The force is :func:`plane_force` (the plane's multipliers)
and its derivative in ``s`` :func:`plane_force_derivative` (one linear KKT solve at the
converged state).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.lis.droplet_surface import INNER, MERIDIANS, OUTER

__all__ = ["lis_drop_mirror", "with_separation", "pair_force", "beyond_mirror", "solve_half",
           "MIRROR", "CENTROID", "quarter", "MIRROR_Y", "bridge_start", "refine_pair",
           "plane_force", "plane_multipliers", "plane_force_derivative", "hold_on_rays", "RAYS"]

#: the mirror plane's constraint name (``x = s/2``, no energy)
MIRROR = "mirror plane"
#: the droplet's held centroid coordinate ``x`` (its multiplier is ``-f``)
CENTROID = "centroid"
#: the quarter's second mirror plane ``y = 0`` (:func:`quarter`, no energy)
MIRROR_Y = "mirror plane y"
#: the prefix of the rays' names (:func:`hold_on_rays`: ``"plane ray <vertex>"``)
RAYS = "plane ray"
#: the quarter's apex held on the ``z`` axis (``x = 0``; with meridians: their pole)
AXIS = "apex on the axis"


def _mirror_constraint(p):
    from lisfem.model.surface import SurfaceConstraint
    p = float(p)

    def formula(x, y, z, xp):
        return x - p

    return SurfaceConstraint(MIRROR, formula)


def pair_force(solution) -> float:
    """``f = dE_pair/ds = -lambda`` from a solved half scene (module docstring; ``f > 0``:
    the drops attract)."""
    scene = getattr(solution, "scene", None)
    quarter_ = bool(getattr(scene, "metadata", {}).get("quarter"))
    return -(2.0 if quarter_ else 1.0) * float(solution.pressures[CENTROID])


def plane_multipliers(solution) -> dict:
    """Constraint name -> the sum of its level-set rows' multipliers ``mu`` (the Lagrangian
    ``L = E - P (V - V0) - mu c``), least squares at the solution's end state
    (:func:`lisfem.solver.tangential.kkt_residual`; at a converged state the KKT multipliers).
    For the mirror plane ``c = x - s/2`` the sum is ``dE*/d(s/2)`` (envelope theorem), the
    plane's total reaction along ``x``. ``ValueError`` for a solution that did not converge
    (its multipliers are no derivative)."""
    if not getattr(solution, "success", False):
        raise ValueError(f"plane_multipliers: the solve did not converge "
                         f"({getattr(solution, 'message', 'no solution')}): no force")
    from lisfem.assembly.surface_problem import SurfaceProblem
    from lisfem.solver.tangential import kkt_residual
    surface = solution.scene
    prob = SurfaceProblem(surface)
    x = np.asarray(surface.vertices, float)
    _, _, nu_c = kkt_residual(prob.linearize(x, np.zeros(len(prob.body_names))))
    names = [c.name for c in surface.constraints]
    out = dict.fromkeys(names, 0.0)
    for (_, c), mu in zip(prob.cons_vertices, np.asarray(nu_c, float)):
        out[names[c]] += float(mu)
    return out


def plane_force(solution) -> float:
    """``f = dE*_pair/ds`` from the mirror plane's multipliers: ``2 sum mu`` on a quarter,
    ``sum mu`` on a half scene (:func:`plane_multipliers`; energy per length, ``f > 0``: the
    drops attract). Exact on every mesh, with or without meridians: ``s`` enters the problem
    only through the plane ``x = s/2``, so this is the derivative of the converged energy in
    ``s`` (envelope theorem). :func:`pair_force` (``-2 lambda``) equals it only where nothing
    else fixed in space takes load along ``x``: with meridians the planes and the apex's axis
    do, and by the balance of forces along ``x`` ``f = -2 (lambda + R)`` with ``R`` their
    reaction (docs/forces.md)."""
    scene = getattr(solution, "scene", None)
    quarter_ = bool(getattr(scene, "metadata", {}).get("quarter"))
    return (2.0 if quarter_ else 1.0) * plane_multipliers(solution)[MIRROR]


def plane_force_derivative(solution) -> float:
    """``df/ds``, the derivative of :func:`plane_force` in the separation ``s`` (units of
    ``gamma_wg``: force per length per length; ``< 0`` where the attraction weakens as the drops
    move apart), by implicit differentiation of the KKT system at the converged state (no
    re-solve, no difference step).

    ``s`` enters the problem only through the mirror plane's rows ``c_i = x_i - s/2``, so
    ``d(grad E)/ds = 0``, the volume and centroid rows do not move, and ``dc_i/ds = -1/2``
    on the plane's rows: one linear solve with the factorised KKT matrix of the exact Hessian
    of the Lagrangian (:class:`lisfem.solver.surface_sensitivity.SurfaceKKTPoint`, the generic
    surface sensitivities' machinery; least-squares multipliers as :func:`plane_multipliers`)
    gives ``d mu/ds``, and ``df/ds = 2 sum d mu_i/ds`` on a quarter (``sum`` on a half scene).
    The derivative of the force on the mesh (with the plane's vertices on rays or in their
    meridians alike: neither depends on ``s``), checked against central differences of the
    converged forces (docs/forces.md). Raises
    :class:`~lisfem.solver.sensitivity.SensitivityError` for an unconverged solution, a saddle
    or a singular KKT matrix."""
    from lisfem.solver.surface_sensitivity import SurfaceKKTPoint
    pt = SurfaceKKTPoint(solution)
    prob = pt.prob
    names = [c.name for c in solution.scene.constraints]
    k = names.index(MIRROR)
    on_plane = np.array([c == k for _, c in prob.cons_vertices], bool)
    d_cons = np.where(on_plane, -0.5, 0.0)
    _, _, d_mu = pt.solve(np.zeros(prob.n), np.zeros(len(prob.body_names)), d_cons)
    quarter_ = bool(solution.scene.metadata.get("quarter"))
    return (2.0 if quarter_ else 1.0) * float(np.sum(np.asarray(d_mu, float)[on_plane]))


def beyond_mirror(surface, coords=None) -> float:
    """The largest ``x - s/2`` over the vertices not on the mirror plane (< 0 for an
    admissible half scene: nothing may cross the plane, where the image drop is)."""
    x = np.asarray(surface.vertices if coords is None else coords, float)
    names = [c.name for c in surface.constraints]
    k = names.index(MIRROR)
    off = np.array([k not in cs for cs in surface.vertex_constraints])
    return float(x[off, 0].max() - surface.metadata["mirror_x"])


def solve_half(surface, **newton_options):
    """:func:`lisfem.newton` on a half scene, its converged result refused (``success`` False,
    status INADMISSIBLE, the reason in the message) when a vertex off the mirror plane lies on
    or beyond it (the mirror is a level set for its own vertices only, no wall), a free vertex
    lies on or below the substrate (no wall either:
    :func:`~lisfem.lis.droplet_surface.below_substrate`), or the eigenvalue nearest 0 is
    negative (with the centroid row the inertia count is not available)."""
    import lisfem
    from lisfem.lis.droplet_surface import below_substrate
    from lisfem.solver.status import INADMISSIBLE
    sol = lisfem.newton(surface, **newton_options)
    if not sol.success:
        return sol
    why = []
    if beyond_mirror(sol.scene) >= 0:
        why.append(f"a vertex off the mirror plane lies beyond it (x - s/2 = "
                   f"{beyond_mirror(sol.scene):.3g}): the drop crosses its image")
    if below_substrate(sol.scene) <= 0:
        why.append(f"a free vertex lies below the substrate (z = "
                   f"{below_substrate(sol.scene):.3g})")
    if sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue < 0:
        why.append(f"a saddle: the reduced Hessian's eigenvalue nearest 0 is "
                   f"{sol.min_reduced_eigenvalue:.3g}")
    if not why:
        return sol
    return replace(sol, success=False, status=INADMISSIBLE,
                   message="; ".join([sol.message] + why))


def with_separation(surface, separation):
    """``surface`` (a half scene of :func:`lis_drop_mirror`, e.g. converged) with the mirror
    plane moved to ``x = separation / 2``: the vertices on the plane move with it (in ``x``
    only; those also held in a meridian plane along it), the rest stay; the topology is kept
    (so the ridge must still reach the plane)."""
    p = _half(separation)
    names = [c.name for c in surface.constraints]
    k = names.index(MIRROR)
    on = np.array([k in cs for cs in surface.vertex_constraints])
    v = np.array(surface.vertices, float)
    i_mer = names.index(MERIDIANS) if MERIDIANS in names else None
    held = on & np.array([i_mer is not None and i_mer in cs for cs in surface.vertex_constraints])
    v[held, :2] *= (p / v[held, 0])[:, None]          # along their meridians
    v[on, 0] = p
    cons = list(surface.constraints)
    cons[k] = _mirror_constraint(p)
    meta = dict(surface.metadata, separation=float(separation), mirror_x=p)
    out = replace(surface, vertices=v, constraints=tuple(cons), metadata=meta,
                  parameters=dict(surface.parameters, separation=float(separation)))
    if beyond_mirror(out) >= 0:
        raise ValueError(f"with_separation: at s = {separation!r} a vertex off the mirror plane "
                         f"lies beyond it (x - s/2 = {beyond_mirror(out):.3g})")
    return out


def _edges(s, vc, contact, extra=None):
    """Edges of ``s`` with the constraints both their ends have (``extra = (k, on)``: the
    constraint ``k`` given instead to an edge with no other whose ends are both ``on``), the
    contact edges (on a constraint of ``contact``) turned counter-clockwise seen from above,
    and the facets' signs to match."""
    V2 = np.asarray(s.vertices, float)
    e = s.edges.copy()
    sg = s.facet_signs.copy()
    econs = []
    k, on = extra if extra is not None else (None, None)
    names = [c.name for c in s.constraints]
    i_mer = names.index(MERIDIANS) if MERIDIANS in names else None
    axis = np.hypot(V2[:, 0], V2[:, 1]) == 0.0
    for idx, (a, b) in enumerate(e.tolist()):
        both = tuple(c for c in vc[a] if c in vc[b] and c != k)
        if i_mer is not None and ((axis[a] and i_mer in vc[b]) or (axis[b] and i_mer in vc[a])):
            both = both + (i_mer,)     # an edge from the apex keeps its meridian, as built
        if k is not None and on[a] and on[b] and not both:
            both = (k,)
        econs.append(both)
        if any(c in both for c in contact) and \
                V2[a, 0] * V2[b, 1] - V2[a, 1] * V2[b, 0] < 0:
            e[idx] = (b, a)                       # counter-clockwise seen from above
            sg[s.facet_edges == idx] *= -1
    return e, sg, econs


def _half(separation):
    s = float(separation)
    if not np.isfinite(s) or not s > 0:
        raise ValueError(f"lis_drop_mirror: the separation must be a finite positive length, "
                         f"got {separation!r}")
    return 0.5 * s


def _azimuth(p):
    return np.arctan2(p[..., 1], p[..., 0])


def lis_drop_mirror(drop, *, separation, plane_meridians=False):
    """The half scene of two drops ``separation`` apart (module docstring) from ``drop``, a
    :func:`lisfem.lis_droplet` ``("surface", ...)`` on its builder's (unrefined) mesh, as built
    or solved with ``meridians=True`` (its vertices then stay in their meridians); its volumes
    are the half pair's.

    The oil-gas interface's meridians (each from a triple-line vertex to the outer contact
    vertex at its azimuth) that cross the plane ``x = s/2`` are cut there: their vertices are
    spread at equal arc length from the triple vertex to the crossing, whose vertex then lies
    on the plane (:data:`MIRROR` only: it slides in it, off its meridian). Each outer
    contact-line edge crossing the plane gets a corner vertex at the crossing, on both the
    substrate (``substrate under gas``) and the plane. Edges keep the constraints both their
    ends have (contact edges counter-clockwise seen from above, as the droplet's).

    ``plane_meridians=True`` keeps the cut meridians' vertices on the plane in their meridian
    planes too (each then slides on a vertical line of the plane; free in the plane they bunch,
    as boundary vertices on a curved trace do), and :func:`with_separation` then moves them
    along their meridians.

    Raises ValueError when the triple line, the cap or the oil-droplet interface would reach
    the plane (the drops would touch: not a pair of separate drops), or for a bad separation.
    """
    from lisfem.model.surface import Surface
    from lisfem.model.surface_centroid import SurfaceCentroid

    p = _half(separation)
    names = [c.name for c in drop.constraints]
    i_in, i_out = names.index(INNER), names.index(OUTER)
    i_mer = names.index(MERIDIANS) if MERIDIANS in names else None
    k_mir = len(names)
    V = np.array(drop.vertices, float)
    F = np.array(drop.facet_vertices, np.int64)
    fi = np.asarray(drop.facet_interface)
    vc = [tuple(c) for c in drop.vertex_constraints]
    rings = drop.metadata["rings"]
    triple, outer = np.array(rings["triple"]), np.array(rings["contact_og"])
    og = np.unique(F[fi == 2])
    if len(np.unique(np.r_[triple, outer])) != len(triple) + len(outer) or \
            len(og) != len(triple) * (int(drop.metadata["ridge_edges"]) + 1):
        raise ValueError("lis_drop_mirror: the drop is not a builder's unrefined mesh "
                         "(build the half scene before refining)")
    rest = np.setdiff1d(np.arange(len(V)), og)
    reach = max(V[triple, 0].max(), V[rest, 0].max()) if len(rest) else V[triple, 0].max()
    if reach >= p:
        raise ValueError(f"lis_drop_mirror: at s = {separation!r} the drop itself (not only its "
                         f"ridge) reaches the mirror plane x = {p:.6g} (its largest x is "
                         f"{reach:.6g}): the drops would touch")
    on_mirror = np.zeros(len(V), bool)
    phi_og = _azimuth(V[og])
    for t in triple:
        col = og[np.abs(np.angle(np.exp(1j * (phi_og - _azimuth(V[t]))))) < 1e-9]
        col = col[np.argsort(np.linalg.norm(V[col] - V[t], axis=1))]     # triple .. contact
        if V[col[-1], 0] <= p:
            continue
        pts = V[col]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.r_[0.0, np.cumsum(seg)]
        k = int(np.flatnonzero(pts[1:, 0] > p)[0])          # segment k crosses the plane
        w = (p - pts[k, 0]) / (pts[k + 1, 0] - pts[k, 0])
        cut = arc[k] + w * seg[k]
        m = len(col) - 1
        for j in range(1, m + 1):
            a = cut * j / m
            q = min(int(np.searchsorted(arc, a, side="right")) - 1, m - 1)
            u = (a - arc[q]) / seg[q]
            V[col[j]] = pts[q] + u * (pts[q + 1] - pts[q])
        V[col[-1], 0] = p
        on_mirror[col[-1]] = True
        vc[col[-1]] = (i_mer, k_mir) if plane_meridians and i_mer is not None else (k_mir,)
    # corners: outer contact edges with one end cut
    tri = [tuple(f) for f in F.tolist()]
    new_tri_parent = []
    verts = [tuple(v) for v in V]
    outer_set = set(outer.tolist())
    for f, (a, b, c) in enumerate(list(tri)):
        if fi[f] != 2:
            continue
        loop = [a, b, c]
        for e in range(3):
            u, v = loop[e], loop[(e + 1) % 3]
            if u in outer_set and v in outer_set and on_mirror[u] != on_mirror[v]:
                # the original chord's crossing of the plane
                P, Q = np.array(drop.vertices[u], float), np.array(drop.vertices[v], float)
                w = (p - P[0]) / (Q[0] - P[0])
                corner = len(verts)
                cp = P + w * (Q - P)
                cp[0], cp[2] = p, 0.0
                verts.append(tuple(cp))
                vc.append((i_out, k_mir))
                on_mirror = np.r_[on_mirror, True]
                o = loop[(e + 2) % 3]
                tri[f] = (u, corner, o)
                tri.append((corner, v, o))
                new_tri_parent.append(f)
                break
    parents = np.r_[np.arange(len(F)), np.array(new_tri_parent, np.int64)]
    V2 = np.array(verts, float)
    cons = tuple(drop.constraints) + (_mirror_constraint(p),)
    bodies = []
    for b in drop.bodies:
        sign = dict(zip(b.facets, b.signs))
        fs = [(g, sign[int(parents[g])]) for g in range(len(parents)) if int(parents[g]) in sign]
        bodies.append(replace(b, facets=tuple(g for g, _ in fs), signs=tuple(s for _, s in fs)))
    tension = np.asarray(drop.facet_tension, float)
    s = Surface.from_triangles(
        V2, np.array(tri, np.int64), facet_tension=tension[parents],
        facet_interface=fi[parents], interface_names=drop.interface_names, constraints=cons,
        bodies=tuple(bodies), vertex_constraints=tuple(vc))
    e, sg, econs = _edges(s, vc, (i_in, i_out))
    meta = dict(drop.metadata, separation=float(separation), mirror_x=p,
                clipped=int(on_mirror.sum()), corners=len(new_tri_parent))
    meta["rings"] = dict(drop.metadata["rings"])
    out = replace(s, edges=e, facet_signs=sg, edge_constraints=tuple(econs),
                  landmarks=dict(drop.landmarks), metadata=meta,
                  terms=(SurfaceCentroid(CENTROID, "droplet", "x", 0.0),),
                  parameters=dict(drop.parameters, separation=float(separation)))
    if i_mer is None:
        out.metadata.pop("refine", None)
    return out


def quarter(half):
    """The quarter of a pair: the half scene ``half`` (of :func:`lis_drop_mirror`, unrefined)
    cut by its own mirror plane ``y = 0`` (:data:`MIRROR_Y`, no energy), so that a mesh of
    ``n_azimuth`` azimuths costs about what half of them cost in the half scene.

    The facets with a vertex at ``y < 0`` go; the vertices on ``y = 0`` not held in a meridian
    plane (which is ``y = 0`` there: the apex, a clipped vertex on the mirror plane ``x = s/2``)
    get :data:`MIRROR_Y`, and so do the edges between two vertices on ``y = 0`` that carry no
    other constraint. The volume targets are halved (the bodies' contents ``(0, 0, z)`` and
    moments ``(0, 0, x z)`` are tangent to ``y = 0``, and the wetting integrand ``(-c y, 0, 0)``
    vanishes on it; with meridians the apex, the meridians' pole, is held on their axis too
    (:data:`AXIS`, ``x = 0``: the edges from it keep their meridians, as built, and refine
    onto them), so the quarter's energy, volumes and the droplet's centroid ``x`` are half
    the half scene's, its centroid the same). The pair force is then ``-2 lambda``
    (:func:`pair_force`: ``E_quarter = E_pair / 4``). Its quad diagonals between the azimuths ``pi/2``
    and ``pi`` are flipped (:func:`_mirror_diagonals`), so that the mesh is symmetric under
    ``x -> -x`` too: far apart the force is then 0 on the mesh. ``ValueError`` if the number of
    azimuths is not a multiple of 4 or ``half`` is refined."""
    from lisfem.model.surface import Surface, SurfaceConstraint

    meta = half.metadata
    if "mirror_x" not in meta or meta.get("quarter"):
        raise ValueError("quarter: not a half scene of lis_drop_mirror")
    n = int(meta["n_azimuth"])
    if n % 4 or half.n_vertices != _unrefined_count(half):
        raise ValueError(f"quarter: the half scene needs a number of azimuths divisible by 4 and its "
                         f"builder's mesh (n_azimuth {n}, {half.n_vertices} vertices)")
    V = np.array(half.vertices, float)
    scale = float(np.abs(V).max())
    on_y = np.abs(V[:, 1]) <= 1e-12 * scale
    V[on_y, 1] = 0.0
    F = _mirror_diagonals(half, np.array(half.facet_vertices, np.int64))
    keep_f = np.flatnonzero(np.all(V[F, 1] >= 0.0, axis=1))
    used = np.unique(F[keep_f])
    new = -np.ones(len(V), np.int64)
    new[used] = np.arange(len(used))
    names = [c.name for c in half.constraints]
    i_mer = names.index(MERIDIANS) if MERIDIANS in names else None
    k_y = len(names)
    y0 = SurfaceConstraint(MIRROR_Y, lambda x, y, z, xp: y)
    extra = (y0,)
    apex = int(half.landmarks["apex"])
    vc = []
    for i in used:
        cs = tuple(half.vertex_constraints[i])
        if on_y[i] and (i_mer is None or i_mer not in cs):
            cs = cs + (k_y,)
        if i == apex and i_mer is not None:
            cs = cs + (k_y + 1,)           # the pole of the meridians stays on their axis
        vc.append(cs)
    if i_mer is not None:
        extra += (SurfaceConstraint(AXIS, lambda x, y, z, xp: x),)
    fmap = -np.ones(half.n_facets, np.int64)
    fmap[keep_f] = np.arange(len(keep_f))
    bodies = []
    for b in half.bodies:
        fs = [(int(fmap[f]), sg) for f, sg in zip(b.facets, b.signs) if fmap[f] >= 0]
        bodies.append(replace(b, facets=tuple(f for f, _ in fs), signs=tuple(g for _, g in fs),
                              target=None if b.target is None else 0.5 * float(b.target)))
    s = Surface.from_triangles(
        V[used], new[F[keep_f]], facet_tension=np.asarray(half.facet_tension)[keep_f],
        facet_interface=np.asarray(half.facet_interface)[keep_f],
        interface_names=half.interface_names, constraints=tuple(half.constraints) + extra,
        bodies=tuple(bodies), vertex_constraints=tuple(vc))
    e, sg, econs = _edges(s, vc, (names.index(INNER), names.index(OUTER)),
                          extra=(k_y, on_y[used]))
    rings = {k: tuple(int(new[i]) for i in r if new[i] >= 0) for k, r in meta["rings"].items()}
    marks = {k: int(new[i]) for k, i in half.landmarks.items() if new[i] >= 0}
    return replace(s, edges=e, facet_signs=sg, edge_constraints=tuple(econs), landmarks=marks,
                   metadata=dict(meta, rings=rings, quarter=True), terms=half.terms,
                   parameters=dict(half.parameters))


def _mirror_diagonals(half, F):
    """The facets ``F`` of a half scene with the quad diagonals of the sectors between the
    azimuths ``pi/2`` and ``pi`` flipped: the builder's bands turn one way all round, so the
    quarter's mesh is then symmetric under ``x -> -x`` (and with its image in ``y = 0``, under
    both mirrors), as the far-apart pair is."""
    m = half.metadata
    n, mw, mr = int(m["n_azimuth"]), int(m["wg_edges"]), int(m["ridge_edges"])
    bases = [2 * n * b for b in range(mw - 1)]
    o1 = 2 * n * (mw - 1) + n
    bases += [o1 + 2 * n * b for b in range(2 * mr)]
    F = F.copy()
    for base in bases:
        for j in range(n // 4, n // 2):
            f, g = base + 2 * j, base + 2 * j + 1
            (a, a1, b1), (a_, b1_, b) = F[f], F[g]
            if a != a_ or b1 != b1_:
                raise ValueError("quarter: the half scene's bands are not the builder's")
            F[f], F[g] = (a, a1, b), (a1, b1, b)
    return F


def _unrefined_count(half):
    m = half.metadata
    n = int(m["n_azimuth"])
    rings = int(m["wg_edges"]) + 2 * int(m["ridge_edges"])     # wg, ow and og rings
    return n * rings + 1 + int(m.get("corners", 0))


def bridge_start(drop, *, separation, build_separation, top=0.85, rays=False):
    """A start for the merged ridge: the quarter (:func:`quarter`) of :func:`lis_drop_mirror`
    at ``build_separation`` (smaller than ``separation``, so that the plane cuts the meridians
    of a bridge as wide as the converged one; ``plane_meridians=True``) with a finite bridge,
    moved to ``separation`` (:func:`with_separation`). ``drop``: a ``lis_droplet("surface",
    meridians=True)`` drop, ideally the solved axisymmetric profile revolved
    (:func:`lisfem.lis.droplet_surface.lis_droplet_surface` of a solved axisymmetric scene).

    The clipped ridge is the single drop's cut by the plane, so its height there is the single
    ridge's near its contact line, far below the bridge's (measured: every solve from it
    drew the meniscus to the substrate or the triple line to the plane). Here each cut
    meridian's end on the plane is lifted to ``top`` times the triple line's mean height times
    ``sqrt(1 - (y / y_c)^2)`` (an arch down to the corner at ``y_c``; never lowered) and its
    inner vertices are put on the straight segment from its triple vertex to it (in its
    meridian plane). Lengths in the drop's units; ``0 < top``. ``rays=True``: the plane's
    vertices then held on rays instead of their meridians (:func:`hold_on_rays`)."""
    if not top > 0 or not np.isfinite(top):
        raise ValueError(f"bridge_start: top must be a positive fraction, got {top!r}")
    if not float(build_separation) <= float(separation):
        raise ValueError(f"bridge_start: build_separation {build_separation!r} must not exceed "
                         f"the separation {separation!r}")
    q = quarter(lis_drop_mirror(drop, separation=build_separation, plane_meridians=True))
    x = np.array(q.vertices, float)
    names = [c.name for c in q.constraints]
    km = names.index(MIRROR)
    on = np.array([km in cs for cs in q.vertex_constraints])
    tri = np.array(q.metadata["rings"]["triple"])
    F = np.asarray(q.facet_vertices)
    og = np.unique(F[np.asarray(q.facet_interface) == 2])
    az = _azimuth(x)
    plane = np.flatnonzero(on & (x[:, 2] > 0))
    if not len(plane):
        raise ValueError(f"bridge_start: at build_separation {build_separation!r} the ridge "
                         f"does not reach the plane")
    yc = x[on & (x[:, 2] == 0), 1].max()
    h = top * x[tri, 2].mean()
    tset = set(tri.tolist())
    for v in plane:
        col = og[np.abs(az[og] - az[v]) < 1e-9]
        t = [c for c in col if c in tset][0]
        col = col[np.argsort(np.linalg.norm(x[col] - x[t], axis=1))]
        x[v, 2] = max(h * np.sqrt(max(0.0, 1.0 - (x[v, 1] / yc) ** 2)), x[v, 2])
        m = len(col) - 1
        for j in range(1, m):
            x[col[j]] = x[t] + j / m * (x[v] - x[t])
    out = with_separation(q.with_vertices(x), separation)
    return hold_on_rays(out) if rays else out


def _ray_constraint(name, psi):
    from lisfem.model.surface import SurfaceConstraint
    c, s = float(np.cos(psi)), float(np.sin(psi))
    return SurfaceConstraint(name, lambda X, Y, Z, xp, c=c, s=s: c * Z - s * Y)


def hold_on_rays(surface):
    """The quarter ``surface`` (of :func:`bridge_start`, plane vertices in their meridians) with
    each vertex on the mirror plane above the substrate and off ``y = 0`` held on the ray of
    the plane from the point ``(s/2, 0, 0)`` (on the substrate below the bridge's top) through
    it (``z cos psi - y sin psi = 0``, ``psi`` its angle above the substrate at the call;
    :data:`RAYS` ``<vertex>``) instead of its meridian; the edges from it drop the meridian.

    Why rays (measured, docs/forces.md): held on vertical lines (their meridians), the plane
    vertices' ``y`` are fixed while the corner (on the substrate and the plane) moves along
    ``y``: on a finer mesh the last cut meridian's line lies near the corner and its vertex sinks
    onto the substrate there. A ray meets the substrate only at ``y = 0``, so no plane vertex
    can reach the corner, and the corner, at ``psi = 0``, crosses no ray as it moves. The rays
    contain the ``x`` direction (their rows have no ``x`` component), so they take no load
    along ``x``. :func:`refine_pair` holds each new plane vertex on its own ray."""
    names = [c.name for c in surface.constraints]
    k = names.index(MIRROR)
    i_mer = names.index(MERIDIANS)
    x = np.asarray(surface.vertices, float)
    cons = list(surface.constraints)
    vc = [tuple(cs) for cs in surface.vertex_constraints]
    moved = set()
    for i, cs in enumerate(vc):
        if k in cs and i_mer in cs and x[i, 2] > 0 and x[i, 1] > 0:
            cons.append(_ray_constraint(f"{RAYS} {i}", float(np.arctan2(x[i, 2], x[i, 1]))))
            vc[i] = (k, len(cons) - 1)
            moved.add(i)
    if not moved:
        raise ValueError("hold_on_rays: no plane vertex above the substrate off y = 0 is held "
                         "in its meridian (not a bridge_start quarter)")
    e = np.asarray(surface.edges)
    econs = tuple(tuple(c for c in cs if not (c == i_mer and (int(a) in moved or int(b) in moved)))
                  for (a, b), cs in zip(e, surface.edge_constraints))
    return replace(surface, constraints=tuple(cons), vertex_constraints=tuple(vc),
                   edge_constraints=econs, metadata=dict(surface.metadata, plane_rays=True))


def refine_pair(surface):
    """:func:`lisfem.mesh.meridians.refine_meridians` of a half scene or quarter with the
    plane's vertices in their meridians, each new vertex free in the mirror plane (the
    midpoint of the edge from the last cut meridian's end to the corner, which has no
    meridian) then held in the vertical plane through the ``z`` axis at its azimuth as well
    (free, it slides down the plane to the substrate: measured on the merged ridge's
    quarter, 96 azimuths, from 0.026 to 0.0045 above it in 12 Newton steps). With the plane's
    vertices on rays (:func:`hold_on_rays`) each new plane vertex is held on its own ray
    instead, and the midpoint of an edge from a ray vertex to a meridian vertex (no
    constraint of its parent edge) in the vertical plane through the ``z`` axis at its
    azimuth."""
    from lisfem.mesh.meridians import refine_meridians
    from lisfem.model.surface import SurfaceConstraint
    out = refine_meridians(surface)
    names = [c.name for c in out.constraints]
    k = names.index(MIRROR)
    x = np.asarray(out.vertices, float)
    cons = list(out.constraints)
    vc = [tuple(cs) for cs in out.vertex_constraints]
    rays = bool(surface.metadata.get("plane_rays"))
    for i in range(surface.n_vertices, out.n_vertices):
        if rays and vc[i] == (k,) and x[i, 2] > 0 and x[i, 1] > 0:
            cons.append(_ray_constraint(f"{RAYS} {i}", float(np.arctan2(x[i, 2], x[i, 1]))))
            vc[i] = (k, len(cons) - 1)
        elif (vc[i] == (k,) and x[i, 2] > 0) or (rays and vc[i] == ()):
            phi = float(np.arctan2(x[i, 1], x[i, 0]))
            c, s = np.cos(phi), np.sin(phi)
            cons.append(SurfaceConstraint(f"plane meridian {i}",
                                          lambda X, Y, Z, xp, c=c, s=s: c * Y - s * X))
            vc[i] = vc[i] + (len(cons) - 1,)
    return replace(out, constraints=tuple(cons), vertex_constraints=tuple(vc))
