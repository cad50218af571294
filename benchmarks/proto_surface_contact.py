"""Prototype: a drop on a plane (a contact line) under Newton/KKT: why table 6 stalled, the fix.

A measurement for the design of the 3D surface model (docs/surface-model.md, table 6 and the
contact-line recipe), not the model: numpy/scipy/jax only, no lisfem imports. It reuses the
meshes, kernels and bordered solve of ``proto_surface_tangential.py`` (beside this file).

Problem (mound.fe without gravity): a drop of volume ``V0 = 1`` on the plane ``z = 0``, energy =
area of the free surface + Surface Evolver's contact edge integral of ``w = (-k y, 0, 0)``,
``k = -cos(theta)``, along the contact edges (``k`` times the wetted area; its Hessian, constant
and bilinear in (x, y), is added exactly). Exact minimiser: the spherical cap of contact angle
``theta``; ``E = 3.838316585355`` at 90 deg, ``1.872573188425`` at 45 deg; pressure ``P = 2/R``
(``P = dE/dV``), contact radius ``a = R sin(theta)``.

The contact line: the contact vertices' ``z`` is eliminated (``z = 0`` is linear, so eliminating
it is the level-set row solved exactly; the row's multiplier, the wall's normal force on a vertex,
is the z-component of the KKT residual there, ``check_state``), their (x, y) are free. The other
vertices must stay in ``z >= 0`` (a one-sided wall: the ``fixed`` solver's line search rejects a
trial point below it, and a level with a free vertex on the plane is not counted as converged).

Two solvers (``--solver``):

* ``legacy``: ``proto_surface_tangential.newton`` (method ``tshift``), as table 6 was measured:
  a direction is accepted only if its curvature in the *unshifted* Hessian is positive, and a
  step shortened by the h/2 bound raises the Levenberg shift for the next iteration.
* ``fixed``: the exact-Hessian step ``(H + (mu_k + tau) T + lev I) dx = -g`` on the tangent space
  of the volume row. ``T`` is the tangential projector, ``I - n n^T`` at a free vertex and
  ``t t^T`` (the contact line's unit tangent, within the plane) at a contact vertex;
  ``mu_k = min(1, r_k)``. The shifted bordered matrix must have the inertia of a minimum (its
  LDL^T pivots from SuperLU in symmetric mode, counted by Sylvester's law): while it has not,
  the extra tangential shift ``tau`` is raised (by 4, from 1e-4 of the mean Hessian diagonal,
  up to 100 times it), then the Levenberg shift ``lev``; so the step descends on a convex model
  also at a saddle, and negative curvature in the soft tangential modes is damped rather than
  followed. The step itself comes from the pivoted solve (the unpivoted LDL^T is for the count
  only: its solves were measured to stop the residual at 1e-9). No vertex moves more than h/2
  per step (h the mean edge length); Armijo backtracking on the energy after projection back
  onto the volume (below a residual of 1e-6, a step that lowers the residual by 10% is taken: the
  energy's change is then at round-off); both shifts are divided by 4 after each step and
  ``lev`` is raised by 4 only when backtracking shortened the step (the h/2 bound alone leaves
  it); past 1e10 times the mean Hessian diagonal the solve stops ("line search failed").

Start (``--start``): ``cube``, mound.fe's open cube as table 6 was first measured (its squares
split in four about their centres: 4 vertices on the contact line, the cube's bottom corners,
each with 4 facets), or ``re``, the same after mound.fe's own ``re`` (``refine edges where
on_constraint 1``: 8 contact vertices). Then 1->4 refinement per level, a solve, and
equiangulation after each solve (flips allowed on edges with one end on the contact line, never
creating an edge between two contact vertices) with a new solve until no edge flips.

Every end state is checked on the full discrete energy: ``res_all`` (relative KKT residual over
every free coordinate), ``neg`` (the number of negative eigenvalues of the reduced Hessian on the
tangent space of the volume row, by the inertia of the bordered matrix; ``0`` is the true-minimum
test) and ``lam_min`` (the eigenvalue nearest 0 there, of either sign, by shift-invert Lanczos
about 0: the smallest one when ``neg`` is 0). Note: ``proto_surface_tangential.reduced_eigs`` asks
for the *largest* eigenvalues of the shifted inverse, so it cannot see a negative eigenvalue below
its shift (measured: it reported +4.0e-6 at a saddle with five negative eigenvalues).

``--diagnose`` follows the stalled levels of the ``cube`` start (45 deg at 320 facets, 90 deg at
1,280) iterate by iterate: residual, negative eigenvalues and where their modes live (first row
of vertices above the line, tangential part), the thinnest facet; then the ``fixed`` solver from
the same state, the same level after ``re``, the contact energy's derivatives against central
differences, and the sphere's minima of tables 3 and 5 under the inertia test.

Level 0 at an angle other than 90 deg is reached by continuation in the angle from 90 deg (steps
of at most 15 deg; ``--no-continuation`` solves it directly). ``--perturb EPS:SEED`` perturbs the
start vertices by a relative ``EPS`` (the plane's ``z = 0`` is kept exactly).

Usage: ``python benchmarks/proto_surface_contact.py [--max-level 3] [--angles 90,45]
[--solver fixed|legacy] [--start re|cube] [--no-continuation] [--perturb EPS:SEED]
[--diagnose]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import proto_surface_tangential as pt  # noqa: E402  (beside this file)


# ---------------------------------------------------------------- mesh

def contact_vertices(v):
    """Vertices on the plane z = 0 (exactly: midpoints of contact edges keep z = 0)."""
    return v[:, 2] == 0.0


def line_tangents(v, bedges):
    """Unit tangent (n, 3) of the contact line at each contact vertex (zero elsewhere): the
    direction from its predecessor to its successor along the line, within the plane."""
    t = np.zeros_like(v)
    np.add.at(t, bedges[:, 0], v[bedges[:, 1]] - v[bedges[:, 0]])
    np.add.at(t, bedges[:, 1], v[bedges[:, 1]] - v[bedges[:, 0]])
    t[:, 2] = 0.0
    nrm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, nrm, out=np.zeros_like(t), where=nrm > 0)


def refine_contact_edges(v, f):
    """mound.fe's ``re`` (``refine edges where on_constraint 1``): each contact edge gets its
    midpoint (on the plane), and its facet is split in two (a facet has at most one such edge
    here)."""
    be = pt.boundary_edges(f)
    key = {(int(a), int(b)): len(v) + i for i, (a, b) in enumerate(be)}
    mids = 0.5 * (v[be[:, 0]] + v[be[:, 1]])
    out = []
    for tri in f:
        hit = [k for k in range(3) if (int(tri[k]), int(tri[(k + 1) % 3])) in key]
        assert len(hit) <= 1, "a facet with two contact edges"
        if not hit:
            out.append(tri)
            continue
        k = hit[0]
        a, b, c = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
        m = key[(int(a), int(b))]
        out += [(a, m, c), (m, b, c)]
    return np.concatenate([v, mids]), np.array(out, dtype=np.int64)


def vertex_average(v, f, on, bedges):
    """Surface Evolver's ``V``: each free vertex moves toward the area-weighted mean of its
    facets' centroids, tangentially only (the normal part of the move is dropped, so the volume
    changes only at second order); a contact vertex moves toward the mean of its two neighbours
    on the line, along the line's tangent, within the plane."""
    x0, x1, x2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    fa = 0.5 * np.linalg.norm(np.cross(x1 - x0, x2 - x0), axis=1)
    cen = (x0 + x1 + x2) / 3.0
    num, den = np.zeros_like(v), np.zeros(len(v))
    for k in range(3):
        np.add.at(num, f[:, k], fa[:, None] * cen)
        np.add.at(den, f[:, k], fa)
    move = num / den[:, None] - v
    nrm = pt.Mesh(v, f).normals(v)
    move -= np.einsum("ij,ij->i", move, nrm)[:, None] * nrm
    nb = np.zeros_like(v)
    np.add.at(nb, bedges[:, 0], v[bedges[:, 1]])
    np.add.at(nb, bedges[:, 1], v[bedges[:, 0]])
    t = line_tangents(v, bedges)
    mline = 0.5 * nb - v
    mline = np.einsum("ij,ij->i", mline, t)[:, None] * t
    move[on] = mline[on]
    return v + move


