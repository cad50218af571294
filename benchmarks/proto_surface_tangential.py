"""Prototype: the tangential modes of a triangulated closed surface under Newton/KKT.

A measurement for the design of the 3D surface model (docs/surface-model.md), not the model:
numpy/scipy/jax only, no lisfem imports. The problem is a closed surface of flat triangles at
fixed enclosed volume ``V0 = 1`` with energy = area (tension 1), whose exact minimiser is the
sphere, ``E* = (36 pi)^(1/3)``, pressure ``P = 2/R`` (``P = dE*/dV``, Surface Evolver's sign).

Discrete model. Vertices ``x`` (n, 3), oriented facets (m, 3) with outward normals. Per facet:
area ``|(x1-x0) x (x2-x0)| / 2`` and volume ``x0 . (x1 x x2) / 6`` (divergence theorem, one
tetrahedron to the origin per facet). Gradients and Hessians per facet by ``jax.vmap`` of
``jax.grad`` / ``jax.hessian`` (9 x 9 blocks), scattered into scipy sparse matrices. The
Lagrangian is ``L = A - P (V - V0)``. The rigid motions (exact null directions of ``A`` and ``V``)
are removed by pinning six coordinates (a vertex's x, y, z; two of a second vertex's; one of a
third), which does not change the minimum.

Methods compared (``--methods``):

* ``full``: Newton on all free coordinates with the exact Hessian of the Lagrangian, bordered
  KKT solve (SuperLU on the Hessian block, the volume row by its Schur complement), a
  Levenberg shift ``mu I`` added only when the step has non-positive curvature or is not a
  descent direction.
* ``normal``: Surface Evolver's ``hessian_normal``: each vertex moves along its area-weighted
  unit normal, ``dx_i = s_i n_i``; the reduced Hessian is ``N^T H N``, the reduced gradient
  ``N^T g``. Converged means the normal components of the KKT residual vanish; the tangential
  ones are reported apart.
* ``tshift``: the full exact Hessian plus ``mu_k T``, ``T`` the per-vertex tangential projector
  ``I - n n^T`` and ``mu_k = min(1, r_k) * mu0`` shrinking with the relative KKT residual
  ``r_k``. Only the step changes, never the gradient, so its fixed points are exactly those of
  ``full``; the shift vanishes at convergence, so the last steps are plain Newton.
* ``normal+full``: ``normal`` to convergence, then ``full`` from there (Surface Evolver's
  ``hessian`` followed by ``hessian_normal off; hessian``).

Every converged state is then checked against the full discrete energy: the relative KKT
residual over *all* free coordinates (``res_all``) and the smallest eigenvalue of the full
reduced Hessian (on the tangent space of the volume constraint), by shift-invert Lanczos
(``scipy.sparse.linalg.eigsh``) through the bordered KKT solve.

Tables printed:

1. Newton iterations from a crude start: a cube of volume 1, each square split into four
   triangles around its centre (as Surface Evolver splits a quadrilateral face); (a) refined
   1->4 ``L`` times without projection and solved on that mesh; (b) coarse to fine: solved at
   ``L = 0``, refined, solved again, and so on.
2. Newton iterations from a perturbed converged icosphere (random displacement of every vertex
   of size ``0.05 h`` in all three directions), per method and level.
3. Conditioning at the converged icosphere: smallest / largest eigenvalues of the full reduced
   Hessian and of the normal-reduced one, and the tangential fraction of the softest mode.
4. Path dependence: two random perturbations of the same converged icosphere; final energies
   per method.
5. Energy error against ``(36 pi)^(1/3)`` versus facet count (true discrete minima), observed
   order, and Richardson extrapolation over the levels (h^2, then h^2 and h^4).
6. (``--tables 6``) A drop of volume 1 on the plane z = 0 at 90 and 45 deg, Surface Evolver's
   contact edge integral, coarse to fine from mound.fe's open cube, against the exact cap.
   Kept as first measured (it stalls on the finer levels); ``proto_surface_contact.py`` measures
   why (saddles of the start mesh's first row) and the fix.

Also ``--dump FILE``: the energy of the vertices of a Surface Evolver dump of mound.fe (facet
areas plus the contact edge integral of its constraint 1) against the dump's total energy: the
arithmetic the SOAPFILM reader will use.

Usage: ``python benchmarks/proto_surface_tangential.py [--max-level 5] [--tables 1,2,3,4,5]
[--methods full,normal,tshift,normal+full] [--dump FILE]``.
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

jax.config.update("jax_enable_x64", True)

E_EXACT = (36.0 * math.pi) ** (1.0 / 3.0)
R_EXACT = (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0)
P_EXACT = 2.0 / R_EXACT


# ---------------------------------------------------------------- meshes

def icosahedron():
    t = (1.0 + 5 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def cube():
    """Unit cube, each square face split into 4 triangles around a centre vertex (outward)."""
    c = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    idx = {tuple(p.astype(int)): i for i, p in enumerate(c)}
    quads = []
    for axis in range(3):
        for side in (0, 1):
            a, b = [d for d in range(3) if d != axis]
            corners = []
            for (u, w) in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = [0, 0, 0]
                p[axis], p[a], p[b] = side, u, w
                corners.append(idx[tuple(p)])
            quads.append(corners)
    verts = list(c)
    faces = []
    for q in quads:
        centre = np.mean([c[i] for i in q], axis=0)
        verts.append(centre)
        ci = len(verts) - 1
        for k in range(4):
            faces.append([q[k], q[(k + 1) % 4], ci])
    v = np.array(verts) - 0.5
    f = np.array(faces, dtype=np.int64)
    # orient outward: volume positive facet by facet
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    f[vol < 0] = f[vol < 0][:, [0, 2, 1]]
    return v, f


def refine(v, f):
    """Each facet into four; new vertices at edge midpoints (shared edges once)."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    es = np.sort(e, axis=1)
    uniq, inv = np.unique(es, axis=0, return_inverse=True)
    inv = inv.ravel()
    mid = 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])
    n = len(v)
    m = len(f)
    a, b, c = (inv[:m] + n, inv[m:2 * m] + n, inv[2 * m:] + n)   # mid of 01, 12, 20
    nf = np.concatenate([np.stack([f[:, 0], a, c], 1), np.stack([a, f[:, 1], b], 1),
                         np.stack([c, b, f[:, 2]], 1), np.stack([a, b, c], 1)])
    return np.concatenate([v, mid]), nf


