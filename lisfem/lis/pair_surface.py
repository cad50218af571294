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
a discretisation error.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.lis.droplet_surface import INNER, MERIDIANS, OUTER

__all__ = ["lis_drop_mirror", "with_separation", "pair_force", "beyond_mirror", "solve_half",
           "MIRROR", "CENTROID"]

#: the mirror plane's constraint name (``x = s/2``, no energy)
MIRROR = "mirror plane"
#: the droplet's held centroid coordinate ``x`` (its multiplier is ``-f``)
CENTROID = "centroid"


def _mirror_constraint(p):
    from lisfem.model.surface import SurfaceConstraint
    p = float(p)

    def formula(x, y, z, xp):
        return x - p

    return SurfaceConstraint(MIRROR, formula)


def pair_force(solution) -> float:
    """``f = dE_pair/ds = -lambda`` from a solved half scene (module docstring; ``f > 0``:
    the drops attract)."""
    return -float(solution.pressures[CENTROID])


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
    only), the rest stay; the topology is kept (so the ridge must still reach the plane)."""
    p = _half(separation)
    names = [c.name for c in surface.constraints]
    k = names.index(MIRROR)
    on = np.array([k in cs for cs in surface.vertex_constraints])
    v = np.array(surface.vertices, float)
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


def _half(separation):
    s = float(separation)
    if not np.isfinite(s) or not s > 0:
        raise ValueError(f"lis_drop_mirror: the separation must be a finite positive length, "
                         f"got {separation!r}")
    return 0.5 * s


def _azimuth(p):
    return np.arctan2(p[..., 1], p[..., 0])


def lis_drop_mirror(drop, *, separation):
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
        vc[col[-1]] = (k_mir,)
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
    e = s.edges.copy()
    sg = s.facet_signs.copy()
    econs = []
    for idx, (a, b) in enumerate(e.tolist()):
        both = tuple(c for c in vc[a] if c in vc[b])
        econs.append(both)
        if (i_in in both or i_out in both) and \
                V2[a, 0] * V2[b, 1] - V2[a, 1] * V2[b, 0] < 0:
            e[idx] = (b, a)                       # counter-clockwise seen from above
            sg[s.facet_edges == idx] *= -1
    meta = dict(drop.metadata, separation=float(separation), mirror_x=p,
                clipped=int(on_mirror.sum()))
    meta["rings"] = dict(drop.metadata["rings"])
    out = replace(s, edges=e, facet_signs=sg, edge_constraints=tuple(econs),
                  landmarks=dict(drop.landmarks), metadata=meta,
                  terms=(SurfaceCentroid(CENTROID, "droplet", "x", 0.0),),
                  parameters=dict(drop.parameters, separation=float(separation)))
    if i_mer is None:
        out.metadata.pop("refine", None)
    return out