def equiangulate_contact(v, f, on, max_rounds=50):
    """Edge flips to Delaunay (Surface Evolver's ``u``) on the open cap: an interior edge whose
    opposite angles sum to more than pi is flipped, unless the new edge would join two contact
    vertices (a chord in the plane). Returns (f, number of flips)."""
    f = f.copy()
    total = 0
    for _ in range(max_rounds):
        ang = np.stack([pt._angle(v, f, k) for k in range(3)], 1)
        owner = {}
        for i, tri in enumerate(f):
            for k in range(3):
                owner[(tri[k], tri[(k + 1) % 3])] = (i, (k + 2) % 3)
        existing = {tuple(sorted(e)) for e in owner}
        busy, flips = set(), 0
        for (a, b), (i, ki) in list(owner.items()):
            if a > b or (b, a) not in owner:
                continue
            j, kj = owner[(b, a)]
            if i in busy or j in busy or ang[i, ki] + ang[j, kj] <= math.pi + 1e-9:
                continue
            c, d = f[i, ki], f[j, kj]
            if c == d or tuple(sorted((c, d))) in existing or (on[c] and on[d]):
                continue
            f[i] = (a, d, c)
            f[j] = (d, b, c)
            existing.add(tuple(sorted((c, d))))
            busy.update((i, j))
            flips += 1
        total += flips
        if not flips:
            break
    return f, total


