"""Free vertices on parametric boundaries: the curve parameter as the unknown (the surface model).

Surface Evolver's boundary vertices carry their parameter ``p1``; the vertex sits at the
boundary's formula ``x(p)``. Here a free vertex on a :class:`~lisfem.model.surface.
SurfaceBoundary` (a *sliding* vertex, ``Surface.sliding_vertices``) has one unknown, ``p``, in
place of its three coordinates, so it moves along its curve exactly, with no constraint row.

:class:`BoundarySurfaceProblem` is a :class:`~lisfem.assembly.surface_problem.SurfaceProblem`
(the same methods and attributes the solvers use) around an inner ``SurfaceProblem`` in which the
sliding vertices are ordinary free vertices. Every kernel is evaluated there, in coordinates;
the derivatives are mapped to the parameters by the chain rule, with ``x(p)``, ``x'(p)`` and
``x''(p)`` from ``jax.jvp`` of the boundary's JAX-traceable ``xyz`` (exact, compiled per curve):

    gradient  g_p = T^T g_x,      rows' Jacobian  A_p = A_x T,
    Hessian   H_p = T^T H_x T  +  diag_v( dL/dx_v . x_v''(p_v) )   (on the parameters),

``T`` (n_x, n) the Jacobian of the coordinates in the unknowns (identity on the other free
vertices, the column ``x'(p_v)`` for a sliding vertex), ``L`` the Lagrangian at the given
multipliers. No kernel knows about boundaries (the string model's :mod:`lisfem.model.boundary`
does the same in 2D). A sliding vertex may carry no level set or wall (refused by ``Surface``).

Units: ``p`` as the formulas define it (an angle on a ring); the gradient entry of a parameter
is the tangential force times ``|x'(p)|`` (energy per unit of ``p``).

The rigid motions: a motion is free only if it moves every sliding vertex along its curve (a
rotation about a circular ring's axis), moves no fixed vertex, and leaves the energy and volumes
unchanged as a finite motion. For a surface with rows (volumes, level sets) such a motion is
pinned by one parameter (the gauge); a surface without rows keeps it (the tangential shift
makes the step's matrix definite, and the true-minimum test by eigenvalues counts the exact
zero as a zero: :func:`lisfem.solver.surface_driver.escape_saddles`).
"""

from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.problem import Linearization, kernel_size
from lisfem.assembly.surface_problem import (SurfaceProblem, pivoted_columns, rigid_velocities,
                                             screw_motion)
from lisfem.model.surface import Surface

#: how far (relative to the surface's size) a sliding vertex may be from its curve when the
#: solver hands its coordinates back (round-off perturbations are 1e-13)
ON_CURVE_RTOL = 1e-9
#: states whose parameters are remembered (pack after unpack finds them without a projection)
CACHE = 64


@lru_cache(maxsize=None)
def curve_kernel(boundary):
    """The jitted ``p (k,) -> (x, x', x'')``, each ``(k, 3)``, of a boundary's ``xyz`` (forward
    mode twice, :func:`lisfem.model.boundary.curve_derivatives`; compiled per curve and per
    padded size)."""
    from lisfem.model.boundary import curve_derivatives
    return curve_derivatives(boundary.xyz)


def surface_problem(surface: Surface, active_walls=()):
    """The compiled problem of ``surface``: a :class:`BoundarySurfaceProblem` when it has free
    vertices on a boundary, else a plain :class:`SurfaceProblem`."""
    if len(surface.sliding_vertices):
        return BoundarySurfaceProblem(surface, active_walls=active_walls)
    return SurfaceProblem(surface, active_walls=active_walls)


