"""The angle of one interface at a triple line of a triangulated surface, from the discrete
force balance at each triple vertex (the Neumann triangle): second order in its mean.

At a triple line three interfaces meet (for an LIS droplet: droplet-gas ``wg``, oil-droplet
``ow`` and oil-gas ``og``); each edge of the line bounds one facet of each. The force with
which interface ``i`` pulls on a triple vertex ``v`` is that interface's share of the
Lagrangian's gradient,

    ``F_i = sum_{f in i, v in f} [ gamma_f dA_f/dx_v + sum_b s_bf integral_f q_b n_f phi_v dA ]``

(``phi_v`` the vertex's hat function, ``n_f`` the facet's unit normal, ``s_bf`` its sign in
body ``b``), ``q_b`` the body's pressure field in ``L = E - sum_b P_b V_b - sum_t f_t c_t``:
``q_b = -P_b + G rho_b z + w x_axis`` (gravity and :class:`SurfacePotential` terms) ``-
(f_t / V_b)(x_axis - C_t)`` for each held centroid ``C_t`` of the body (and ``-+ (f / V)
u . (x - C)`` for a held centroid distance, ``u`` the unit vector between the centroids). The
hat-function integrals are exact for the linear ``q_b`` on a flat facet (``A n (2 q_v + q_a +
q_b) / 12``); they are the physical shares, not the volume field's (``z dx dy`` splits a
body's gradient between its facets in another gauge), and over the closed star of a triple
vertex in each body they add up to the assembly's gradient exactly, so ``sum_i F_i`` is the
solver's residual plus the reaction of any constraint the vertex lies on (a meridian plane's:
along the line). For a smooth interface meeting the line, ``F_i = L_v gamma_i nu_i + O(h^3)``
in the mean, ``nu_i`` the interface's outward conormal and ``L_v`` the vertex's share of the
line: the pressure term cancels the O(h) tilt the facets' curvature gives the tension force
(as at a contact vertex, :mod:`lisfem.exact.surface_contact_angle`). So the angle of interface
``i`` to a plane of unit normal ``n`` (the substrate, default ``+z``) through the body it bounds
is

    ``theta_v = atan2(-F_i . n, F_i . m)``     (radians, in (0, pi))

with ``m`` the plane's direction normal to the line, out of that body (the body's outward
normals on the interface's facets at ``v`` have a positive component along ``m``). For the LIS
droplet's ``wg`` this is the apparent angle ``theta_app`` at each azimuth of the triple line.
The facets alone enter: an edge energy on the triple line (a line tension) is refused.

Hand-written (numpy, a few lines per term): the assembly's gradient is in the volume field's
gauge and is not split by interface.
"""

from __future__ import annotations

import math

import numpy as np

from lisfem.exact.surface_contact_angle import line_neighbours, line_order

__all__ = ["triple_line_vertices", "triple_line_forces", "triple_line_angles"]


def triple_line_vertices(surface) -> tuple:
    """``(vertices, neighbours)``: the vertices of the triple lines (the ends of the edges on
    exactly three facets) that have exactly two triple-line neighbours, ordered along the line
    where it is one closed loop (else by index); ``neighbours`` (k, 2) their two neighbours on
    the line in the same order. Raises ValueError when the surface has no such vertex."""
    fe = np.asarray(surface.facet_edges)
    count = np.bincount(fe.ravel(), minlength=surface.n_edges)
    E = np.asarray(surface.edges)
    te = np.flatnonzero(count == 3)
    if not len(te):
        raise ValueError("triple_line_vertices: no edge of the surface lies on three facets: "
                         "no triple line")
    nb = line_neighbours(E, te)
    good = sorted(v for v, w in nb.items() if len(w) == 2)
    if not good:
        raise ValueError("triple_line_vertices: no triple-line vertex has two triple-line "
                         "neighbours")
    order = line_order(nb, good)
    return np.array(order, dtype=np.int64), np.array([nb[v] for v in order], dtype=np.int64)