def cap_mesh(v, f, theta):
    """The cap's unknowns: contact vertices' z eliminated; gauge: x, y of the top vertex and y
    of the first contact vertex (lowest index: refinement keeps indices) pinned (translations in
    the plane, rotation about z). The choice must not hang on ties broken by round-off: the
    energy's minimum does not depend on it, but ``lam_min`` of the pinned Hessian does (by 2% at
    24 facets: another rotation gauge), while the inertia does not."""
    on = contact_vertices(v)
    top = int(np.argmax(np.round(v[:, 2] - 1e-9 * (v[:, 0] ** 2 + v[:, 1] ** 2), 9)))
    c = int(np.flatnonzero(on)[0])
    pinned = sorted(set((3 * np.flatnonzero(on) + 2).tolist() + [3 * top, 3 * top + 1, 3 * c + 1]))
    be = pt.boundary_edges(f)
    mesh = pt.Mesh(v, f, pinned=pinned, extra=pt.ContactEnergy(be, len(v), theta))
    mesh.on, mesh.bedges = on, be
    return mesh


# ---------------------------------------------------------------- checks

def bordered_ldl(K, c):
    """LDL^T-like factor of [[K, c], [c^T, 0]] (SuperLU, symmetric mode, no row pivoting).

    Returns (lu, negative pivots of the reduced matrix K on c^perp) or (lu, None) when SuperLU
    did not keep a symmetric permutation (then the count is not an inertia). Sylvester: the
    bordered matrix has inertia (n+, n- + 1) where (n+, n-) is that of K on c^perp."""
    n = K.shape[0]
    B = sp.bmat([[K, sp.csc_matrix(c[:, None])], [sp.csc_matrix(c[None, :]), None]]).tocsc()
    lu = spla.splu(B, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return lu, None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0.0):
        return lu, None
    assert len(d) == n + 1
    return lu, int((d < 0).sum()) - 1


def min_reduced_eig(H, c, k=3):
    """Eigenvalues of H on c^perp nearest 0 (either sign), by shift-invert about sigma = 0."""
    nd = H.shape[0]
    cn = c / np.linalg.norm(c)

    def proj(x):
        return x - cn * (cn @ x)

    bk = pt.Bordered(H.tocsr(), c)

    def inv(x):
        dx, _ = bk.solve(-proj(x), 0.0)
        return proj(dx)

    op = spla.LinearOperator((nd, nd), matvec=inv, dtype=float)
    nu = spla.eigsh(op, k=k, which="LM", tol=1e-10, return_eigenvectors=False)
    return np.sort(1.0 / nu)


def gauge_rows(v, idx):
    """The rigid motions of a cap on the plane (translations in x and y, rotation about z) as
    columns (len(idx), 3) over the coordinates ``idx`` of ``v.ravel()``."""
    n = len(v)
    cols = np.zeros((3 * n, 3))
    cols[0::3, 0] = 1.0
    cols[1::3, 1] = 1.0
    cols[0::3, 2], cols[1::3, 2] = -v[:, 1], v[:, 0]
    return cols[idx]


