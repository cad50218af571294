"""The contact angle of a triangulated surface on a constraint, from the discrete force balance
at each contact-line vertex: second order in the mesh size.

At a contact vertex ``v`` on the constraint (a plane or a wall, level set ``g = 0``) the rest
of the discrete problem pulls with the force ``F = dL/dx_v``, ``L = E - sum_b P_b V_b - sum_t
f_t c_t``: the facets' tensions (and gravity, prescribed pressures, potentials) minus the
bodies' pressures times their volumes and the held centroids' multipliers times their rows,
at the solution's multipliers, *without* the constraint's own edge energy (the wetting term)
and its level-set reaction. For a smooth surface meeting the constraint at the angle
``theta`` (through the liquid) that force is ``L_v (cos(theta) m - sin(theta) n)`` with ``L_v``
the vertex's share of the contact line, ``m`` the constraint's tangent direction normal to the
line, out of the wetted region, and ``n`` the constraint's unit normal into the liquid, so

    ``theta_v = atan2(-F . n, F . m)``     (radians, in (0, pi) for a drop; ``L_v`` cancels).

The pressure term matters: the tension force alone carries the curvature of the facets around
``v`` (``2 H`` times their area), an O(h) tilt of the direction that ``P dV/dx_v`` cancels
(``P = 2 H tension``). At a free contact vertex the in-plane part of ``F`` is the wetting
force exactly (the discrete Young law), so there ``theta_v`` measures the vertical
multiplier against it; at a pinned (fixed) vertex ``F`` is the pin's reaction.

Only on a horizontal plane with the default volume field ``z dx dy`` (a drop on ``z = 0``):
there the volume's and the gravity's gradients normal to the plane are the facets' shares of
the pressure (their hat-function weights), as the force balance needs; on a wall, or with the
symmetric field or a CONTENT integrand, their normal part is another gauge (off the
constraint the volume formula is arbitrary) and the angle would be wrong at O(h), so those are
refused.

Measured (docs/surface-model.md, "Contact angles from the force balance"): the mean over the
contact line converges at order 2, the error's ratio per 1->4 refinement 3.90-4.03 (the cap
at 45 degrees, the drop against a wall at 75 degrees, the pinned drop on the level plate
against the exact Young-Laplace drop); the angle at one vertex is second order where the mesh
is regular (valence 6 about it) and first order at and next to the mesh's irregular vertices
(the crude cube's corners), which the mean over the line averages out (their share of the
line shrinks with ``h``). The facet angle (:func:`lisfem.exact.surface_measure.contact_angles`)
is first order everywhere.

Hand-written (numpy): the force is the assembly's own gradient
(:class:`~lisfem.assembly.surface_problem.SurfaceProblem` on a copy of the mesh in which only
the contact vertices are free), the constraint normal its level-set kernel's gradient.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

__all__ = ["contact_line_vertices", "force_contact_angles", "contact_angle_measures"]


def _constraint_index(surface, constraint) -> int:
    names = [c.name for c in surface.constraints]
    if isinstance(constraint, str):
        if constraint not in names:
            raise ValueError(f"the surface has no constraint {constraint!r} (constraints: "
                             f"{', '.join(map(repr, names)) or 'none'})")
        return names.index(constraint)
    k = int(constraint)
    if not 0 <= k < len(names):
        raise ValueError(f"constraint index {constraint!r} out of range: the surface has "
                         f"{len(names)} constraints")
    return k


def _unit_gradient(formula, p) -> np.ndarray:
    import jax
    import jax.numpy as jnp
    g = np.array(jax.grad(lambda q: formula(q[0], q[1], q[2], jnp))(jnp.asarray(p, dtype=float)))
    return g / np.linalg.norm(g)


def line_neighbours(edges, line_edges) -> dict:
    """Vertex -> its neighbours along a line made of the ``line_edges`` (indices into the
    ``(E, 2)`` vertex pairs ``edges``)."""
    nb: dict = {}
    for e in line_edges:
        a, b = (int(x) for x in edges[e])
        nb.setdefault(a, []).append(b)
        nb.setdefault(b, []).append(a)
    return nb


def line_order(nb, good) -> list:
    """``good`` (sorted vertices with two neighbours in ``nb``) ordered along the line when
    every vertex of ``nb`` is one of them and they form one closed loop, else as given."""
    if len(good) != len(nb):
        return good
    loop, prev = [good[0]], None
    while True:
        a, b = nb[loop[-1]]
        nxt = b if a == prev else a
        if nxt == loop[0]:
            break
        prev = loop[-1]
        loop.append(nxt)
        if len(loop) > len(good):
            break
    return loop if len(loop) == len(good) else good


def contact_line_vertices(surface, constraint=0) -> tuple:
    """``(vertices, neighbours)``: the vertices of the contact line on ``constraint`` (index or
    name) that have exactly two contact-line neighbours and lie on no other equality constraint (the
    ends of an open line and the corners where it meets another constraint are left out),
    (a vertex on a wall is kept unless it touches it, ``|g| <= 1e-8 h``, at a normal not
    parallel to this constraint's), ordered along the line
    where it is one closed loop (else by index); ``neighbours`` (k, 2)
    their two neighbours on the line, in the same order. The contact edges are the edges on the
    constraint that bound exactly one facet."""
    k = _constraint_index(surface, constraint)
    fe = np.asarray(surface.facet_edges)
    count = np.bincount(fe.ravel(), minlength=surface.n_edges)
    E = np.asarray(surface.edges)
    ce = [e for e, cs in enumerate(surface.edge_constraints) if k in cs and count[e] == 1]
    if not ce:
        raise ValueError(f"no border edge lies on constraint {surface.constraints[k].name!r}: "
                         "no contact line")
    nb = line_neighbours(E, ce)
    vc = surface.vertex_constraints
    V = np.asarray(surface.vertices, dtype=float)
    h = float(np.linalg.norm(V[E[ce, 1]] - V[E[ce, 0]], axis=1).mean())

    def on_other(v):     # on another equality constraint, or touching a wall across this one
        for j in vc[v]:
            if j == k:
                continue
            c = surface.constraints[j]
            if c.side == 0:
                return True
            if abs(float(c.formula(*V[v], np))) <= 1e-8 * h:
                n1, n2 = _unit_gradient(c.formula, V[v]), _unit_gradient(own, V[v])
                if abs(float(n1 @ n2)) < 1.0 - 1e-9:
                    return True
        return False
    own = surface.constraints[k].formula
    good = sorted(v for v, w in nb.items() if len(w) == 2 and not on_other(v))
    if not good:
        raise ValueError(f"no contact vertex on constraint {surface.constraints[k].name!r} has "
                         "two contact neighbours and no other constraint")
    order = line_order(nb, good)
    return np.array(order, dtype=np.int64), np.array([nb[v] for v in order], dtype=np.int64)


def _vertex_forces(solution, k, verts) -> np.ndarray:
    """``(len(verts), 3)``: ``dL/dx_v`` at each vertex (module docstring)."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    s = solution.scene
    V = np.asarray(s.vertices, dtype=float)
    fixed = np.ones(s.n_vertices, dtype=bool)
    fixed[verts] = False
    free = ~fixed
    vc = tuple(() if free[i] else c for i, c in enumerate(s.vertex_constraints))
    E = np.asarray(s.edges)
    touch = free[E[:, 0]] | free[E[:, 1]]
    cons = tuple(replace(c, energy=None) if j == k else c for j, c in enumerate(s.constraints))
    s2 = replace(s, constraints=cons, fixed=fixed, vertex_constraints=vc,
                 vertex_boundary=np.where(free, -1, np.asarray(s.vertex_boundary)),
                 edge_boundary=np.where(touch, -1, np.asarray(s.edge_boundary)),
                 edge_fixed=np.asarray(s.edge_fixed, dtype=bool) | touch)
    prob = SurfaceProblem(s2)
    missing = [n for n in prob.body_names if n not in solution.pressures]
    if missing:
        raise ValueError(f"the solution has no multiplier for {', '.join(map(repr, missing))}: "
                         "the force balance needs every row's")
    nu = np.array([float(solution.pressures[n]) for n in prob.body_names])
    lin = prob.linearize(V, nu)
    g = np.asarray(lin.grad, dtype=float)
    if len(nu):
        g = g - nu @ np.asarray(lin.volume_jac, dtype=float)
    F = np.zeros((s.n_vertices, 3))
    F[free] = g.reshape(-1, 3)
    return F[verts]


def force_contact_angles(solution, constraint=0, *, vertices=None, body=None) -> dict:
    """The contact angle at each contact vertex from the discrete force balance (module
    docstring), radians through the liquid.

    Parameters
    ----------
    solution : SurfaceSolution
        A converged solve (``scene``, ``pressures``: every body's and held centroid's
        multiplier).
    constraint : int or str, default 0
        The constraint the contact line lies on (index or name).
    vertices : sequence of int, optional
        The contact vertices to measure (default: every inner vertex of the line,
        :func:`contact_line_vertices`); each must be one of those.
    body : str, optional
        The body whose facets' outward normals orient the line (default the first body).

    Returns
    -------
    dict
        ``vertices`` (k,), ``points`` (k, 3), ``angles`` (k,), ``weights`` (k,: each
        vertex's share of the line, half its two contact edges), in the order of
        :func:`contact_line_vertices` (or of ``vertices``).
    """
    s = solution.scene
    k = _constraint_index(s, constraint)
    verts, nbrs = contact_line_vertices(s, k)
    if vertices is not None:
        want = [int(v) for v in vertices]
        pos = {int(v): i for i, v in enumerate(verts)}
        bad = [v for v in want if v not in pos]
        if bad:
            raise ValueError(f"vertices {bad} are not inner contact vertices of constraint "
                             f"{s.constraints[k].name!r}")
        sel = [pos[v] for v in want]
    else:
        sel = list(range(len(verts)))
    if not s.bodies:
        raise ValueError("force_contact_angles: the surface has no body (nothing says which "
                         "side is the liquid)")
    names = [b.name for b in s.bodies]
    if body is not None and body not in names:
        raise ValueError(f"force_contact_angles: no body {body!r} (bodies: {names})")
    b = s.bodies[names.index(body) if body is not None else 0]
    sign = np.zeros(s.n_facets)
    sign[list(b.facets)] = b.signs
    from lisfem.assembly.problem import kernel_size
    from lisfem.assembly.surface_problem import level_set_kernel
    V = np.asarray(s.vertices, dtype=float)
    fv = np.asarray(s.facet_vertices)
    F = _vertex_forces(solution, k, verts)
    pts = np.empty((kernel_size(len(verts)), 3))
    pts[:] = V[verts[0]]
    pts[:len(verts)] = V[verts]
    n = np.asarray(level_set_kernel(s.constraints[k].formula)(pts)[1], dtype=float)[:len(verts)]
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    con = s.constraints[k]
    why = ("the surface's volumes use the symmetric field (x, y, z)/3" if s.symmetric_content
           else f"constraint {con.name!r} has a CONTENT integrand" if con.content is not None
           else f"constraint {con.name!r} is not a horizontal plane at the contact vertices"
           if np.any(np.abs(n[:, 2]) < 1.0 - 1e-12) else None)
    if why:
        raise ValueError(f"force_contact_angles: {why}: the volume's gradient normal to the "
                         "constraint is then not the pressure's share of the facets, and the "
                         "angle would be wrong at O(h); measured only on a horizontal plane "
                         "with the default volume field z dx dy")
    theta = np.empty(len(verts))
    for i, v in enumerate(verts):
        a, c = nbrs[i]
        nv = n[i]
        fs = np.flatnonzero(np.any(fv == v, axis=1))
        off = [w for w in set(fv[fs].ravel().tolist()) if w not in (v, a, c)]
        if not off:
            raise ValueError(f"force_contact_angles: contact vertex {v} has no facet off the "
                             "line")
        if (V[off].mean(axis=0) - V[v]) @ nv < 0:           # into the liquid
            nv = -nv
        t = V[c] - V[a]
        t = t - (t @ nv) * nv
        m = np.cross(t, nv)
        m /= np.linalg.norm(m)
        fb = [f for f in fs if sign[f] != 0]
        if not fb:
            raise ValueError(f"force_contact_angles: no facet of body {b.name!r} at contact "
                             f"vertex {v}")
        out = np.zeros(3)
        for f in fb:                                       # outward normals, area-weighted
            p = V[fv[f]]
            out += np.cross(p[1] - p[0], p[2] - p[0]) * sign[f]
        if out @ m < 0:                                    # m out of the wetted region
            m = -m
        theta[i] = math.atan2(-float(F[i] @ nv), float(F[i] @ m))
    bad = np.flatnonzero(~np.isfinite(theta))
    if len(bad):
        raise FloatingPointError(f"force_contact_angles: the angle at contact vertex "
                                 f"{int(verts[bad[0]])} is not finite")
    w = 0.5 * (np.linalg.norm(V[verts] - V[nbrs[:, 0]], axis=1)
               + np.linalg.norm(V[verts] - V[nbrs[:, 1]], axis=1))
    return dict(vertices=verts[sel], points=V[verts[sel]], angles=theta[sel], weights=w[sel])


def contact_angle_measures(solution, constraint=0, *, body=None) -> dict:
    """The drop measures of the force-balance angle (radians): ``theta_contact`` (the plain
    mean over the inner contact vertices: second order), ``theta_contact_spread`` (max - min
    over them: first order, set by the mesh's irregular vertices; 0 on an exact cap),
    ``theta_uphill`` / ``theta_downhill`` (the angle at the contact vertex of largest /
    smallest ``x``: second order where the mesh is regular there)."""
    r = force_contact_angles(solution, constraint, body=body)
    t = r["angles"]
    x = r["points"][:, 0]
    return dict(theta_contact=float(np.mean(t)), theta_contact_spread=float(np.ptp(t)),
                theta_uphill=float(t[int(np.argmax(x))]),
                theta_downhill=float(t[int(np.argmin(x))]))