def icosphere(level):
    v, f = icosahedron()
    for _ in range(level):
        v, f = refine(v, f)
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, f


def crude_cube(level):
    v, f = cube()
    for _ in range(level):
        v, f = refine(v, f)
    return v, f


def _angle(v, f, k):
    p0, p1, p2 = v[f[:, k]], v[f[:, (k + 1) % 3]], v[f[:, (k + 2) % 3]]
    u, w = p1 - p0, p2 - p0
    c = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def min_angle_deg(v, f):
    return float(np.degrees(np.min([_angle(v, f, k) for k in range(3)])))


def equiangulate(v, f, max_rounds=50):
    """Edge flips to Delaunay (Surface Evolver's ``u``): flip an edge whose two opposite angles
    sum to more than pi. Closed surface, one interface. Returns (f, number of flips)."""
    f = f.copy()
    total = 0
    for _ in range(max_rounds):
        ang = np.stack([_angle(v, f, k) for k in range(3)], 1)   # angle at corner k
        owner = {}
        for i, tri in enumerate(f):
            for k in range(3):
                owner[(tri[k], tri[(k + 1) % 3])] = (i, (k + 2) % 3)   # opposite corner
        existing = {tuple(sorted(e)) for e in owner}
        busy = set()
        flips = 0
        for (a, b), (i, ki) in list(owner.items()):
            if a > b or (b, a) not in owner:
                continue
            j, kj = owner[(b, a)]
            if i in busy or j in busy or ang[i, ki] + ang[j, kj] <= math.pi + 1e-9:
                continue
            c, d = f[i, ki], f[j, kj]
            if tuple(sorted((c, d))) in existing or c == d:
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


# ---------------------------------------------------------------- per-facet kernels

def _area(p):
    x0, x1, x2 = p[0:3], p[3:6], p[6:9]
    return 0.5 * jnp.linalg.norm(jnp.cross(x1 - x0, x2 - x0))


def _vol(p):
    x0, x1, x2 = p[0:3], p[3:6], p[6:9]
    return jnp.dot(x0, jnp.cross(x1, x2)) / 6.0


@jax.jit
def _kernels(P):
    """Per-facet values, gradients (m, 9) and Hessians (m, 9, 9) of area and volume."""
    return (jax.vmap(_area)(P), jax.vmap(jax.grad(_area))(P), jax.vmap(jax.hessian(_area))(P),
            jax.vmap(_vol)(P), jax.vmap(jax.grad(_vol))(P), jax.vmap(jax.hessian(_vol))(P))