def projected_eigs(H, C, k=3):
    """The k eigenvalues of H nearest 0 on the complement of the columns of C (shift-invert
    about 0 through pivoted solves of the bordered matrix [[H, C], [C^T, 0]])."""
    n, m = C.shape
    B = sp.bmat([[H, sp.csc_matrix(C)], [sp.csc_matrix(C.T), None]]).tocsc()
    Q, _ = np.linalg.qr(C)
    piv = spla.splu(B, permc_spec="COLAMD")

    def proj(x):
        return x - Q @ (Q.T @ x)

    def inv(x):
        return proj(piv.solve(np.concatenate([proj(x), np.zeros(m)]))[:n])

    op = spla.LinearOperator((n, n), matvec=inv, dtype=float)
    nu = spla.eigsh(op, k=k, which="LM", tol=1e-10, return_eigenvectors=False)
    return np.sort(1.0 / nu)


def check_state(mesh, v):
    """(res_all, pressure, energy, volume, negative eigenvalues, lam_min, wall force max).

    ``neg`` counts on the solver's unknowns (pinned gauge, the volume row bordering): at a
    stationary point the rigid motions are null directions, so the count does not depend on
    the gauge. ``lam_min`` does, on pinned coordinates (pinning leaves soft near-rigid modes),
    so it is taken on every coordinate but the contact vertices' z with the volume row and the
    three rigid motions as bordering rows: a minimum and its images under the mesh's symmetries
    (equal energies, reached by different paths) then give the same number."""
    r, p, E, V = pt.residuals(mesh, v, 1.0)
    _, _, gA, gV, HA, HV, _ = mesh.evaluate(v)
    fr = mesh.free
    HL = HA - p * HV
    _lu, neg = bordered_ldl(HL[fr][:, fr].tocsc(), gV[fr])
    idx = np.setdiff1d(np.arange(3 * mesh.n), 3 * np.flatnonzero(mesh.on) + 2)
    lam = projected_eigs(HL[idx][:, idx].tocsc(), np.column_stack([gV[idx], gauge_rows(v, idx)]))
    # the plane's multiplier per contact vertex (force the wall exerts, along +z)
    fz = (gA - p * gV).reshape(-1, 3)[mesh.on, 2]
    return r, p, E, V, neg, float(lam[np.argmin(np.abs(lam))]), float(np.abs(fz).max())


def contact_radius(v, on):
    """Mean distance of the contact vertices from their centroid, and sqrt(wetted area / pi)."""
    xy = v[on, :2]
    c = xy.mean(axis=0)
    ang = np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0])
    p = xy[np.argsort(ang)]
    area = 0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    return float(np.linalg.norm(xy - c, axis=1).mean()), math.sqrt(area / math.pi)


# ---------------------------------------------------------------- solver

