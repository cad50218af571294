"""Faces pressed flat on a plane: the exact null in-plane modes of their interior vertices.

A vertex held on a plane (an equality level set or an active wall) whose facets all lie in
that plane, and which ends no border edge, can slide within the plane without changing any
facet tension's total area (the star is a planar polygon whose border stays put) or any
body's content (coplanar facets' contents are a linear function of their projected areas,
whose sum is fixed by the same border): two exact null directions of the energy and the
volumes, to all orders while no facet turns over. A drop squeezed between two plates with its
faces on them has two per interior vertex of each face.

Exact null directions make the inertia of the Hessian undefined in them: their eigenvalues are
round-off, of either sign (measured: 1 or 2 "negative" at the same state of a drop pressed on
a wall). :func:`pressed_rows` gives, for each such vertex, the two rows of its in-plane
directions; the inertia counts of :mod:`lisfem.solver.tangential` (the step's shift and the
true-minimum test) add them to the local level-set rows, so the count is of the Hessian on the
complement of those null directions, where it is defined. As the directions are exact null
directions of the energy and of the volumes (``H d = 0`` on the rows' tangent space), a state
positive definite on their complement is a minimum of the discrete energy: its mesh inside the
pressed face is one of a continuum of equivalent ones (the solver's steps leave those vertices
where they are, their gradient being zero). The Newton step itself is unchanged (the
tangential shift keeps it regular in those directions while it does not vanish).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.problem import kernel_size
from lisfem.assembly.surface_problem import SurfaceProblem, level_set_kernel

#: a star is planar when every facet normal is parallel to the plane's normal to this (sine)
PLANAR = 1e-9


def pressed_vertices(prob: SurfaceProblem, coords) -> list:
    """``[(vertex, constraint, normal)]``: the free vertices whose every facet lies in the
    plane of one of their level-set rows (the rows of ``prob``: equalities and active walls),
    with every facet vertex on that constraint's rows or fixed, the vertex on no border edge,
    and every facet normal parallel to the constraint's gradient at the vertex (sine below
    :data:`PLANAR`); ``normal`` is that unit gradient."""
    s = prob.surface
    if not prob.m:
        return []
    X = np.asarray(coords, dtype=np.float64)
    fv = np.asarray(s.facet_vertices)
    nv = s.n_vertices
    rows = np.array(prob.cons_vertices, dtype=np.int64).reshape(-1, 2)
    cons = np.unique(rows[:, 1])
    on = np.zeros((nv, len(cons)), bool)                  # vertex on a row of constraint k
    on[rows[:, 0], np.searchsorted(cons, rows[:, 1])] = True
    fixed = ~prob.free
    if fixed.any():
        for k, c in enumerate(cons.tolist()):
            on[:, k] |= fixed & np.array([c in cs for cs in s.vertex_constraints])
    allon = on[fv].all(axis=1)                            # (F, k): facet in constraint k
    if not allon.any():
        return []
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    border = np.zeros(nv, bool)
    border[np.asarray(s.edges)[count == 1].ravel()] = True
    degree = np.bincount(fv.ravel(), minlength=nv)
    normals = np.cross(X[fv[:, 1]] - X[fv[:, 0]], X[fv[:, 2]] - X[fv[:, 0]])
    out = []
    for k, c in enumerate(cons.tolist()):
        if not allon[:, k].any():
            continue
        inside = np.bincount(fv[allon[:, k]].ravel(), minlength=nv)
        has_row = np.zeros(nv, bool)
        has_row[rows[rows[:, 1] == c, 0]] = True
        cand = np.flatnonzero(has_row & ~border & (degree > 0) & (inside == degree))
        if not len(cand):
            continue
        pts = np.empty((kernel_size(len(cand)), 3))
        pts[:] = X[cand[0]]
        pts[:len(cand)] = X[cand]
        g = np.asarray(level_set_kernel(s.constraints[c].formula)(pts)[1])[:len(cand)]
        gn = np.linalg.norm(g, axis=1)
        ok = gn > 0
        u = g / np.where(ok, gn, 1.0)[:, None]
        slot = -np.ones(nv, dtype=np.int64)
        slot[cand] = np.arange(len(cand))
        faces = np.flatnonzero(allon[:, k])
        n = normals[faces]
        nn = np.linalg.norm(n, axis=1)
        for j in range(3):                  # each facet against the plane at its candidates
            sl = slot[fv[faces, j]]
            sel = sl >= 0
            bad = (nn[sel] == 0) | (np.linalg.norm(np.cross(n[sel], u[sl[sel]]), axis=1)
                                    > PLANAR * nn[sel])
            ok[sl[sel][bad]] = False
        out.extend((int(v), int(c), u[i]) for i, v in enumerate(cand) if ok[i])
    return out


def pressed_rows(prob: SurfaceProblem, coords, keep=None) -> sp.csr_matrix:
    """The in-plane rows of :func:`pressed_vertices`: two per vertex (an orthonormal basis of
    the plane), over the unknowns ``keep`` (default all); a vertex with an unknown outside
    ``keep`` (a gauge pin) gets none (its rows would be dependent on its level-set row).
    Shape ``(rows, len(keep))``."""
    keep = np.arange(prob.n) if keep is None else np.asarray(keep)
    col = -np.ones(prob.n, dtype=np.int64)
    col[keep] = np.arange(len(keep))
    r, cidx, val = [], [], []
    k = 0
    done = set()
    for v, _, u in pressed_vertices(prob, coords):
        d = prob.dof[v]
        if v in done or np.any(d < 0) or np.any(col[d] < 0):
            continue
        done.add(v)
        a = np.eye(3)[int(np.argmin(np.abs(u)))]
        t1 = np.cross(u, a)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(u, t1)
        for t in (t1, t2):
            r += [k] * 3
            cidx += col[d].tolist()
            val += t.tolist()
            k += 1
    return sp.csr_matrix((val, (r, cidx)), shape=(k, len(keep)))


def _star_topology(prob: SurfaceProblem):
    """``(blocked, degree)`` per vertex of ``prob``'s surface: on a border edge, a level-set
    row, a constraint or a parametric boundary; and its number of facets. Topology only, so
    found once per problem (the Newton step asks at every iteration)."""
    cached = getattr(prob, "_star_topology", None)
    if cached is not None:
        return cached
    s = prob.surface
    nv = s.n_vertices
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    blocked = np.zeros(nv, bool)
    blocked[np.asarray(s.edges)[count == 1].ravel()] = True
    blocked[[v for v, _ in prob.cons_vertices]] = True
    blocked |= np.array([len(cs) > 0 for cs in s.vertex_constraints], dtype=bool) \
        if len(s.vertex_constraints) == nv else False
    vb = getattr(s, "vertex_boundary", None)
    if vb is not None and len(vb) == nv:
        blocked |= np.asarray(vb) >= 0
    degree = np.bincount(np.asarray(s.facet_vertices).ravel(), minlength=nv)
    prob._star_topology = (blocked, degree)
    return blocked, degree


def flat_star_vertices(prob: SurfaceProblem, coords, grad, jac, keep=None,
                       hess=None) -> list:
    """``[(vertex, normal u, t1, t2)]``: the free vertices whose stars are flat and on nothing
    else, with their star's unit normal and an orthonormal basis ``t1, t2`` of its plane, each
    vertex's unknowns all in ``keep`` (default all).

    A vertex on no level set and no parametric boundary, on no border edge, every unknown of it
    in ``keep`` (no gauge pin), whose facets' normals are all parallel to their mean (sine below
    :data:`PLANAR`), and along whose in-plane directions ``e`` the energy gradient ``grad (n,)``
    and the rows' Jacobian ``jac (r, n)`` vanish (``|g . e|`` and each ``|J e|`` at most
    :data:`PLANAR` times their vertex's largest entry, or round-off where that is 0): sliding
    it in the plane changes no area and no content to first order (the star's planar region is
    fixed by its border). Such directions are null in the energy where the star's net content
    weight in the Lagrangian is 0 (the free double bubble's flat shared wall at equal
    pressures), and there a Newton step's component along them is left to round-off and to the
    coupling with the rest of the mesh: the vertex drifts until a facet collapses (measured:
    the double bubble's wall centre, 0.35 in 7 steps; docs/surface-model.md). The Newton step
    holds those null in its Hessian (:func:`lisfem.solver.tangential.run`); no stationary point
    changes, because convergence is judged by the full residual, in which these unknowns take
    part.

    With ``hess`` (the Hessian of the Lagrangian ``(n, n)``), only the directions that are also
    null in it (``|H e|`` at most :data:`PLANAR` times the largest entry of ``H``, one sparse
    product for all) are returned: those the step holds and the true-minimum test may leave
    out, as for pressed faces."""
    s = prob.surface
    keep = np.arange(prob.n) if keep is None else np.asarray(keep)
    col = -np.ones(prob.n, dtype=np.int64)
    col[keep] = np.arange(len(keep))
    X = np.asarray(coords, dtype=np.float64)
    fv = np.asarray(s.facet_vertices)
    nv = s.n_vertices
    blocked, degree = _star_topology(prob)
    normals = np.cross(X[fv[:, 1]] - X[fv[:, 0]], X[fv[:, 2]] - X[fv[:, 0]])
    nn = np.linalg.norm(normals, axis=1)
    g = np.asarray(grad, dtype=np.float64)
    J = np.atleast_2d(np.asarray(jac, dtype=np.float64)) if jac is not None else None
    H = None if hess is None else sp.csr_matrix(hess)
    hmax = float(abs(H).max()) if H is not None and H.nnz else 0.0
    eps = np.finfo(float).eps
    # the flat stars, vectorised: each vertex's mean normal and its facets' largest sine to it
    mean = np.zeros((nv, 3))
    for j in range(3):
        np.add.at(mean, fv[:, j], normals)
    mn = np.linalg.norm(mean, axis=1)
    unit = np.divide(mean, mn[:, None], out=np.zeros_like(mean), where=mn[:, None] > 0)
    worst = np.zeros(nv)
    for j in range(3):
        sine = np.linalg.norm(np.cross(normals, unit[fv[:, j]]), axis=1) \
            / np.where(nn > 0, nn, 1.0)
        sine[nn == 0] = np.inf
        np.maximum.at(worst, fv[:, j], sine)
    out = []
    for v in np.flatnonzero(~blocked & (degree > 0) & (mn > 0) & (worst <= PLANAR)):
        d = prob.dof[v]
        if np.any(d < 0) or np.any(col[d] < 0):
            continue
        u = unit[v]
        a = np.eye(3)[int(np.argmin(np.abs(u)))]
        t1 = np.cross(u, a)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(u, t1)
        gv = g[d]
        ok = True
        for t in (t1, t2):
            if abs(gv @ t) > PLANAR * float(np.abs(gv).max()) + 16 * eps:
                ok = False
            if J is not None and J.shape[0]:
                Jv = J[:, d]
                if np.any(np.abs(Jv @ t) > PLANAR * np.abs(Jv).max(axis=1) + 16 * eps):
                    ok = False
        if ok:
            out.append((int(v), u, t1, t2))
    if H is None or not out:
        return out
    # null in the Hessian too: |H e| for every candidate direction at once (one sparse product)
    cols = np.repeat(np.arange(2 * len(out)), 3)
    rows = np.concatenate([np.tile(prob.dof[v], 2) for v, *_ in out])
    vals = np.concatenate([np.r_[t1, t2] for _, _, t1, t2 in out])
    E = sp.csr_matrix((vals, (rows, cols)), shape=(prob.n, 2 * len(out)))
    He = abs(H @ E).max(axis=0).toarray().ravel()
    return [rec for i, rec in enumerate(out) if max(He[2 * i], He[2 * i + 1]) <= PLANAR * hmax]


def flat_star_rows(prob: SurfaceProblem, coords, grad, jac, keep=None,
                   hess=None) -> sp.csr_matrix:
    """The rows of :func:`flat_star_vertices`: two per vertex (its in-plane directions
    ``t1, t2``), over the unknowns ``keep`` (default all). Shape ``(rows, len(keep))``."""
    keep = np.arange(prob.n) if keep is None else np.asarray(keep)
    col = -np.ones(prob.n, dtype=np.int64)
    col[keep] = np.arange(len(keep))
    r, cidx, val = [], [], []
    k = 0
    for v, _, t1, t2 in flat_star_vertices(prob, coords, grad, jac, keep, hess):
        for t in (t1, t2):
            r += [k] * 3
            cidx += col[prob.dof[v]].tolist()
            val += t.tolist()
            k += 1
    return sp.csr_matrix((val, (r, cidx)), shape=(k, len(keep)))


def centre_null_stars(prob: SurfaceProblem, coords, lin, keep=None):
    """``(coords, moved)``: each vertex of :func:`flat_star_vertices` whose in-plane
    directions are null in the Lagrangian ``lin`` (its Hessian checked) moved within its star's
    plane to the mean of its neighbours' projections, where no facet of its star turns over or
    loses more than half its area; ``moved`` the number moved. Along exact null directions the
    energy and every row are unchanged, so a converged state stays one (to round-off: the
    caller solves again from it); what changes is only where the vertex sits in a continuum of
    equal minima, which the Newton path would otherwise choose (the free double bubble's flat
    wall: its centre drifted until a facet collapsed)."""
    s = prob.surface
    X = np.array(coords, dtype=np.float64)
    fv = np.asarray(s.facet_vertices)
    moved = 0
    for v, u, _, _ in flat_star_vertices(prob, X, lin.grad, lin.volume_jac, keep, lin.hess):
        star = fv[np.any(fv == v, axis=1)]
        link = np.unique(star[star != v])
        step = X[link].mean(axis=0) - X[v]
        step -= (step @ u) * u
        before = np.cross(X[star[:, 1]] - X[star[:, 0]], X[star[:, 2]] - X[star[:, 0]]) @ u
        Y = X.copy()
        Y[v] = X[v] + step
        after = np.cross(Y[star[:, 1]] - Y[star[:, 0]], Y[star[:, 2]] - Y[star[:, 0]]) @ u
        if np.all(np.sign(after) == np.sign(before)) and np.all(np.abs(after)
                                                              >= 0.5 * np.abs(before)):
            X = Y
            moved += 1
    return X, moved


__all__ = ["pressed_vertices", "pressed_rows", "flat_star_vertices", "flat_star_rows",
           "centre_null_stars", "PLANAR"]
