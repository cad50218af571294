"""Where the fixed vertices of a refined mesh go when a SOAPFILM file's PARAMETER moves the
file's fixed vertices (a PARAMETER in a vertex's coordinates or a BOUNDARY's formula): the data
half of a sensitivity or sweep in such a PARAMETER (:func:`lisfem.model.surface_parameters.
with_data_of` puts the re-read file's other data on the mesh;
:func:`lisfem.solver.surface_sensitivity.interim_sensitivities` differences them).

Refinement (:func:`lisfem.mesh.triangles.refine`) appends the midpoint of every edge, fixed
when the edge is and projected on its level sets, so the fixed vertices a level adds lie on
chains of fixed edges between the file's fixed vertices; on each chain the interior vertex
made first (the lowest index) is the midpoint of the chain's ends, and so on down each half.
Hand-written (a few chains of a mesh; no library holds a refinement's history).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["with_fixed_vertices_of", "MIDPOINT_TOL"]


#: a refined fixed vertex is the (projected) midpoint of two fixed neighbours to this fraction
#: of the size (the same arithmetic as the refinement's: measured 0 .. 1e-16)
MIDPOINT_TOL = 1e-10


def with_fixed_vertices_of(base, fresh, reference):
    """``base`` (a level of the file's mesh: the file's vertices first, in its order, then
    those refinement appended) with its FIXED vertices where ``fresh`` (the file re-read at
    other PARAMETER values) puts them; ``reference`` is the file's surface at ``base``'s
    values (``fresh``'s mesh). Free vertices are a start, not data: they are kept. A fixed
    vertex of the file moves to ``fresh``'s place, one on a
    BOUNDARY to ``fresh``'s curve at its parameter, one refinement made in a fixed edge
    (the midpoint of two fixed neighbours projected on its level sets, as
    :func:`lisfem.mesh.triangles.refine` makes it, to :data:`MIDPOINT_TOL` of the size) to the
    midpoint of its neighbours' new places projected on ``base``'s level sets (``fresh``'s,
    after :func:`with_data_of`; in index order: refinement appends). Returns ``base`` itself
    when ``fresh`` moves no vertex of ``reference``. Raises ``ValueError`` naming a fixed
    vertex whose new place is not known that way (not a refined midpoint of fixed neighbours),
    or a mesh whose first vertices are not the file's."""
    V0, V1 = (np.asarray(x.vertices, dtype=float) for x in (reference, fresh))
    if V0.shape != V1.shape:
        raise ValueError(f"the re-read file has {len(V1)} vertices, not {len(V0)}: its fixed "
                         f"vertices cannot be matched")
    fixed_ref = np.asarray(reference.fixed, bool)
    if not np.any(V1[fixed_ref] != V0[fixed_ref]):
        return base              # (a free vertex's coordinates are a start, not data)
    X = np.array(base.vertices, dtype=float)
    fixed = np.asarray(base.fixed, bool)
    n0 = len(V0)
    size = float(np.ptp(X, axis=0).max()) or 1.0
    if len(X) < n0 or np.max(np.abs(X[:n0][fixed_ref] - V0[fixed_ref]), initial=0.0) > \
            MIDPOINT_TOL * size:
        raise ValueError("the mesh's first vertices are not the file's fixed vertices: the "
                         "PARAMETER's vertex motion cannot be put on it")
    out = X.copy()
    out[:n0][fixed_ref] = V1[fixed_ref]
    vb = np.asarray(base.vertex_boundary)
    vp = np.asarray(base.vertex_parameter)
    vc = base.vertex_constraints
    before = replace(base, constraints=reference.constraints)    # the levels' own level sets
    gen = np.zeros(len(X), np.int64)          # 0: the file's vertices; a midpoint: 1 + its ends'
    made = []                                 # (vertex, end, end) of each refined midpoint

    # the refined fixed vertices lie on chains of fixed edges between the file's vertices;
    # on a chain, the interior vertex made first (the lowest index) is the midpoint of the
    # chain's ends, and so on down each half (refinement halves every fixed edge)
    nbrs: dict = {}
    efix = np.asarray(base.edge_fixed, bool)
    for e, (u, w) in enumerate(np.asarray(base.edges)):
        if efix[e] and fixed[u] and fixed[w]:
            nbrs.setdefault(int(u), []).append(int(w))
            nbrs.setdefault(int(w), []).append(int(u))
    done = np.zeros(len(X), bool)
    done[:n0] = True

    def place(seg):               # the chain's hierarchy (indices only)
        if len(seg) <= 2:
            return
        k = 1 + int(np.argmin(seg[1:-1]))
        i, u, w = seg[k], seg[0], seg[-1]
        gen[i] = 1 + max(gen[u], gen[w])
        made.append((i, u, w))
        done[i] = True
        place(seg[:k + 1])
        place(seg[k:])

    def onward(prev, i):          # the chain's next vertex: the neighbour straight on
        d0 = X[prev] - X[i]
        best, cos = None, -0.5
        for j in nbrs.get(i, []):
            if j != prev:
                d1 = X[j] - X[i]
                c = float(d0 @ d1) / (np.linalg.norm(d0) * np.linalg.norm(d1) or 1.0)
                if c < cos:
                    best, cos = j, c
        if best is None:
            raise ValueError(f"fixed vertex {i + 1} of the refined mesh has no fixed edge "
                             f"going on from vertex {prev + 1}: where the PARAMETER moves it "
                             f"is not known")
        return best

    progress = True
    while progress:                # the file's edges first, then those between their midpoints
        progress = False
        for start in np.flatnonzero(done).tolist():
            for c in nbrs.get(start, []):
                if done[c]:
                    continue
                seg = [start, c]
                while not done[seg[-1]]:
                    seg.append(onward(seg[-2], seg[-1]))
                    if len(seg) > len(X):
                        raise ValueError("a chain of fixed edges closes on itself")
                place(seg)
                progress = True
    left = np.flatnonzero(fixed & ~done & (vb < 0))
    if len(left):
        raise ValueError(f"fixed vertex {left[0] + 1} of the refined mesh is on no chain of "
                         f"fixed edges between the file's vertices: where the PARAMETER moves "
                         f"it is not known")
    on_curve = np.flatnonzero(fixed & (vb >= 0))
    on_curve = on_curve[on_curve >= n0]
    for i in on_curve:                                  # a BOUNDARY's: at its curve's point
        out[i] = fresh.boundaries[int(vb[i])].point(vp[i])

    def midpoints(surface, P, rows):     # refined midpoints as refine makes them (projected)
        q = np.array([0.5 * (P[u] + P[w]) for _, u, w in rows])
        on = [k for k, (i, _, _) in enumerate(rows) if vc[i]]
        if on:
            from lisfem.mesh.triangles import project_points
            q[on] = project_points(surface, q[on], [tuple(vc[rows[k][0]]) for k in on],
                                   [f"fixed vertex {rows[k][0] + 1}" for k in on])
        return q

    for g in range(1, int(gen.max(initial=0)) + 1):     # a generation at a time (batched)
        rows = [r for r in made if gen[r[0]] == g and vb[r[0]] < 0]
        if not rows:
            continue
        idx = np.array([i for i, _, _ in rows])
        off = np.max(np.abs(midpoints(before, X, rows) - X[idx]), axis=1)
        if np.any(off > MIDPOINT_TOL * size):
            i, u, w = rows[int(np.argmax(off))]
            raise ValueError(f"fixed vertex {i + 1} of the refined mesh is not the midpoint "
                             f"of its chain's ends {u + 1} and {w + 1} (projected on its "
                             f"constraints): where the PARAMETER moves it is not known")
        out[idx] = midpoints(base, out, rows)
    return replace(base, vertices=out)