def newton_fixed(mesh, v, V0=1.0, tol=1e-10, max_iter=200, mu0=1.0, inertia_by="tangential"):
    """The fixed Newton/KKT (module docstring). Returns (v, info); info has the status, the
    iterations, the residual history, the largest Levenberg shift used and the steps shortened
    by the h/2 bound."""
    v = pt.project_volume(mesh, v.copy(), V0)
    fr = mesh.free
    nd = len(fr)
    I = sp.identity(nd, format="csc")
    interior = ~mesh.on
    lev_prev, tan_prev, hist, status, t0 = 0.0, 0.0, [], "iteration limit", time.perf_counter()
    lev_max_seen, tan_max_seen, ncapped = 0.0, 0.0, 0
    for it in range(max_iter + 1):
        E, V, gA, gV, HA, HV, _ = mesh.evaluate(v)
        g, c = gA[fr], gV[fr]
        p = float(g @ c / (c @ c))
        r = float(np.linalg.norm(g - p * c) / np.linalg.norm(g))
        hist.append(r)
        if r < tol and abs(V - V0) < 1e-12:
            status = "converged"
            break
        if it == max_iter:
            break
        H = (HA - p * HV)[fr][:, fr].tocsc()
        nrm = mesh.normals(v)
        tan = line_tangents(v, mesh.bedges)
        blocks = np.where(mesh.on[:, None, None], tan[:, :, None] * tan[:, None, :],
                          np.eye(3)[None] - nrm[:, :, None] * nrm[:, None, :])
        T = pt._blockdiag(blocks)[fr][:, fr].tocsc()
        mu = mu0 * min(1.0, r)
        scale = float(np.abs(H.diagonal()).mean())
        lev = lev_prev / 4.0 if lev_prev > 1e-8 * scale else 0.0
        tx = tan_prev / 4.0 if tan_prev > 1e-8 * scale else 0.0
        h = mesh.h(v)
        accepted = backtracked = False
        for _ in range(60):
            if lev > 1e10 * scale:      # a step of size |g| / lev is no step: give up
                break
            K = (H + (mu + tx) * T + lev * I).tocsc()
            _lu, neg = bordered_ldl(K, c)
            if neg != 0:        # not the inertia of a minimum (or unknown): shift more
                if inertia_by == "tangential" and tx < 1e2 * scale:
                    tx = max(4.0 * tx, 1e-4 * scale)     # damp the tangential modes first
                else:
                    lev = max(4.0 * lev, 1e-4 * scale)
                continue
            try:                # the step itself by the pivoted solve (accurate to round-off)
                dx, _pn = pt.Bordered(K, c).solve(g, V - V0)
            except RuntimeError:
                lev = max(4.0 * lev, 1e-4 * scale)
                continue
            desc = float(g @ dx)
            if not np.all(np.isfinite(dx)) or desc >= 0:
                lev = max(4.0 * lev, 1e-4 * scale)
                continue
            step = np.zeros(3 * mesh.n)
            step[fr] = dx
            step = step.reshape(-1, 3)
            big = float(np.linalg.norm(step, axis=1).max())
            alpha = min(1.0, 0.5 * h / big) if big > 0 else 1.0
            capped = alpha < 1.0
            for _ in range(30):
                vt = pt.project_volume(mesh, v + alpha * step, V0)
                if np.any(vt[interior, 2] < 0.0):          # the one-sided wall z >= 0
                    alpha *= 0.5
                    backtracked = True
                    continue
                Et = mesh.energy(vt)
                if Et <= E + 1e-4 * alpha * desc:
                    accepted = True
                    break
                if r < 1e-6 and pt.residuals(mesh, vt, V0)[0] < 0.9 * r:
                    # the energy's change is near round-off here: the residual decides
                    accepted = True
                    break
                alpha *= 0.5
                backtracked = True
            if accepted:
                break
            lev = max(4.0 * lev, 1e-4 * scale)
        if not accepted:
            status = "line search failed"
            break
        lev_max_seen = max(lev_max_seen, lev)
        ncapped += capped
        lev_prev = 4.0 * lev if backtracked else lev
        tan_prev = tx
        tan_max_seen = max(tan_max_seen, tx)
        v = vt
    return v, {"status": status, "nit": it, "hist": hist, "time": time.perf_counter() - t0,
               "lev_max": lev_max_seen, "tan_max": tan_max_seen, "capped": ncapped}


def solve_level(v, f, theta, solver, max_rounds=6):
    """Solve, equiangulate (never creating a chord between two contact vertices), solve again
    until no edge flips. Returns (v, f, mesh, info, Newton iterations per solve, flips)."""
    nits, flips, t = [], 0, 0.0
    info = {"status": "not run"}
    for _ in range(max_rounds):
        mesh = cap_mesh(v, f, theta)
        if solver == "legacy":
            v, info = pt.newton(mesh, v, method="tshift", max_iter=100)
        else:
            v, info = newton_fixed(mesh, v, max_iter=100)
        nits.append(str(info["nit"]))
        t += info["time"]
        f2, k = equiangulate_contact(v, f, mesh.on)
        if not k:
            break
        f, flips = f2, flips + k
    info["time"] = t
    return v, f, cap_mesh(v, f, theta), info, "+".join(nits), flips


# ---------------------------------------------------------------- tables

def start_mesh(start):
    """mound.fe's open cube (squares split in four about their centres), bottom removed:
    ``cube`` as it is (4 vertices on the contact line, table 6 as first measured), ``re``
    after mound.fe's ``re`` (its 4 contact edges halved: 8 contact vertices)."""
    v, f = pt.open_cube()
    return refine_contact_edges(v, f) if start == "re" else (v, f)