class BoundarySurfaceProblem:
    """A surface's problem whose sliding vertices' unknowns are their curve parameters (module
    docstring). The unknowns: per free vertex in vertex order its three coordinates, or its
    parameter if it slides."""

    def __init__(self, surface: Surface, active_walls=()):
        self.inner = SurfaceProblem(surface, active_walls=active_walls)
        self.surface = surface
        inner = self.inner
        sl = np.asarray(surface.sliding_vertices, dtype=np.int64)
        slide = np.zeros(surface.n_vertices, bool)
        slide[sl] = True
        x_of, y_of, col = [], [], 0
        sl_y = np.zeros(len(sl), np.int64)
        pos = {int(v): i for i, v in enumerate(sl)}
        for v in np.flatnonzero(inner.free).tolist():
            if slide[v]:
                sl_y[pos[v]] = col
                col += 1
            else:
                x_of.append(inner.dof[v])
                y_of.append(col + np.arange(3))
                col += 3
        self.n = col
        self._int_x = np.concatenate(x_of) if x_of else np.zeros(0, np.int64)
        self._int_y = np.concatenate(y_of) if y_of else np.zeros(0, np.int64)
        self.sliding = sl
        self._sl_y = sl_y
        self._sl_x = inner.dof[sl]                                       # (k, 3)
        self._sl_b = np.asarray(surface.vertex_boundary[sl], dtype=np.int64)
        self._cache: OrderedDict = OrderedDict()

    #: the inner problem's names that are in its unknowns (coordinates), not these
    _NOT_DELEGATED = frozenset({"inner", "rigid_modes", "null_rigid_modes", "dof", "facet_dofs"})

    def __getattr__(self, name):
        # what does not depend on the unknowns (names, targets, walls, geometry of coords)
        if name in BoundarySurfaceProblem._NOT_DELEGATED:
            raise AttributeError(f"BoundarySurfaceProblem has no {name!r} (the inner "
                                 "SurfaceProblem's is in coordinates)")
        return getattr(self.inner, name)

    # -- the curves ----------------------------------------------------------------------------
    def curve_derivatives(self, p):
        """``(x, x', x'')`` ``(k, 3)`` of the sliding vertices at their parameters ``p (k,)``."""
        p = np.asarray(p, dtype=np.float64)
        out = [np.zeros((len(p), 3)) for _ in range(3)]
        for b in np.unique(self._sl_b).tolist():
            sel = np.flatnonzero(self._sl_b == b)
            k = len(sel)
            pp = np.full(kernel_size(k), p[sel[0]])
            pp[:k] = p[sel]
            vals = curve_kernel(self.surface.boundaries[b])(pp)
            for o, a in zip(out, vals):
                o[sel] = np.asarray(a)[:k]
        return tuple(out)

    def _key(self, coords):
        return np.ascontiguousarray(np.asarray(coords, dtype=np.float64)[self.sliding]).tobytes()

    def parameters(self, coords) -> np.ndarray:
        """The sliding vertices' parameters at ``coords`` (N, 3): remembered from
        :meth:`unpack`, else the curve's nearest points (Gauss-Newton from the surface's or the
        last state's parameters, whichever is nearer).

        Raises
        ------
        ValueError
            A sliding vertex farther than :data:`ON_CURVE_RTOL` of the surface's size from its
            curve."""
        key = self._key(coords)
        if key in self._cache:
            return self._cache[key].copy()
        c = np.asarray(coords, dtype=np.float64)
        guesses = [np.asarray(self.surface.vertex_parameter, dtype=np.float64)[self.sliding]]
        if self._cache:
            guesses.append(next(reversed(self._cache.values())))
        size = float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0
        p = np.zeros(len(self.sliding))
        for i, v in enumerate(self.sliding.tolist()):
            b = self.surface.boundaries[int(self._sl_b[i])]
            g0 = min((g[i] for g in guesses),
                     key=lambda q: float(np.linalg.norm(b.point(q) - c[v])))
            p[i] = b.parameter_near(c[v], g0)
            dist = float(np.linalg.norm(b.point(p[i]) - c[v])) if np.isfinite(p[i]) else np.inf
            if not dist <= ON_CURVE_RTOL * size:
                raise ValueError(f"vertex {v} is {dist:.3e} from its boundary {b.name!r}: a "
                                 "sliding vertex must stay on its curve")
        self._remember(key, p)
        return p

    def _remember(self, key, p):
        self._cache[key] = np.array(p, dtype=np.float64)
        while len(self._cache) > CACHE:
            self._cache.popitem(last=False)

    def coordinate_map(self, coords):
        """``(T, gL)``: ``T`` (n_x, n) CSR, the Jacobian of the inner problem's unknowns (the
        coordinates) in these unknowns at ``coords``, and the second derivatives ``x''(p)``
        ``(k, 3)`` of the sliding vertices."""
        p = self.parameters(coords)
        _, d1, d2 = self.curve_derivatives(p)
        rows = np.r_[self._int_x, self._sl_x.ravel()]
        cols = np.r_[self._int_y, np.repeat(self._sl_y, 3)]
        data = np.r_[np.ones(len(self._int_x)), d1.ravel()]
        T = sp.csr_matrix((data, (rows, cols)), shape=(self.inner.n, self.n))
        return T, d2

    # -- coordinates ---------------------------------------------------------------------------
    def pack(self, coords) -> np.ndarray:
        """The unknowns at vertex coordinates ``coords`` (N, 3)."""
        xv = self.inner.pack(coords)
        X = np.zeros(self.n)
        X[self._int_y] = xv[self._int_x]
        X[self._sl_y] = self.parameters(coords)
        return X

    def unpack(self, X, base=None) -> np.ndarray:
        """Vertex coordinates ``(N, 3)`` with unknowns ``X``: the sliding vertices at their
        curves' points (fixed rows from ``base``, default the surface's)."""
        X = np.asarray(X, dtype=np.float64)
        out = np.array(self.surface.vertices if base is None else base, dtype=np.float64)
        flat = out.reshape(-1)
        free_idx = np.flatnonzero(self.inner.free)
        xi = (3 * free_idx[:, None] + np.arange(3)).ravel()          # inner unknown -> flat
        flat[xi[self._int_x]] = X[self._int_y]
        p = X[self._sl_y]
        pts, _, _ = self.curve_derivatives(p)
        out[self.sliding] = pts
        self._remember(self._key(out), p)
        return out

    def step_lengths(self, d, coords) -> np.ndarray:
        """The displacement of each free vertex by the step ``d`` (to first order:
        ``|x'(p)| |dp|`` for a sliding vertex), length units."""
        T, _ = self.coordinate_map(coords)
        return np.linalg.norm((T @ np.asarray(d, dtype=np.float64)).reshape(-1, 3), axis=1)

    # -- evaluation ----------------------------------------------------------------------------
    def values(self, coords, all_bodies: bool = False, derivatives: bool = False):
        """As :meth:`SurfaceProblem.values`, the Jacobian in these unknowns."""
        out = self.inner.values(coords, all_bodies=all_bodies, derivatives=derivatives)
        if not derivatives:
            return out
        T, _ = self.coordinate_map(coords)
        jac = np.atleast_2d(out[2])
        return out[0], out[1], np.asarray(jac @ T).reshape(jac.shape[0], self.n)

    def constraint_values(self, coords, derivatives: bool = False):
        """As :meth:`SurfaceProblem.constraint_values`, the Jacobian in these unknowns (the rows
        are on other vertices: a sliding vertex carries no level set)."""
        out = self.inner.constraint_values(coords, derivatives=derivatives)
        if not derivatives:
            return out
        T, _ = self.coordinate_map(coords)
        return out[0], (out[1] @ T).tocsr(), out[2]

    def linearize(self, coords, nu_b, nu_c=None) -> Linearization:
        """As :meth:`SurfaceProblem.linearize`, by the chain rule (module docstring)."""
        lin = self.inner.linearize(coords, nu_b, nu_c)
        T, d2 = self.coordinate_map(coords)
        nu_b = np.asarray(nu_b, dtype=float)
        gL = lin.grad.copy()
        if lin.volume_jac.shape[0]:
            gL = gL - np.asarray(lin.volume_jac).T @ nu_b
        if lin.cons_jac.shape[0] and nu_c is not None:
            gL = gL - sp.csr_matrix(lin.cons_jac).T @ np.asarray(nu_c, dtype=float)
        H = (T.T @ lin.hess.tocsr() @ T).tocoo()
        curv = np.einsum("ki,ki->k", gL[self._sl_x], d2)
        hess = sp.coo_matrix((np.r_[H.data, curv], (np.r_[H.row, self._sl_y],
                                                    np.r_[H.col, self._sl_y])),
                             shape=(self.n, self.n))
        vj = np.atleast_2d(lin.volume_jac)
        vjac = np.asarray(vj @ T).reshape(-1, self.n) if vj.shape[0] else np.zeros((0, self.n))
        cjac = (sp.csr_matrix(lin.cons_jac) @ T).tocoo()
        return Linearization(lin.energy, T.T @ lin.grad, lin.volumes, vjac, lin.cons, cjac,
                             hess, all_volumes=lin.all_volumes)

    def tangential_projector(self, coords) -> sp.csr_matrix:
        """``T^T P T``: the inner problem's tangential projector in these unknowns (on a
        sliding vertex ``x'^T (I - n n^T) x'``, positive where the curve is not along the
        normal)."""
        T, _ = self.coordinate_map(coords)
        return (T.T @ self.inner.tangential_projector(coords) @ T).tocsr()

    def bunching(self, coords, fraction: float = 0.05):
        """What a failed solve should say when sliding vertices have bunched (free vertices on a
        curved boundary pair up: docs/surface-model.md, "Free vertices on a ring bunch"): the
        closest two sliding vertices on one curve, if they are nearer than ``fraction`` of the
        mean edge length; else None."""
        c = np.asarray(coords, dtype=np.float64)
        h = self.inner.mean_edge_length(c)
        best = None
        for b in np.unique(self._sl_b).tolist():
            idx = self.sliding[self._sl_b == b]
            if len(idx) < 2:
                continue
            d = np.linalg.norm(c[idx][:, None] - c[idx][None], axis=2)
            d[np.diag_indices(len(idx))] = np.inf
            i, j = np.unravel_index(np.argmin(d), d.shape)
            if d[i, j] < fraction * h and (best is None or d[i, j] < best[0]):
                best = (float(d[i, j]), int(idx[i]), int(idx[j]), self.surface.boundaries[b].name)
        if best is None:
            return None
        return (f"sliding vertices {best[1]} and {best[2]} on boundary {best[3]!r} have bunched "
                f"({best[0]:.2e} apart, the mean edge length {h:.2e}): free vertices on a curved "
                "boundary pair up and have no discrete minimum; fix them or use a straight "
                "boundary")

    # -- rigid motions -------------------------------------------------------------------------
    def free_rigid_modes(self, coords) -> np.ndarray:
        """The rigid motions free on this problem as velocities ``(k, n)`` in these unknowns
        (module docstring): first order (no fixed vertex moves, every sliding vertex moves
        along its curve, no level-set value or held centroid changes), then as a finite motion
        at a perturbed state (sliding vertices stay on their curves, energy and volumes
        unchanged within 1e-9 of their scale)."""
        inner = self.inner
        c0 = np.asarray(coords, dtype=np.float64)
        R = inner.rigid_modes(c0, all_vertices=True).reshape(6, -1, 3)      # (6, N, 3)
        parts = []
        fixed = np.flatnonzero(~inner.free)
        if len(fixed):
            parts.append(R[:, fixed].reshape(6, -1).T)
        _, d1, _ = self.curve_derivatives(self.parameters(c0))
        t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
        vs = R[:, self.sliding]                                              # (6, k, 3)
        normal = vs - np.einsum("mki,ki->mk", vs, t)[:, :, None] * t[None]
        parts.append(normal.reshape(6, -1).T)
        Rx = R[:, inner.free].reshape(6, -1)                                 # inner unknowns
        if inner.m:
            _, C, _ = inner.constraint_values(c0, derivatives=True)
            parts.append(C @ Rx.T)
        if len(inner.targets) > inner.n_body_rows:        # held centroids (Surface.terms)
            parts.append(inner.values(c0, derivatives=True)[2][inner.n_body_rows:] @ Rx.T)
        A = np.vstack(parts)
        scale = np.linalg.norm(A, axis=1, keepdims=True)
        A = A / np.where(scale > 0, scale, 1.0)
        _, sv, vt = np.linalg.svd(A)
        rank = int(np.sum(sv > 1e-9 * max(sv.max(initial=0.0), 1.0)))
        keep = [a for a in vt[rank:] if self._is_symmetry(c0, a @ Rx)]
        if not keep:
            return np.zeros((0, self.n))
        T, _ = self.coordinate_map(c0)
        Tp = sp.linalg.splu(sp.csc_matrix(T.T @ T)) if self.n else None
        return np.array([Tp.solve(T.T @ (a @ Rx)) for a in keep])

    def _is_symmetry(self, coords, velocity) -> bool:
        """Does the rigid motion of (first-order) velocity ``velocity`` (over the inner
        unknowns) map the problem onto itself? Applied to a perturbed state as a finite screw of
        1/100 of the surface's size: every sliding vertex must land on its curve and the energy
        and every volume must not change (1e-9 of their scales; a non-symmetry changes them
        at first or second order, 1e-4 or more)."""
        inner = self.inner
        c = np.asarray(coords, dtype=np.float64).copy()
        free_idx = np.flatnonzero(inner.free)
        moving = free_idx
        v = np.asarray(velocity).reshape(-1, 3)
        tw = np.linalg.lstsq(rigid_velocities(c[moving]), v.ravel(), rcond=None)[0]
        rng = np.random.default_rng(20261224)
        h = inner.mean_edge_length(c)
        p = self.parameters(c)
        plain = np.setdiff1d(free_idx, self.sliding)
        c[plain] += 0.05 * h * rng.uniform(-1.0, 1.0, (len(plain), 3))
        _, d1, _ = self.curve_derivatives(p)
        p = p + 0.05 * h / np.linalg.norm(d1, axis=1) * rng.uniform(-1.0, 1.0, len(p))
        c[self.sliding] = self.curve_derivatives(p)[0]
        size = float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0
        vel = tw[:3] + np.cross(tw[3:], c[moving])
        vmax = float(np.max(np.linalg.norm(vel, axis=1), initial=0.0))
        if vmax == 0.0:
            return True
        eps = 1e-2 * size / vmax
        moved = c.copy()
        moved[moving] = screw_motion(c[moving], eps * tw[:3], eps * tw[3:])
        for i, w in enumerate(self.sliding.tolist()):
            b = self.surface.boundaries[int(self._sl_b[i])]
            q = b.parameter_near(moved[w], p[i])
            if not (np.isfinite(q) and np.linalg.norm(b.point(q) - moved[w]) <= 1e-9 * size):
                return False
        if inner.m and np.any(np.abs(inner.constraint_values(moved)
                                     - inner.constraint_values(c)) > 1e-9 * size):
            return False
        e0, v0 = inner.values(c, all_bodies=True)
        e1, v1 = inner.values(moved, all_bodies=True)
        escale = max(abs(e0), inner.tension_scale() * float(self.surface.total_area(False)))
        if abs(e1 - e0) > 1e-9 * escale:
            return False
        return bool(np.all(np.abs(v1 - v0) <= 1e-9 * np.maximum(np.abs(v0), size ** 3)))

    def gauge_pins(self, coords) -> np.ndarray:
        """The unknowns a step leaves unchanged: for a surface with rows, one per free rigid
        motion (:meth:`free_rigid_modes`), chosen by QR with column pivoting among the sliding
        vertices' parameters first (a ring's rotation: one parameter); none for a surface
        without rows (module docstring)."""
        if not (len(self.inner.targets) or self.inner.m):
            return np.zeros(0, dtype=np.int64)
        modes = self.free_rigid_modes(coords)
        if not len(modes):
            return np.zeros(0, dtype=np.int64)
        chosen = pivoted_columns(modes, (self._sl_y, np.arange(self.n)), len(modes),
                                 lambda diag: 1e-6 * max(diag.max(initial=0.0), 1e-300))
        if len(chosen) != len(modes):
            raise ValueError(f"no gauge for the {len(modes)} free rigid motions of this "
                             "surface with sliding boundary vertices")
        return np.sort(np.array(chosen, dtype=np.int64))


__all__ = ["BoundarySurfaceProblem", "surface_problem", "curve_kernel"]