def _pressure_fields(solution) -> list:
    """``(const, lin)``: each body's pressure field ``q_b(x) = const[b] + lin[b] . x`` (module
    docstring), from the solution's multipliers and the surface's gravity and terms."""
    from lisfem.model import surface_centroid as sc
    s = solution.scene
    pres = solution.pressures
    names = [b.name for b in s.bodies]
    const = np.zeros(len(names))
    lin = np.zeros((len(names), 3))
    for i, b in enumerate(s.bodies):
        if b.pressure is not None:
            const[i] -= float(b.pressure)
        elif b.name in pres:
            const[i] -= float(pres[b.name])
        else:
            raise ValueError(f"triple_line_forces: the solution has no pressure for body "
                             f"{b.name!r}: the force balance needs every body's multiplier")
        lin[i, 2] += float(s.gravity) * float(b.density)
    for t in s.terms:
        if isinstance(t, sc.SurfacePotential):
            lin[names.index(t.body), t.index] += float(t.weight)
            continue
        if t.name not in pres:
            raise ValueError(f"triple_line_forces: the solution has no multiplier for the term "
                             f"{t.name!r}")
        f = float(pres[t.name])

        def vol(body):                                # the row's own volume (its facets')
            return sc.moment_and_volume(s, body, 0)[1]
        if isinstance(t, sc.SurfaceCentroid):
            i, v = names.index(t.body), vol(t.body)
            lin[i, t.index] -= f / v
            const[i] += f / v * t.value(s)
        elif isinstance(t, sc.SurfaceCentroidDistance):
            C = np.asarray(t.centroids(s), dtype=float)
            u = (C[0] - C[1]) / np.linalg.norm(C[0] - C[1])
            for bn, sg, c in ((t.body_a, 1.0, C[0]), (t.body_b, -1.0, C[1])):
                i, v = names.index(bn), vol(bn)
                lin[i] -= sg * f / v * u
                const[i] += sg * f / v * float(u @ c)
        else:
            raise ValueError(f"triple_line_forces: the term {t.name!r} "
                             f"({type(t).__name__}) has no pressure field here")
    return const, lin


def triple_line_forces(solution, vertices=None) -> dict:
    """The force with which each interface pulls on each triple vertex, per unit length of
    the line (module docstring).

    Parameters
    ----------
    solution : SurfaceSolution
        A converged solve, or anything with ``scene`` (a Surface) and ``pressures`` (every
        target body's and held term's multiplier).
    vertices : sequence of int, optional
        The triple vertices (default every one :func:`triple_line_vertices` finds); each must
        be one of those.

    Returns
    -------
    dict
        ``vertices`` (k,), ``neighbours`` (k, 2), ``points`` (k, 3), ``weights`` (k,: each
        vertex's share ``L_v`` of the line, half its two triple edges) and ``forces``:
        interface name -> (k, 3) array ``F_i / L_v`` (a tension: ``gamma_i`` times the
        interface's outward conormal at second order).
    """
    s = solution.scene
    verts, nbrs = triple_line_vertices(s)
    if vertices is not None:
        pos = {int(v): i for i, v in enumerate(verts)}
        bad = [int(v) for v in vertices if int(v) not in pos]
        if bad:
            raise ValueError(f"triple_line_forces: vertices {bad} are not inner triple-line "
                             "vertices")
        sel = np.array([pos[int(v)] for v in vertices], dtype=np.int64)
        verts, nbrs = verts[sel], nbrs[sel]
    fe = np.asarray(s.facet_edges)
    count = np.bincount(fe.ravel(), minlength=s.n_edges)
    for e in np.flatnonzero(count == 3):
        for j in s.edge_constraints[e] if len(s.edge_constraints) else ():
            if s.constraints[j].energy is not None:
                raise ValueError(f"triple_line_forces: triple-line edge {int(e)} carries the "
                                 f"energy of constraint {s.constraints[j].name!r}: a line force "
                                 "on no interface")
    V = np.asarray(s.vertices, dtype=float)
    fv = np.asarray(s.facet_vertices)
    tension = np.broadcast_to(np.asarray(s.facet_tension, dtype=float), (s.n_facets,))
    iface = (np.zeros(s.n_facets, dtype=int) if s.facet_interface is None
             else np.asarray(s.facet_interface))
    const, lin = _pressure_fields(solution)
    signs = np.zeros((len(s.bodies), s.n_facets))
    for i, b in enumerate(s.bodies):
        signs[i, list(b.facets)] = b.signs
    forces = {name: np.zeros((len(verts), 3)) for name in s.interface_names}
    for k, v in enumerate(verts):
        for f in np.flatnonzero(np.any(fv == v, axis=1)):
            j = int(np.flatnonzero(fv[f] == v)[0])
            p = V[fv[f]]
            pv, pa, pb = p[j], p[(j + 1) % 3], p[(j + 2) % 3]
            N = np.cross(pa - pv, pb - pv)                 # 2 A n (the facet's orientation)
            nn = N / np.linalg.norm(N)
            g = tension[f] * 0.5 * np.cross(nn, pb - pa)   # d(gamma A)/dx_v
            q = const[:, None] + lin @ np.array([pv, pv, pa, pb]).T   # (bodies, 4)
            g = g + (signs[:, f] @ q.sum(axis=1)) * N / 24.0   # A n (2 q_v + q_a + q_b) / 12
            forces[s.interface_names[iface[f]]][k] += g
    w = 0.5 * (np.linalg.norm(V[verts] - V[nbrs[:, 0]], axis=1)
               + np.linalg.norm(V[verts] - V[nbrs[:, 1]], axis=1))
    forces = {name: F / w[:, None] for name, F in forces.items()
              if np.any(np.isin(iface[np.any(np.isin(fv, verts), axis=1)],
                                [s.interface_names.index(name)]))}
    for name, F in forces.items():
        if not np.all(np.isfinite(F)):
            raise FloatingPointError(f"triple_line_forces: the force of interface {name!r} is "
                                     "not finite")
    return dict(vertices=verts, neighbours=nbrs, points=V[verts], weights=w, forces=forces)