def coarse_path(theta, step=15.0):
    """Contact angles of the coarse level's continuation: from 90 deg to ``theta`` in steps of
    at most ``step`` (the 24-facet start is far from a 45 deg cap: solved there directly, the
    outcome was measured to hang on round-off, see ``--perturb``)."""
    n = max(1, math.ceil(abs(90.0 - theta) / step))
    return [90.0 + (theta - 90.0) * i / n for i in range(n + 1)] if theta != 90.0 else [90.0]


def table(max_level, angles, solver, start, continuation=True, perturb=None):
    print(f"\nTable 6 ({solver} solver, start {start}, level 0 "
          f"{'by continuation from 90 deg' if continuation else 'solved directly'}"
          f"{f', perturbed {perturb[0]:g}:{perturb[1]}' if perturb else ''}). Drop on z = 0, "
          "volume 1, coarse to fine (1->4 refinement, equiangulation after each solve); 'neg' = "
          "negative eigenvalues of the reduced Hessian (0: a true minimum)")
    print(f"{'th':>3} {'L':>2} {'facets':>6} {'status':>18} {'nit':>10} {'fl':>3} {'energy':>15} "
          f"{'rel.err':>9} {'ord':>5} {'Rich2':>8} {'Rich24':>8} {'P rel':>9} {'a rel':>9} "
          f"{'aA rel':>9} {'res_all':>8} {'neg':>3} {'lam_min':>9} {'minang':>6} {'minz':>6} "
          f"{'lev':>7} {'cap':>3} {'time':>6}")
    for theta in angles:
        E_ex, P_ex = pt.cap_exact(theta)
        a_ex = 2.0 / P_ex * math.sin(math.radians(theta))
        v, f = start_mesh(start)
        if perturb is not None:      # relative round-off perturbation, the plane's z kept at 0
            eps, seed = perturb
            v = v * (1.0 + eps * np.random.default_rng(seed).standard_normal(v.shape))
        Es, R1 = [], []
        for L in range(max_level + 1):
            if L:
                v, f = pt.refine(v, f)
            path = coarse_path(theta) if (L == 0 and continuation) else [theta]
            nits = []
            for th in path:
                v, f, mesh, info, nit, flips = solve_level(v, f, th, solver)
                nits.append(nit)
            nit = ",".join(nits)
            r, p, E, _V, neg, lam, _fz = check_state(mesh, v)
            minz = float(v[~mesh.on, 2].min())
            ok = info["status"] == "converged" and neg == 0 and minz > 0.0
            if info["status"] == "converged" and not ok:
                info["status"] = "saddle" if neg else "on the wall" if minz <= 0 else "neg unknown"
            Es.append(E if ok else float("nan"))
            d1 = Es[-2] - E_ex if len(Es) > 1 else float("nan")
            order = (math.log(d1 / (E - E_ex)) / math.log(2.0)
                     if ok and d1 * (E - E_ex) > 0 else math.nan)   # h halves per level
            r1 = (4 * Es[-1] - Es[-2]) / 3 if len(Es) > 1 else float("nan")
            R1.append(r1)
            r2 = (16 * R1[-1] - R1[-2]) / 15 if len(R1) > 2 else float("nan")
            a_mean, a_area = contact_radius(v, mesh.on)
            print(f"{theta:>3.0f} {L:>2} {mesh.m:>6} {info['status']:>18} {nit:>10} {flips:>3} "
                  f"{E:>15.12f} {(E - E_ex) / E_ex:>9.2e} {order:>5.2f} "
                  f"{(r1 - E_ex) / E_ex:>8.1e} {(r2 - E_ex) / E_ex:>8.1e} "
                  f"{(p - P_ex) / P_ex:>9.2e} {(a_mean - a_ex) / a_ex:>9.2e} "
                  f"{(a_area - a_ex) / a_ex:>9.2e} {r:>8.1e} {neg!s:>3} {lam:>9.2e} "
                  f"{pt.min_angle_deg(v, f):>6.1f} {minz:>6.3f} {info.get('lev_max', 0):>7.1e} "
                  f"{info.get('capped', 0):>3} {info['time']:>6.1f}", flush=True)