class Mesh:
    """Topology, scatter plan and the pinned gauge coordinates of one mesh.

    ``pinned``: the coordinates that are not unknowns (default: the six gauge coordinates of a
    closed surface). ``extra``: an optional energy with ``value(v)``, ``grad(v)`` (3n,) and
    ``hess(v)`` (sparse 3n x 3n), added to the area (the contact energy of a cap)."""

    def __init__(self, v, f, pinned=None, extra=None):
        self.extra = extra
        self.f = f
        self.n = len(v)
        self.m = len(f)
        dofs = (3 * f[:, :, None] + np.arange(3)[None, None, :]).reshape(self.m, 9)
        self.dofs = dofs
        self.rows = np.repeat(dofs, 9, axis=1).ravel()
        self.cols = np.tile(dofs, (1, 9)).ravel()
        # gauge: vertex a (3 coords), b (x, y), c (y) chosen from the start geometry
        a = int(np.argmax(v[:, 2]))
        b = int(np.argmin(v[:, 2]))
        c = int(np.argmax(v[:, 0]))
        if pinned is None:
            pinned = [3 * a, 3 * a + 1, 3 * a + 2, 3 * b, 3 * b + 1, 3 * c + 1]
        self.free = np.setdiff1d(np.arange(3 * self.n), pinned)
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        self.edges = np.unique(e, axis=0)

    def h(self, v):
        L = np.linalg.norm(v[self.edges[:, 1]] - v[self.edges[:, 0]], axis=1)
        return float(L.mean())

    def evaluate(self, v):
        P = jnp.asarray(v[self.f].reshape(self.m, 9))
        a, ga, ha, vo, gv, hv = (np.asarray(t) for t in _kernels(P))
        N = 3 * self.n
        gA = np.bincount(self.dofs.ravel(), ga.ravel(), N)
        gV = np.bincount(self.dofs.ravel(), gv.ravel(), N)
        HA = sp.csr_matrix((ha.ravel(), (self.rows, self.cols)), shape=(N, N))
        HV = sp.csr_matrix((hv.ravel(), (self.rows, self.cols)), shape=(N, N))
        A = a.sum()
        if self.extra is not None:
            A += self.extra.value(v)
            gA = gA + self.extra.grad(v)
            HA = (HA + self.extra.hess(v)).tocsr()
        return A, vo.sum(), gA, gV, HA, HV, a

    def energy(self, v):
        e = _area_only(self, v)
        return e + (self.extra.value(v) if self.extra is not None else 0.0)

    def normals(self, v):
        """Area-weighted unit vertex normals (n, 3)."""
        x0, x1, x2 = v[self.f[:, 0]], v[self.f[:, 1]], v[self.f[:, 2]]
        fn = np.cross(x1 - x0, x2 - x0)
        vn = np.zeros_like(v)
        for k in range(3):
            np.add.at(vn, self.f[:, k], fn)
        return vn / np.linalg.norm(vn, axis=1, keepdims=True)


def normal_basis(nrm):
    """Sparse N (3n x n): column i is vertex i's unit normal in its three coordinates."""
    n = len(nrm)
    rows = (3 * np.arange(n)[:, None] + np.arange(3)).ravel()
    cols = np.repeat(np.arange(n), 3)
    return sp.csr_matrix((nrm.ravel(), (rows, cols)), shape=(3 * n, n))


def _blockdiag(blocks):
    n = len(blocks)
    base = 3 * np.arange(n)
    rows = (base[:, None, None] + np.arange(3)[None, :, None] + 0 * np.arange(3)[None, None, :])
    cols = (base[:, None, None] + 0 * np.arange(3)[None, :, None] + np.arange(3)[None, None, :])
    return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, 3 * n))


# ---------------------------------------------------------------- bordered KKT

class Bordered:
    """Solve [[K, -c], [c^T, 0]] [dx; p] = [-g; -r] by SuperLU on K and the Schur complement."""

    def __init__(self, K, c):
        self.lu = spla.splu(K.tocsc(), permc_spec="COLAMD")
        self.c = c
        self.kc = self.lu.solve(c)
        self.s = float(c @ self.kc)

    def solve(self, g, r):
        kg = self.lu.solve(g)
        p = (self.c @ kg - r) / self.s
        return -kg + p * self.kc, p


def project_volume(mesh, v, V0, iters=3):
    for _ in range(iters):
        P = jnp.asarray(v[mesh.f].reshape(mesh.m, 9))
        _, _, _, vo, gv, _ = (np.asarray(t) for t in _kernels(P))
        gV = np.bincount(mesh.dofs.ravel(), gv.ravel(), 3 * mesh.n)
        dv = V0 - vo.sum()
        gV[np.setdiff1d(np.arange(3 * mesh.n), mesh.free)] = 0.0
        v = v + (dv / (gV @ gV) * gV).reshape(-1, 3)
    return v


def residuals(mesh, v, V0):
    """Relative KKT residual over all free coordinates, least-squares pressure, energy."""
    A, V, gA, gV, _HA, _HV, _ = mesh.evaluate(v)
    fr = mesh.free
    p = float(gA[fr] @ gV[fr] / (gV[fr] @ gV[fr]))
    r = gA[fr] - p * gV[fr]
    return np.linalg.norm(r) / np.linalg.norm(gA[fr]), p, A, V