def triple_line_angles(solution, vertices=None, *, interface="wg", body=None,
                       normal=(0.0, 0.0, 1.0)) -> dict:
    """The angle of ``interface`` to the plane of unit normal ``normal`` at each triple vertex,
    through ``body`` (default the first body with facets of the interface), from the discrete
    force balance (module docstring); radians.

    Returns :func:`triple_line_forces`'s dict plus ``angles`` (k,), ``azimuth`` (k,: about the
    line's mean point, radians, in the plane's frame for ``normal = +z``) and the scalars
    ``mean`` (the plain mean over the vertices), ``weighted_mean`` (weighted by ``weights``) and
    ``spread`` (max - min)."""
    s = solution.scene
    if interface not in s.interface_names:
        raise ValueError(f"triple_line_angles: no interface {interface!r} (interfaces: "
                         f"{list(s.interface_names)})")
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise ValueError(f"triple_line_angles: normal must be a finite nonzero 3-vector, not "
                         f"{normal!r}")
    n = n / np.linalg.norm(n)
    r = triple_line_forces(solution, vertices)
    if interface not in r["forces"]:
        raise ValueError(f"triple_line_angles: interface {interface!r} has no facet at the "
                         "triple line")
    ii = s.interface_names.index(interface)
    iface = (np.zeros(s.n_facets, dtype=int) if s.facet_interface is None
             else np.asarray(s.facet_interface))
    mine = np.flatnonzero(iface == ii)
    cand = [b for b in s.bodies if set(b.facets) & set(mine.tolist())]
    if body is not None:
        cand = [b for b in s.bodies if b.name == body]
        if not cand:
            raise ValueError(f"triple_line_angles: no body {body!r} (bodies: "
                             f"{[b.name for b in s.bodies]})")
    if not cand:
        raise ValueError(f"triple_line_angles: no body has facets of interface {interface!r}: "
                         "nothing says which side the angle is measured through")
    b = cand[0]
    sign = np.zeros(s.n_facets)
    sign[list(b.facets)] = b.signs
    V = np.asarray(s.vertices, dtype=float)
    fv = np.asarray(s.facet_vertices)
    F = r["forces"][interface]
    verts, nbrs = r["vertices"], r["neighbours"]
    theta = np.empty(len(verts))
    for k, v in enumerate(verts):
        t = V[nbrs[k, 1]] - V[nbrs[k, 0]]
        t = t - (t @ n) * n
        m = np.cross(t, n)
        m /= np.linalg.norm(m)
        fs = [f for f in np.flatnonzero(np.any(fv == v, axis=1)) if iface[f] == ii and sign[f]]
        if not fs:
            raise ValueError(f"triple_line_angles: no facet of interface {interface!r} in body "
                             f"{b.name!r} at triple vertex {int(v)}")
        out = sum(sign[f] * np.cross(V[fv[f, 1]] - V[fv[f, 0]], V[fv[f, 2]] - V[fv[f, 0]])
                  for f in fs)
        if out @ m < 0:
            m = -m
        theta[k] = math.atan2(-float(F[k] @ n), float(F[k] @ m))
    if not np.all(np.isfinite(theta)):
        raise FloatingPointError("triple_line_angles: an angle is not finite")
    c = r["points"].mean(axis=0)
    e1 = np.cross(n, [1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
    e1 = np.cross(e1, n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    d = r["points"] - c
    az = np.arctan2(d @ e2, d @ e1)
    w = r["weights"]
    return dict(r, angles=theta, azimuth=az, mean=float(theta.mean()),
                weighted_mean=float(w @ theta / w.sum()), spread=float(np.ptp(theta)))