def dense_reduced_eigs(H, c):
    """All eigenvalues and eigenvectors of H (dense) on c^perp (for the diagnosis only)."""
    n = H.shape[0]
    cn = c / np.linalg.norm(c)
    Q, _ = np.linalg.qr(np.column_stack([cn, np.eye(n)[:, :n - 1]]))
    Z = Q[:, 1:]
    lam, vec = np.linalg.eigh(Z.T @ H.toarray() @ Z)
    return lam, Z @ vec


def first_row(mesh):
    """The vertices off the plane that share a facet with a contact vertex (the first row)."""
    row = np.zeros(mesh.n, bool)
    row[mesh.f[mesh.on[mesh.f].any(axis=1)].ravel()] = True
    return row & ~mesh.on


def mode_where(mesh, v, vec_free):
    """Where a mode of the reduced Hessian lives: its squared-norm share on the contact
    vertices and on the first row, its tangential fraction (the part within the surface, by the
    vertex normals) and the azimuth (deg) of its largest vertex (the cube's corners are at
    +-45 and +-135)."""
    full = np.zeros(3 * mesh.n)
    full[mesh.free] = vec_free
    u = full.reshape(-1, 3)
    u2 = (u ** 2).sum(axis=1)
    nrm = mesh.normals(v)
    tang = 1.0 - float((np.einsum("ij,ij->i", u, nrm) ** 2).sum() / u2.sum())
    k = int(np.argmax(u2))
    return (float(u2[mesh.on].sum() / u2.sum()), float(u2[first_row(mesh)].sum() / u2.sum()),
            tang, math.degrees(math.atan2(v[k, 1], v[k, 0])))


def check_contact_hessian(theta=45.0, seed=3):
    """The contact energy's gradient and Hessian against central differences (the energy is
    bilinear in (x, y), so the difference of gradients is exact up to round-off)."""
    v, f = pt.refine(*start_mesh("cube"))
    rng = np.random.default_rng(seed)
    v = v + 0.05 * rng.standard_normal(v.shape) * (v[:, 2:3] != 0)   # keep the plane's z
    ce = pt.ContactEnergy(pt.boundary_edges(f), len(v), theta)
    d = rng.standard_normal(v.shape)
    eps = 1e-4
    fd_g = (ce.value(v + eps * d) - ce.value(v - eps * d)) / (2 * eps)
    fd_h = (ce.grad(v + eps * d) - ce.grad(v - eps * d)) / (2 * eps)
    hd = ce.hess(v) @ d.ravel()
    print(f"contact energy at {theta:.0f} deg: grad . d {ce.grad(v) @ d.ravel():.15e}, central "
          f"difference {fd_g:.15e}; |H d - difference of gradients| / |H d| = "
          f"{np.linalg.norm(hd - fd_h) / np.linalg.norm(hd):.1e}; value {ce.value(v):.12f} = "
          f"-cos(theta) x wetted polygon area {-math.cos(math.radians(theta)) * _polygon_area(v, f):.12f}")


def _polygon_area(v, f):
    be = pt.boundary_edges(f)
    return float(0.5 * np.sum(v[be[:, 0], 0] * v[be[:, 1], 1] - v[be[:, 1], 0] * v[be[:, 0], 1]))


def _state_line(mesh, f, vn, label):
    r, p, E, _V, neg, lam, _fz = check_state(mesh, vn)
    _, _, gA, gV, HA, HV, _ = mesh.evaluate(vn)
    fr = mesh.free
    H = (HA - p * HV)[fr][:, fr].tocsr()
    old = pt.reduced_eigs(H, gV[fr], k=2)[0][0]
    ang = np.degrees(np.stack([pt._angle(vn, f, k) for k in range(3)], 1)).min(axis=1)
    i = int(np.argmin(ang))
    extra = ""
    if neg:
        lamd, vecd = dense_reduced_eigs(H, gV[fr])
        parts = []
        for j in range(min(neg, 4)):
            on_share, row_share, tang, az = mode_where(mesh, vn, vecd[:, j])
            parts.append(f"{lamd[j]:.1e} ({100 * row_share:.0f}% first row, "
                         f"{100 * on_share:.0f}% line, {100 * tang:.0f}% tangential, at {az:.0f})")
        extra = "; lowest: " + ", ".join(parts)
    print(f"  {label:>28} res_all {r:.1e} E {E:.12f} neg {neg} lam_min {lam:.2e} "
          f"(reduced_eigs: {old:.2e}); thinnest facet {ang[i]:.1f} deg, contact vertices in it "
          f"{int(mesh.on[f[i]].sum())}{extra}", flush=True)