def newton(mesh, v, V0=1.0, method="full", tol=1e-10, max_iter=200, mu0=1.0):
    """Newton/KKT with the given tangential treatment. Returns (v, info)."""
    v = project_volume(mesh, v.copy(), V0)
    fr = mesh.free
    pinned = np.setdiff1d(np.arange(3 * mesh.n), fr)
    p = None
    lev_prev = 0.0
    hist = []
    t0 = time.perf_counter()
    status = "iteration limit"
    for it in range(max_iter + 1):
        A, V, gA, gV, HA, HV, _ = mesh.evaluate(v)
        if p is None:
            p = float(gA[fr] @ gV[fr] / (gV[fr] @ gV[fr]))
        if method == "normal":
            nrm = mesh.normals(v)
            Nb = normal_basis(nrm)
            keep = np.ones(mesh.n, bool)
            keep[pinned // 3] = False       # gauge vertices do not move in this method
            Nb = Nb[:, keep]
            g_red, c_red = Nb.T @ gA, Nb.T @ gV
            H_red = (Nb.T @ (HA - p * HV) @ Nb).tocsr()
            pls = float(g_red @ c_red / (c_red @ c_red))
            r = np.linalg.norm(g_red - pls * c_red) / np.linalg.norm(g_red)
        else:
            g_red, c_red = gA[fr], gV[fr]
            H_red = (HA - p * HV)[fr][:, fr]
            pls = float(g_red @ c_red / (c_red @ c_red))
            r = np.linalg.norm(g_red - pls * c_red) / np.linalg.norm(g_red)
        hist.append(r)
        if r < tol and abs(V - V0) < 1e-12:
            status = "converged"
            break
        if it == max_iter:
            break
        nd = H_red.shape[0]
        I = sp.identity(nd, format="csr")
        if method == "tshift":
            T = _blockdiag(np.eye(3)[None] - mesh.normals(v)[:, :, None]
                           * mesh.normals(v)[:, None, :])[fr][:, fr]
            M, mu = T, mu0 * min(1.0, r)
        else:
            M, mu = I, 0.0
        scale = float(np.abs(H_red.diagonal()).mean())
        lev = lev_prev / 4.0 if lev_prev > 1e-6 * scale else 0.0
        h = mesh.h(v)
        accepted = False
        for _ in range(30):
            K = H_red + mu * M + lev * I
            try:
                bk = Bordered(K, c_red)
                dx, pn = bk.solve(g_red, V - V0)
                ok = bool(np.all(np.isfinite(dx)))
            except RuntimeError:
                ok = False
            if ok:
                curv = dx @ (H_red @ dx)
                desc = g_red @ dx - pn * (c_red @ dx)
                ok = curv > 0 and desc < 0
            if ok:
                step = np.zeros(3 * mesh.n)
                if method == "normal":
                    step = Nb @ dx
                else:
                    step[fr] = dx
                # no vertex moves more than h/2 in one step (keeps facets from folding)
                big = np.linalg.norm(step.reshape(-1, 3), axis=1).max()
                alpha = min(1.0, 0.5 * h / big) if big > 0 else 1.0
                capped = alpha < 1.0
                slope = gA @ step
                for _ in range(12):
                    vt = project_volume(mesh, v + alpha * step.reshape(-1, 3), V0)
                    At = mesh.energy(vt)
                    if At <= A + 1e-4 * alpha * min(slope, 0.0) or (r < 1e-6 and alpha == 1.0):
                        accepted = True
                        break
                    alpha *= 0.5
                    capped = True
            if accepted:
                break
            lev = max(4.0 * lev, 1e-3 * scale)
        # Levenberg-Marquardt update: a step that had to be shortened raises the shift for
        # the next iteration, a full step lowers it
        lev_prev = max(4.0 * lev, 1e-3 * scale) if (accepted and capped) else lev
        if not accepted:
            status = "line search failed"
            break
        v = vt
        p = pn
    info = {"status": status, "nit": it, "hist": hist, "time": time.perf_counter() - t0, "p": p}
    return v, info


def _area_only(mesh, v):
    x0, x1, x2 = v[mesh.f[:, 0]], v[mesh.f[:, 1]], v[mesh.f[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(x1 - x0, x2 - x0), axis=1).sum()


# ---------------------------------------------------------------- eigenvalues

def reduced_eigs(H, c, k=4, sigma=None):
    """Smallest (shift-invert through the bordered solve) and largest eigenvalues of H on c^perp.

    Returns (smallest k ascending, largest, eigenvectors of the smallest). Asking for the largest
    eigenvalues of the shifted inverse, it sees only eigenvalues above the shift: a negative one
    is missed (``proto_surface_contact.bordered_ldl`` counts them by inertia)."""
    nd = H.shape[0]
    cn = c / np.linalg.norm(c)

    def proj(x):
        return x - cn * (cn @ x)

    Pop = spla.LinearOperator((nd, nd), matvec=lambda x: proj(H @ proj(x)), dtype=float)
    lmax = float(spla.eigsh(Pop, k=1, which="LA", tol=1e-6, return_eigenvectors=False)[0])
    if sigma is None:
        sigma = -1e-7 * lmax
    bk = Bordered((H - sigma * sp.identity(nd)).tocsr(), c)

    def inv(x):
        dx, _ = bk.solve(-proj(x), 0.0)
        return proj(dx)

    Iop = spla.LinearOperator((nd, nd), matvec=inv, dtype=float)
    nu, vec = spla.eigsh(Iop, k=k, which="LA", tol=1e-10)
    lam = sigma + 1.0 / nu
    o = np.argsort(lam)
    return lam[o], lmax, vec[:, o]


def tangential_fraction(mesh, v, vec_free):
    full = np.zeros(3 * mesh.n)
    full[mesh.free] = vec_free
    nrm = mesh.normals(v)
    u = full.reshape(-1, 3)
    un = np.einsum("ij,ij->i", u, nrm)
    return 1.0 - float((un ** 2).sum() / (u ** 2).sum())


def check_minimum(mesh, v, V0=1.0):
    """Full KKT residual and smallest full reduced eigenvalue at a state."""
    r, p, A, _V = residuals(mesh, v, V0)
    _, _, _gA, gV, HA, HV, _ = mesh.evaluate(v)
    fr = mesh.free
    lam, _lmax, _vec = reduced_eigs((HA - p * HV)[fr][:, fr].tocsr(), gV[fr], k=2)
    return r, lam[0], A, p


# ---------------------------------------------------------------- tables

def table_crude(levels, methods, direct_levels=(1, 2)):
    print("\nTable 1a. Newton iterations from the crude cube (volume 1) refined L times, solved "
          "directly on that mesh")
    _crude_header()
    for L in direct_levels:
        v0, f = crude_cube(L)
        mesh = Mesh(v0, f)
        for meth in methods:
            v, info, nit = _run(mesh, v0, meth)
            _crude_row(L, mesh, meth, info, nit, v)
    print("\nTable 1b. Coarse to fine from the crude cube: solve at L = 0, refine 1->4 (new "
          "vertices at edge midpoints), solve again, ...")
    _crude_header()
    _coarse_to_fine_rows(levels, methods, flips=False)
    print("\nTable 1c. As 1b, with equiangulation (edge flips to Delaunay) after each solve "
          "(converged or not), solving again until no edge flips; nit sums the solves, 'flips' counts the flips")
    _crude_header()
    _coarse_to_fine_rows(levels, methods, flips=True)


def _coarse_to_fine_rows(levels, methods, flips):
    """Tables 1b and 1c: from the crude cube, solve, refine 1->4, solve again, ...; with
    ``flips``, equiangulate after each solve and solve again until no edge flips."""
    for meth in methods:
        v, f = crude_cube(0)
        for L in range(max(levels) + 1):
            if L:
                v, f = refine(v, f)
            nits, t, nflips = [], 0.0, 0
            for _ in range(10 if flips else 1):
                mesh = Mesh(v, f)
                v, info, nit = _run(mesh, v, meth)
                nits.append(str(nit))
                t += info["time"]
                if not flips:
                    break
                f2, k = equiangulate(v, f)   # also after a failed solve: flips repair it
                if not k:
                    break
                f, nflips = f2, nflips + k
            info["time"] = t
            extra = f" flips {nflips} min angle {min_angle_deg(v, f):.1f}" if flips else ""
            _crude_row(L, mesh, meth, info, "+".join(nits), v, extra=extra)


def _crude_header():
    print(f"{'L':>2} {'facets':>7} {'method':>12} {'status':>20} {'nit':>7} {'time s':>7} "
          f"{'energy-E*':>11} {'res_all':>9} {'lam_min':>10}")


def _crude_row(L, mesh, meth, info, nit, v, extra=""):
    r, lmin, A, _p = check_minimum(mesh, v)
    if not extra:
        extra = f" min angle {min_angle_deg(v, mesh.f):.1f}"
    print(f"{L:>2} {mesh.m:>7} {meth:>12} {info['status']:>20} {nit!s:>7} "
          f"{info['time']:>7.2f} {A - E_EXACT:>11.3e} {r:>9.1e} {lmin:>10.2e}{extra}", flush=True)


def _run(mesh, v0, meth, max_iter=100):
    if meth == "normal+full":
        v, i1 = newton(mesh, v0, method="normal", max_iter=max_iter)
        v, i2 = newton(mesh, v, method="full", max_iter=max_iter)
        i2["time"] += i1["time"]
        i2["status"] = i1["status"][:4] + "/" + i2["status"]
        return v, i2, f"{i1['nit']}+{i2['nit']}"
    v, info = newton(mesh, v0, method=meth, max_iter=max_iter)
    return v, info, info["nit"]


def table_perturbed(levels, methods, seed=1):
    print("\nTable 2. Newton iterations from a perturbed converged icosphere (0.05 h, all "
          "directions)")
    print(f"{'L':>2} {'facets':>7} {'method':>12} {'status':>16} {'nit':>5} {'time s':>7} "
          f"{'E-E_min':>10} {'res_all':>9}")
    rng = np.random.default_rng(seed)
    for L in levels:
        v0, f = icosphere(L)
        mesh = Mesh(v0, f)
        vstar, _ = newton(mesh, v0 * R_EXACT, method="full")
        Emin = _area_only(mesh, vstar)
        vp = vstar + 0.05 * mesh.h(vstar) * rng.standard_normal(vstar.shape)
        vp.reshape(-1)[np.setdiff1d(np.arange(3 * mesh.n), mesh.free)] = \
            vstar.reshape(-1)[np.setdiff1d(np.arange(3 * mesh.n), mesh.free)]
        for meth in methods:
            v, info, nit = _run(mesh, vp, meth)
            r, _p, A, _V = residuals(mesh, v, 1.0)
            print(f"{L:>2} {mesh.m:>7} {meth:>12} {info['status']:>16} {nit!s:>5} "
                  f"{info['time']:>7.2f} {A - Emin:>10.2e} {r:>9.1e}", flush=True)


def table_conditioning(levels):
    print("\nTable 3. Conditioning at the converged icosphere (reduced Hessians on the volume "
          "constraint's tangent space)")
    print(f"{'L':>2} {'facets':>7} {'h':>7} | {'full lam_min':>12} {'tang.frac':>9} "
          f"{'lam_2':>10} {'lam_max':>8} {'cond':>9} | {'normal lam_min':>14} {'lam_max':>8} "
          f"{'cond':>9}")
    for L in levels:
        v0, f = icosphere(L)
        mesh = Mesh(v0, f)
        v, _ = newton(mesh, v0 * R_EXACT, method="full")
        _, p, _A, _V = residuals(mesh, v, 1.0)
        _, _, _gA, gV, HA, HV, _ = mesh.evaluate(v)
        fr = mesh.free
        H = (HA - p * HV)
        lam, lmax, vec = reduced_eigs(H[fr][:, fr].tocsr(), gV[fr], k=3)
        tf = tangential_fraction(mesh, v, vec[:, 0])
        Nb = normal_basis(mesh.normals(v))
        keep = np.ones(mesh.n, bool)
        keep[np.setdiff1d(np.arange(3 * mesh.n), fr) // 3] = False
        Nb = Nb[:, keep]
        lamn, lmaxn, _ = reduced_eigs((Nb.T @ H @ Nb).tocsr(), Nb.T @ gV, k=2)
        print(f"{L:>2} {mesh.m:>7} {mesh.h(v):>7.4f} | {lam[0]:>12.3e} {tf:>9.3f} "
              f"{lam[1]:>10.3e} {lmax:>8.3f} {lmax / lam[0]:>9.2e} | {lamn[0]:>14.3e} "
              f"{lmaxn:>8.3f} {lmaxn / lamn[0]:>9.2e}", flush=True)


def table_path(levels, methods):
    print("\nTable 4. Path dependence: two random perturbations (0.05 h, seeds 11 and 12) of the "
          "same converged icosphere, solved again; final energies minus the discrete minimum")
    print(f"{'L':>2} {'facets':>7} {'method':>12} {'E1-E_min':>10} {'E2-E_min':>10} "
          f"{'E2-E1':>10} {'res_all 1':>9} {'res_all 2':>9}")
    for L in levels:
        v0, f = icosphere(L)
        mesh = Mesh(v0, f)
        vstar, _ = newton(mesh, v0 * R_EXACT, method="full")
        Emin = _area_only(mesh, vstar)
        pin = np.setdiff1d(np.arange(3 * mesh.n), mesh.free)
        starts = []
        for seed in (11, 12):
            rng = np.random.default_rng(seed)
            vp = vstar + 0.05 * mesh.h(vstar) * rng.standard_normal(vstar.shape)
            vp.reshape(-1)[pin] = vstar.reshape(-1)[pin]
            starts.append(vp)
        for meth in methods:
            out = [residuals(mesh, _run(mesh, vp, meth)[0], 1.0) for vp in starts]
            e1, e2 = out[0][2] - Emin, out[1][2] - Emin
            print(f"{L:>2} {mesh.m:>7} {meth:>12} {e1:>10.2e} {e2:>10.2e} {e2 - e1:>10.2e} "
                  f"{out[0][0]:>9.1e} {out[1][0]:>9.1e}", flush=True)


def table_order(levels):
    print("\nTable 5. Energy of the discrete minimum against (36 pi)^(1/3) = "
          f"{E_EXACT:.12f}, icosphere meshes")
    print(f"{'L':>2} {'facets':>7} {'energy':>17} {'rel. error':>11} {'order':>6} "
          f"{'Rich h2 rel':>12} {'Rich h2,h4 rel':>15} {'P rel. error':>12} {'nit':>4} "
          f"{'time s':>7}")
    Es, R1 = [], []
    for L in levels:
        v0, f = icosphere(L)
        mesh = Mesh(v0, f)
        v, info = newton(mesh, v0 * R_EXACT, method="full")
        _r, p, A, _V = residuals(mesh, v, 1.0)
        Es.append(A)
        err = (A - E_EXACT) / E_EXACT
        order = (math.log((Es[-2] - E_EXACT) / (A - E_EXACT)) / math.log(2.0)
                 if len(Es) > 1 else float("nan"))   # h halves per level
        r1 = (4 * Es[-1] - Es[-2]) / 3 if len(Es) > 1 else float("nan")
        R1.append(r1)
        r2 = (16 * R1[-1] - R1[-2]) / 15 if len(R1) > 2 else float("nan")
        print(f"{L:>2} {mesh.m:>7} {A:>17.12f} {err:>11.3e} {order:>6.2f} "
              f"{(r1 - E_EXACT) / E_EXACT:>12.2e} {(r2 - E_EXACT) / E_EXACT:>15.2e} "
              f"{(p - P_EXACT) / P_EXACT:>12.3e} {info['nit']:>4} {info['time']:>7.2f}",
              flush=True)


class ContactEnergy:
    """Surface Evolver's contact energy on the plane z = 0 (mound.fe's constraint 1): the edge
    integral of ``w = (-WALLT y, 0, 0)``, ``WALLT = -cos(theta)``, along the boundary edges in
    the direction the outward facets give them: ``-cos(theta)`` times the wetted area."""

    def __init__(self, bedges, n, theta_deg):
        self.a, self.b = bedges[:, 0], bedges[:, 1]
        self.w = -math.cos(math.radians(theta_deg))
        self.n = n
        k = self.w / 2.0
        xa, ya, xb, yb = 3 * self.a, 3 * self.a + 1, 3 * self.b, 3 * self.b + 1
        # E = -k sum (ya + yb)(xb - xa): bilinear, constant Hessian
        r = np.concatenate([xa, ya, xa, yb, xb, ya, xb, yb])
        c = np.concatenate([ya, xa, yb, xa, ya, xb, yb, xb])
        d = np.concatenate([np.full(len(xa), k)] * 4 + [np.full(len(xa), -k)] * 4)
        self.H = sp.csr_matrix((d, (r, c)), shape=(3 * n, 3 * n))

    def value(self, v):
        pa, pb = v[self.a], v[self.b]
        return float(-self.w / 2.0 * np.sum((pa[:, 1] + pb[:, 1]) * (pb[:, 0] - pa[:, 0])))

    def grad(self, v):
        pa, pb = v[self.a], v[self.b]
        k = self.w / 2.0
        g = np.zeros((self.n, 3))
        np.add.at(g[:, 0], self.a, k * (pa[:, 1] + pb[:, 1]))
        np.add.at(g[:, 0], self.b, -k * (pa[:, 1] + pb[:, 1]))
        np.add.at(g[:, 1], self.a, -k * (pb[:, 0] - pa[:, 0]))
        np.add.at(g[:, 1], self.b, -k * (pb[:, 0] - pa[:, 0]))
        return g.ravel()

    def hess(self, v):
        return self.H


def open_cube():
    """mound.fe's start: the unit cube on z = 0 without its bottom, squares split in four."""
    v, f = cube()
    v = v + np.array([0.0, 0.0, 0.5])
    bottom = np.all(np.isclose(v[f][:, :, 2], 0.0), axis=1)
    f = f[~bottom]
    used = np.unique(f)
    remap = -np.ones(len(v), np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


def boundary_edges(f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = {tuple(x) for x in e}
    return np.array([x for x in e if (x[1], x[0]) not in key], dtype=np.int64)


def cap_exact(theta_deg, volume=1.0):
    c = math.cos(math.radians(theta_deg))
    R = (3.0 * volume / (math.pi * (1 - c) ** 2 * (2 + c))) ** (1.0 / 3.0)
    h = R * (1 - c)
    return 2 * math.pi * R * h - c * math.pi * (R * math.sin(math.radians(theta_deg))) ** 2, 2 / R


def cap_mesh(v, f, theta):
    """Mesh of the cap: z pinned on the contact line (the level set z = 0 eliminated), and the
    gauge (x, y of the top vertex, y of the contact vertex of largest x) pinned."""
    on = np.isclose(v[:, 2], 0.0)
    top = int(np.argmax(v[:, 2] - 1e-9 * (v[:, 0] ** 2 + v[:, 1] ** 2)))
    c = int(np.argmax(np.where(on, v[:, 0], -np.inf)))
    pinned = sorted(set((3 * np.flatnonzero(on) + 2).tolist() + [3 * top, 3 * top + 1, 3 * c + 1]))
    return Mesh(v, f, pinned=pinned, extra=ContactEnergy(boundary_edges(f), len(v), theta))


def table_cap(max_level, methods=("tshift", "full")):
    print("\nTable 6. Drop on the plane z = 0, volume 1, contact energy -cos(theta) per wetted "
          "area (Surface Evolver's edge integral), coarse to fine from mound.fe's open cube, "
          "equiangulated between solves")
    print(f"{'theta':>5} {'method':>7} {'L':>2} {'facets':>7} {'status':>16} {'nit':>8} "
          f"{'flips':>5} "
          f"{'energy':>16} {'rel. error':>11} {'order':>6} {'Rich h2':>9} {'Rich h2,h4':>11} "
          f"{'P rel.':>9} {'res_all':>8}")
    for theta in (90.0, 45.0):
        E_ex, P_ex = cap_exact(theta)
        for meth in methods:
            v, f = open_cube()
            Es, R1 = [], []
            for L in range(max_level + 1):
                if L:
                    v, f = refine(v, f)
                nits, flips = [], 0
                for _ in range(6):   # solve, equiangulate, solve again until no flip
                    mesh = cap_mesh(v, f, theta)
                    v, info = newton(mesh, v, method=meth, max_iter=100)
                    nits.append(str(info["nit"]))
                    f2, k = equiangulate(v, f)
                    if not k:
                        break
                    f, flips = f2, flips + k
                r, p, A, _V = residuals(mesh, v, 1.0)
                Es.append(A)
                order = (math.log((Es[-2] - E_ex) / (A - E_ex)) / math.log(2.0)
                         if len(Es) > 1 and (A - E_ex) * (Es[-2] - E_ex) > 0 else float("nan"))
                r1 = (4 * Es[-1] - Es[-2]) / 3 if len(Es) > 1 else float("nan")
                R1.append(r1)
                r2 = (16 * R1[-1] - R1[-2]) / 15 if len(R1) > 2 else float("nan")
                print(f"{theta:>5.0f} {meth:>7} {L:>2} {mesh.m:>7} {info['status']:>16} "
                      f"{'+'.join(nits):>8} {flips:>5} {A:>16.12f} {(A - E_ex) / E_ex:>11.3e} {order:>6.2f} "
                      f"{(r1 - E_ex) / E_ex:>9.1e} {(r2 - E_ex) / E_ex:>11.1e} "
                      f"{(p - P_ex) / P_ex:>9.2e} {r:>8.1e}", flush=True)


def dump_energy(path):
    """Energy of the vertices of a Surface Evolver dump of mound.fe (any ``angle``).

    Facet tension 1 on every face whose density is not 0, plus the contact energy of
    constraint 1, ``integral -(WALLT * y) dx`` along each non-fixed edge on it in the edge's own
    direction (exact for a straight edge: the mean of y times dx), ``WALLT = -cos(angle)``.
    Returns (dump's total energy, area, contact energy)."""
    import re
    with open(path) as fh:
        txt = fh.read()
    total = float(re.search(r"// Total energy: (\S+)", txt).group(1))
    angle = float(re.search(r"PARAMETER angle = (\S+)", txt).group(1))
    walt = -math.cos(angle * math.pi / 180.0)

    def section(name, nxt):
        a = txt.index("\n" + name + " ")
        b = txt.index("\n" + nxt + " ", a)
        return [ln for ln in txt[a:b].splitlines() if ln.strip()[:1].isdigit()]

    verts = {int(t[0]): np.array([float(u) for u in t[1:4]])
             for t in (ln.split() for ln in section("vertices", "edges"))}
    edges = {}
    for ln in section("edges", "faces"):
        t = ln.split()
        edges[int(t[0])] = (int(t[1]), int(t[2]), "constraints 1" in ln, "fixed" in ln)
    area = 0.0
    for ln in section("faces", "bodies"):
        body = re.sub(r"/\*.*?\*/", "", ln)
        if "density 0" in body:
            continue
        loop = [int(u) for u in body.split()[1:4]]
        x0, x1, x2 = (verts[edges[abs(e)][0] if e > 0 else edges[abs(e)][1]] for e in loop)
        area += 0.5 * np.linalg.norm(np.cross(x1 - x0, x2 - x0))
    contact = 0.0
    for a, b, on, fixed in edges.values():
        if on and not fixed:
            p, q = verts[a], verts[b]
            contact += -walt * 0.5 * (p[1] + q[1]) * (q[0] - p[0])
    return total, float(area), float(contact)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-level", type=int, default=4)
    ap.add_argument("--tables", default="1,2,3,4,5")
    ap.add_argument("--methods", default="full,normal,tshift,normal+full")
    ap.add_argument("--dump", help="a Surface Evolver dump of mound.fe: print its energy check "
                    "and exit")
    a = ap.parse_args()
    if a.dump:
        total, area, contact = dump_energy(a.dump)
        print(f"dump total energy {total!r}; facets' area {area!r} + contact {contact!r} = "
              f"{area + contact!r}; relative difference {(area + contact - total) / total:.1e}")
        return
    methods = a.methods.split(",")
    tables = {int(t) for t in a.tables.split(",")}
    levels = list(range(1, a.max_level + 1))
    if 5 in tables:
        table_order(list(range(a.max_level + 2)))
    if 3 in tables:
        table_conditioning(levels)
    if 2 in tables:
        table_perturbed(levels, methods)
    if 1 in tables:
        table_crude(levels, methods)
    if 4 in tables:
        table_path(levels[:-1] or levels, methods)
    if 6 in tables:
        table_cap(a.max_level)



if __name__ == "__main__":
    main()
