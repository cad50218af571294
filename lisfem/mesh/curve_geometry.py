"""Geometry measured on a solved curve: circle fits and the vertex path of an interface.

``circle_through`` (three points), ``fit_circle`` (least squares), ``signed_fit3`` /
``signed_lsq`` (those radii with a sign from the path's turning direction) and
``interface_path`` (an interface's vertices walked from one end). The quantities a layer measures
on its scenes are built from these (e.g. :func:`lisfem.lis.measure_lis`).
"""

from __future__ import annotations

import numpy as np


def circle_through(p0, p1, p2):
    """Centre and radius of the circle through three points (radius inf if collinear)."""
    a, b, c = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if d == 0:
        return np.array([np.inf, np.inf]), np.inf
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def fit_circle(points):
    """Least-squares (geometric) circle fit: ``(centre, radius)``.

    The algebraic Kasa fit starts Gauss-Newton on the orthogonal distances ``|p_i - c| - R``
    (a 3-unknown problem written out in numpy: ``scipy.optimize.least_squares`` gives the same
    answer at 20x the overhead, which dominated the per-level cost of error estimates).
    """
    P = np.asarray(points, dtype=float)
    A = np.column_stack([2 * P, np.ones(len(P))])
    b = (P ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    p = np.r_[sol[:2], np.sqrt(max(sol[2] + sol[:2] @ sol[:2], 0.0))]
    # converged when the step is at the round-off of the coordinates (not of the arc's size:
    # a tiny ridge far from the origin never gets below that)
    scale = max(float(np.ptp(P, axis=0).max()), float(np.abs(P).max())) or 1.0
    for _ in range(50):
        d = P - p[:2]
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist == 0, 1e-300, dist)
        r = dist - p[2]
        J = np.column_stack([-d / dist[:, None], -np.ones(len(P))])
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        p = p + step
        if np.max(np.abs(step)) <= 4 * np.finfo(float).eps * max(scale, abs(p[2])):
            break
    return p[:2], float(abs(p[2]))


def circle_fit_objective(theta, P, xp=np):
    """The least-squares circle objective ``1/2 sum (|p - c| - R)^2`` that :func:`fit_circle`
    minimises, in ``theta = (cx, cy, R)``; ``xp`` the array module (``jax.numpy`` for its
    derivatives in the differentiable measures)."""
    d = P - theta[:2]
    return 0.5 * xp.sum((xp.sqrt(xp.sum(d * d, axis=1)) - theta[2]) ** 2)


def circle_fit_hessian(P, theta):
    """The Hessian of :func:`circle_fit_objective` in ``(cx, cy, R)`` at ``theta`` (NumPy): ``H_cc = sum u u^T +
    (r/d)(I - u u^T)``, ``H_cR = sum u``, ``H_RR = len(P)``, with ``d = |p - c|``,
    ``u = (p - c)/d``, ``r = d - R``. Its inverse at the fit is what the differentiable
    measures hold constant in their one Newton step from the converged fit."""
    diff = np.asarray(P, float) - theta[:2]
    dist = np.linalg.norm(diff, axis=1)
    u = diff / dist[:, None]
    w = (dist - theta[2]) / dist
    uu = u[:, :, None] * u[:, None, :]
    H = np.zeros((3, 3))
    H[:2, :2] = uu.sum(axis=0) + (w[:, None, None] * (np.eye(2) - uu)).sum(axis=0)
    H[:2, 2] = H[2, :2] = u.sum(axis=0)
    H[2, 2] = len(P)
    return H


def turn_sign(P, centre):
    """+1 if the path P turns counter-clockwise about ``centre`` (centre on its left)."""
    t = P[-1] - P[0]
    w = centre - 0.5 * (P[0] + P[-1])
    return 1.0 if t[0] * w[1] - t[1] * w[0] > 0 else -1.0


