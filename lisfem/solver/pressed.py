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


__all__ = ["pressed_vertices", "pressed_rows", "PLANAR"]