def diagnose():
    """The stall of table 6, measured: levels solved with the legacy solver from the plain open
    cube, then the stalled level followed iterate by iterate (legacy) and the fixed solver's
    path from the same start."""
    check_contact_hessian()
    for theta, level, probes in ((45.0, 2, (0, 4, 8, 20, 100)), (90.0, 3, (0, 30))):
        print(f"\n{theta:.0f} deg, start cube, level {level}:")
        v, f = start_mesh("cube")
        for L in range(level + 1):
            if L:
                v, f = pt.refine(v, f)
            mesh = cap_mesh(v, f, theta)
            if L < level:
                v, _ = pt.newton(mesh, v, method="tshift", max_iter=100)
        v0 = v
        print(f"  {mesh.n} vertices: {int(mesh.on.sum())} on the contact line, "
              f"{int(first_row(mesh).sum())} in the first row; "
              f"{int(mesh.on[f].any(axis=1).sum())} facets touch the line")
        for n in probes:
            vn, info = pt.newton(mesh, v0, method="tshift", max_iter=n) if n else (v0, None)
            _state_line(mesh, f, vn, f"legacy, {n} its" + (f" ({info['status']})" if n else ""))
        if theta == 45.0:
            for n in (8, 12, 100):
                vn, info = newton_fixed(mesh, v0, max_iter=n)
                _state_line(mesh, f, vn, f"fixed, {n} its ({info['status']})")
        # the repair: mound.fe's re on this level (contact edges halved), then the same solve
        vr, fr_ = refine_contact_edges(v0, f)
        vr, fr_, mr, info, nit, flips = solve_level(vr, fr_, theta, "legacy")
        _state_line(mr, fr_, vr, f"re, legacy {nit} its, {flips} flips ({info['status']})")
    sphere_inertia()


def sphere_inertia(levels=(1, 2, 3)):
    """The sphere's minima of tables 3 and 5 under the inertia test (and both eigenvalue
    estimates)."""
    print("\nThe icosphere's discrete minima (full Newton), inertia of the reduced Hessian:")
    for L in levels:
        v0, f = pt.icosphere(L)
        mesh = pt.Mesh(v0, f)
        v, info = pt.newton(mesh, v0 * pt.R_EXACT, method="full")
        r, p, _A, _V = pt.residuals(mesh, v, 1.0)
        _, _, _gA, gV, HA, HV, _ = mesh.evaluate(v)
        fr = mesh.free
        H = (HA - p * HV)[fr][:, fr].tocsc()
        _lu, neg = bordered_ldl(H, gV[fr])
        lam = min_reduced_eig(H, gV[fr])[0]
        old = pt.reduced_eigs(H.tocsr(), gV[fr], k=2)[0][0]
        print(f"  L {L} facets {mesh.m} {info['status']} res_all {r:.1e} neg {neg} lam_min "
              f"{lam:.3e} (reduced_eigs: {old:.3e})", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-level", type=int, default=3)
    ap.add_argument("--angles", default="90,45")
    ap.add_argument("--solver", default="fixed", choices=("fixed", "legacy"))
    ap.add_argument("--start", default="re", choices=("re", "cube"))
    ap.add_argument("--no-continuation", action="store_true",
                    help="solve level 0 at the final angle directly")
    ap.add_argument("--perturb", help="EPS:SEED, a relative perturbation of the start vertices")
    ap.add_argument("--diagnose", action="store_true",
                    help="follow the stalled solves of table 6 (start cube) and exit")
    a = ap.parse_args()
    if a.diagnose:
        diagnose()
        return
    pert = None
    if a.perturb:
        eps, seed = a.perturb.split(":")
        pert = (float(eps), int(seed))
    table(a.max_level, [float(t) for t in a.angles.split(",")], a.solver, a.start,
          continuation=not a.no_continuation, perturb=pert)


if __name__ == "__main__":
    main()