def interface_path(scene, name: str, start: int) -> np.ndarray:
    """Vertex indices of interface ``name`` walked from vertex ``start``.

    When the interface is one chain of :func:`lisfem.mesh.chains` (cached per topology) that
    ends at ``start``, that chain is the path; otherwise the edges are walked."""
    from lisfem.mesh.topology import chains

    k = scene.interface_names.index(name) if name in scene.interface_names else None
    if k is not None:
        n_if = int(np.count_nonzero(scene.edge_interface == k))
        for ch in chains(scene):
            if len(ch.edges) == n_if and scene.edge_interface[ch.edges[0]] == k and \
                    start in (ch.vertices[0], ch.vertices[-1]) and not ch.closed:
                v = np.array(ch.vertices)
                return v if ch.vertices[0] == start else v[::-1]
    E = scene.edges[scene.interface_edges(name)]
    adj: dict = {}
    for a, b in E:
        adj.setdefault(int(a), []).append(int(b))
        adj.setdefault(int(b), []).append(int(a))
    if start not in adj:
        raise ValueError(f"vertex {start} is not on interface {name!r}")
    path, prev = [start], None
    while True:
        nxt = [v for v in adj[path[-1]] if v != prev]
        if not nxt or len(path) > len(E):
            break
        prev = path[-1]
        path.append(nxt[0])
    return np.array(path)


def signed_fit3(P, positive_turn) -> float:
    """Radius of the circle through the end and middle points of the path ``P``, positive when
    the path turns in the direction ``positive_turn`` (+1 counter-clockwise, -1 clockwise)."""
    c, R = circle_through(P[0], P[len(P) // 2], P[-1])
    return R * (1 if turn_sign(P, c) == positive_turn else -1)


def signed_lsq(P, positive_turn) -> float:
    """Least-squares circle radius of the path ``P``, signed as :func:`signed_fit3`."""
    c, R = fit_circle(P)
    return R * (1 if turn_sign(P, c) == positive_turn else -1)


def path_dofs(scene, path) -> np.ndarray:
    """The element dofs ``(k, n_dofs)`` of the edges joining consecutive vertices of ``path``,
    along the path (an edge run backwards has its dofs reversed)."""
    from lisfem.model.elements import element_of
    path = np.asarray(path)
    el = element_of(scene)
    if not el.n_dofs:
        return el.no_dofs(max(0, len(path) - 1))
    index = {}
    for e, (a, b) in enumerate(scene.edges):
        index[(int(a), int(b))] = (e, 1.0)
        index[(int(b), int(a))] = (e, -1.0)
    found = [index[(int(a), int(b))] for a, b in zip(path[:-1], path[1:])]
    if not found:
        return el.no_dofs(0)
    e, s = zip(*found)
    return el.oriented(scene.edge_dofs[list(e)], np.array(s))


def path_turning(scene, path) -> np.ndarray:
    """Turning angles of the edges joining consecutive vertices of ``path``, along the path
    (an arc edge run backwards turns the other way); zeros for straight edges."""
    d = path_dofs(scene, path)
    return d[:, 0] if d.shape[1] else np.zeros(len(d))


def path_points(scene, path, per_edge: int = 16) -> np.ndarray:
    """Points along the vertex path: the vertices for straight edges; for curved edges
    ``per_edge`` points per edge, exactly on its curve (the vertices included)."""
    from lisfem.model.elements import element_of
    V = np.asarray(scene.vertices)[np.asarray(path)]
    return element_of(scene).chain_polyline(V, path_dofs(scene, path), per_edge)


def start_tangent(scene, path) -> np.ndarray:
    """Unit tangent of the curve at the first vertex of ``path``, pointing along it: the first
    edge's direction, turned by the element's angle from chord to tangent (an arc: minus half
    its turning angle)."""
    from lisfem.model.elements import element_of
    V = np.asarray(scene.vertices)
    d = V[path[1]] - V[path[0]]
    a = float(element_of(scene).start_turn(path_dofs(scene, path[:2]))[0])
    t = np.array([np.cos(a) * d[0] - np.sin(a) * d[1], np.sin(a) * d[0] + np.cos(a) * d[1]])
    return t / np.linalg.norm(t)
