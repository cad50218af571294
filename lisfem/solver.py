"""Newton's method on the KKT system of a scene, and the default coarse-to-fine minimiser.

``newton(scene)`` solves on the scene's mesh as given; ``minimize(scene)`` first resamples every
chain (see :mod:`lisfem.mesh`) to a few edges, solves there from the scene's initial guess, then
refines (new vertices on the local circles) and re-solves, level by level, up to the scene's own
resolution. DESIGN.md records why this is the default: full Newton from a crude guess at a fine
resolution folds the curves; coarse to fine converges in 2-3 steps per level.

Newton step. Unknowns are all free vertex coordinates; the step solves the KKT system of the
Lagrangian ``L = E - sum nu_b (V_b - V_b^0) - sum mu_k g_k`` (``lisfem.kkt``) and returns new
multipliers; ``nu_b`` is the pressure ``P_b = dE*/dV_b`` of body ``b``.

Globalisation. An l1 merit function ``E + sum rho_i |c_i|`` with backtracking (Armijo); the
penalty weights grow to exceed the multipliers. The full step is tried first, then with a
second-order correction (the least-norm move back onto the linearised constraints, against the
Maratos effect), then halved. If the step is not a descent direction of the merit, has negative
curvature on the constraints' tangent space, or the matrix is singular (a free bubble can
translate), a Levenberg shift is added to the diagonal of the equilibrated Hessian block and
raised until the step is acceptable; after each good step it is lowered again and it is zero
near convergence, so the final iterations are exact Newton steps (quadratic convergence). Once
the residual is below ``tol`` only the constraints are restored (least-norm correction). A step
that would shrink an edge to under 1/100 of its length, put an axisymmetric vertex at a
negative radius, or make two edges cross is shortened.

Tangential sliding. Moving vertices along their curve is a null (straight curves) or near-null
(curved: the softest reduced-Hessian eigenvalue falls as N^-3, DESIGN.md) direction, and far
from equilibrium it lets vertices cluster. lisfem handles it on purpose with equal-edge
constraints (``_Spacing``): each chain keeps its edges equal in length, one KKT row per plain
vertex. In the 2D string
model the unconstrained discrete minimiser of a chain of one tension already has equal edges
(regular-polygon arcs), so the answer is unchanged and only the conditioning and the iteration
count improve (2-3 Newton steps per level); in the axisymmetric model the equal-spacing
discretisation is selected, second-order accurate like any other. ``spacing=False`` frees every
coordinate (Surface Evolver's ``hessian_normal off``; the engine's ``g`` and ``hessian`` use it).
The KKT matrix is equilibrated (Ruiz scaling, which also handles the 100x shorter edges of tiny
ridges) and factored with pivoting.

Convergence: the scaled KKT residual ``max|dL/dX| / F`` (F = largest tension, times the size of
the scene in the axisymmetric model) below ``tol`` (1e-10), every relative volume error below
``vol_rtol`` (1e-12), and every level-set value below ``tol`` times the scene size -- or below the
round-off floor where that is larger: float64 coordinates move the forces by up to
``10 eps |x| max|H_ii|`` and a body's volume by ``10 eps |x| sum|dV/dx|``, which a ridge 1e-8 of
the droplet's area at 256 edges per interface reaches first (its edges are 1e-6 long). The
floor is recorded in ``history`` (``residual_floor``).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from lisfem._jax import require_float64
from lisfem.admissibility import admissibility
from lisfem.assembly import Linearization, Problem
from lisfem.kkt import BorderedKKT, SingularKKT
from lisfem.mesh import chain_edge_counts, edges_cross, level_counts, refine, resample
from lisfem.scene import Scene

log = logging.getLogger(__name__)

# status codes
CONVERGED, MAX_ITER, LINE_SEARCH, SINGULAR, NON_FINITE, INADMISSIBLE = 0, 1, 2, 3, 4, 5
_MESSAGES = {
    CONVERGED: "converged",
    MAX_ITER: "maximum number of Newton iterations reached",
    LINE_SEARCH: "line search failed: no step decreases the merit function",
    SINGULAR: "KKT system singular even with a large Levenberg shift",
    NON_FINITE: "non-finite energy, volume or derivative",
    INADMISSIBLE: "stationary but not admissible",
}


class SaddleWarning(UserWarning):
    """The reduced Hessian at the end of a solve is not positive definite."""


class SolveError(RuntimeError):
    """Raised by ``minimize(..., throw=True)`` when the solve does not converge."""


@dataclass(frozen=True)
class Solution:
    """Result of :func:`minimize` / :func:`newton` (SciPy-like names).

    x            (N, 2) final vertex coordinates (``scene.vertices``)
    scene        the final mesh (a :class:`~lisfem.scene.Scene`)
    energy       total energy E of the declared terms
    success, status, message   convergence flag, code (0 converged) and text
    nit          Newton iterations, all levels
    history      one record per iteration: level, iteration, energy, residual, volume_error,
                 step, shift
    pressures    body name -> Lagrange multiplier ``P = dE*/dV``
    volumes      body name -> volume at the end
    residual     final scaled KKT residual; ``volume_error`` final max relative volume error
    levels       per coarse-to-fine level: edges per chain, vertices, iterations, residual
    min_reduced_eigenvalue  smallest eigenvalue of the reduced Hessian (None if not computed)
    warnings     texts of warnings raised (for example a saddle)
    kkt          factorisation of the last KKT matrix (reusable for new right-hand sides)
    level_solutions  one Solution per coarse-to-fine level, coarse to fine (minimize only)
    attempts     one record per try of the schedule: coarse, success, message, levels
    contacts     the active set of the walls at the end: one record per vertex held on a wall
                 (vertex, constraint name, force = its multiplier, >= 0)
    """

    x: np.ndarray
    scene: Scene
    energy: float
    success: bool
    status: int
    message: str
    nit: int
    history: tuple
    pressures: Mapping
    volumes: Mapping
    residual: float
    volume_error: float
    levels: tuple = ()
    min_reduced_eigenvalue: float | None = None
    warnings: tuple = ()
    kkt: object = field(default=None, repr=False, compare=False)
    level_solutions: tuple = field(default=(), repr=False, compare=False)
    attempts: tuple = ()
    contacts: tuple = ()

    @property
    def mesh(self) -> Scene:
        return self.scene


def _scales(scene: Scene):
    V = np.asarray(scene.vertices)
    L = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    tmax = float(np.max(np.abs(scene.tensions))) if scene.n_edges else 1.0
    F = tmax * (L if scene.model == "axisymmetric" else 1.0)
    dim = 3 if scene.model == "axisymmetric" else 2
    vols = np.array([abs(b.target) for b in scene.bodies if b.pressure is None])
    vscale = np.where(vols > 0, vols, L ** dim) if len(vols) else vols
    return L, F or 1.0, vscale


def _projector(lin):
    """Factorisation of ``[[I, A^T], [A, 0]]`` with ``A = [C; J]`` (None without constraints).

    Gives least-squares multipliers and least-norm constraint corrections through the same
    sparse bordered solve as the Newton step (linear cost; no dense ``A A^T``).
    """
    if lin.cons_jac.shape[0] + lin.volume_jac.shape[0] == 0:
        return None
    n = lin.grad.shape[0]
    try:
        return BorderedKKT(sp.identity(n, format="csr"), lin.cons_jac, lin.volume_jac)
    except SingularKKT:
        # dependent constraints (a body that cannot change its volume): no least-squares
        # multipliers or corrections; the Newton step reports the singular system
        return None


def _lazy(make):
    """A callable that computes ``make()`` once, on first call."""
    box = []

    def get():
        if not box:
            box.append(make())
        return box[0]

    return get


def _initial_multipliers(lin, proj):
    """Least-squares multipliers: minimise |grad E - A^T nu| (level sets, then volumes)."""
    m, nb = lin.cons_jac.shape[0], lin.volume_jac.shape[0]
    if proj is None:
        return np.zeros(nb), np.zeros(m)
    n = lin.grad.shape[0]
    w = proj.solve(np.r_[lin.grad, np.zeros(m + nb)])[n:]
    return w[m:], w[:m]


def _min_norm_step(lin, proj, cvec):
    """The least-norm ``d`` with ``A d = -c`` (``cvec``: level sets then volumes).

    ``proj`` is a callable returning the :func:`_projector` factorisation (built on first use:
    most iterations near the solution never need it)."""
    n = lin.grad.shape[0]
    P = proj()
    if P is None:
        return np.zeros(n)
    return P.solve(np.r_[np.zeros(n), -cvec])[:n]


_EPS = float(np.finfo(float).eps)


class _Spacing:
    """Equal-edge constraints along every chain: the solver's answer to sliding.

    Sliding vertices along their curve is a null direction of the Hessian where a curve is
    straight and a near-null one where it is curved (the softest eigenvalue falls as N^-3), and
    far from equilibrium it can cluster vertices (next to the axis, in the axisymmetric model).
    Each chain therefore keeps its edges equal in length: one constraint ``L_a - L_b = 0`` per
    plain vertex (consecutive edges a, b), treated like a level set (its own KKT row and
    multiplier, its curvature in the Hessian of the Lagrangian). In the 2D string model with one
    tension per chain the unconstrained discrete minimiser already has equal edges (its arcs
    are regular polygons), so these constraints change nothing there but the conditioning; in
    the axisymmetric model they select the equal-spacing discretisation, which is second-order
    accurate like any other. (Graded meshes, from ``refine_long`` for instance, are solved with
    ``spacing=False``.)
    """

    def __init__(self, prob: Problem, enabled: bool = True):
        from lisfem.mesh import chains

        a, b = [], []
        for ch in (chains(prob.scene) if enabled else ()):
            if len(ch.edges) > 1 and prob.free[list(ch.vertices[1:-1] if not ch.closed
                                                   else ch.vertices[1:])].any():
                a.extend(ch.edges[:-1])
                b.extend(ch.edges[1:])
        self.a = np.array(a, dtype=np.int64)
        self.b = np.array(b, dtype=np.int64)
        self.k = len(a)
        self.n = prob.n
        self.prob = prob
        if self.k:   # scatter plans (topology only): Jacobian rows, then the edges' Hessians
            from lisfem.assembly import _hessian_plan
            dofs = prob._edge_dofs[: prob.scene.n_edges]
            k = self.k
            rows = np.concatenate([np.repeat(np.arange(k), 4), np.repeat(np.arange(k), 4)])
            cols = np.concatenate([dofs[self.a].ravel(), dofs[self.b].ravel()])
            self._j_ok = cols >= 0
            self._j_rows, self._j_cols = rows[self._j_ok], cols[self._j_ok]
            self._h_edges = np.unique(np.concatenate([self.a, self.b]))
            self._h_sel, self._h_rows, self._h_cols = _hessian_plan(dofs[self._h_edges])

    def values(self, coords):
        e = self.prob.scene.edges
        L = np.linalg.norm(coords[e[:, 1]] - coords[e[:, 0]], axis=1)
        return L[self.a] - L[self.b]

    def augment(self, lin, coords, sigma):
        """``lin`` with these constraints appended to the level-set rows (multipliers sigma)."""
        if not self.k:
            return lin
        L, g, h, _ = self.prob.edge_lengths(coords)
        k, n = self.k, self.n
        cat = np.concatenate
        vals = cat([g[self.a].ravel(), -g[self.b].ravel()])[self._j_ok]
        cj = lin.cons_jac.tocoo()
        m = cj.shape[0]
        jac = sp.coo_matrix((cat([cj.data, vals]), (cat([cj.row, m + self._j_rows]),
                                                    cat([cj.col, self._j_cols]))),
                            shape=(m + k, n))
        # Hessian of -sigma . (L_a - L_b): sum_e w_e H(L_e)
        w = (np.bincount(self.b, weights=sigma, minlength=len(L))
             - np.bincount(self.a, weights=sigma, minlength=len(L)))
        e = self._h_edges
        hb = (h[e] * w[e, None, None]).ravel()[self._h_sel]
        Hc = lin.hess.tocoo()
        H = sp.coo_matrix((cat([Hc.data, hb]), (cat([Hc.row, self._h_rows]),
                                                cat([Hc.col, self._h_cols]))), shape=(n, n))
        return Linearization(lin.energy, lin.grad, lin.volumes, lin.volume_jac,
                             cat([lin.cons, L[self.a] - L[self.b]]), jac, H,
                             all_volumes=lin.all_volumes)


class _Walls:
    """The active set of the one-sided constraints (walls, ``LevelSet.side != 0``).

    Every (vertex, wall) pair has the signed value ``c = s g(x_v)``, allowed where ``c >= 0``.
    A pair is *active* while its vertex presses against the wall: it then carries the
    equality row ``c = 0`` in the KKT system, whose multiplier ``mu`` is the contact force
    (``grad E = mu grad c``, so ``mu >= 0`` at a contact). The line search projects a vertex
    that a step would carry through a wall back onto it, and the pair becomes active; a pair
    whose multiplier turns negative (the vertex pulls away) is released. This is the
    Newton/KKT form of Surface Evolver's one-sided constraints (which project a vertex back
    onto a ``NONNEGATIVE`` constraint after each gradient step).
    """

    def __init__(self, prob: Problem, scale: float, coords):
        self.prob = prob
        W = prob.n_walls
        self.movable = prob.free[prob.wall_vertex] if W else np.zeros(0, bool)
        if W and prob.m:
            # a vertex whose level set is parallel to the wall (a contact point on the
            # substrate), or that is pinned by two level sets, is held by those: its walls are
            # only checked (admissibility), never activated (the rows would be dependent)
            gc = prob.constraint_gradients(coords)
            gw = prob.wall_values(coords)[1]
            rows: dict = {}
            for r, (v, _c) in enumerate(prob.cons_vertices):
                rows.setdefault(v, []).append(r)
            for i, v in enumerate(prob.wall_vertex):
                rs = rows.get(int(v), [])
                if len(rs) >= 2:
                    self.movable[i] = False
                elif rs:
                    a, b = gc[rs[0]], gw[i]
                    cross = abs(a[0] * b[1] - a[1] * b[0])
                    if cross <= 1e-6 * np.linalg.norm(a) * np.linalg.norm(b):
                        self.movable[i] = False
        self.active = np.zeros(W, bool)
        self.mu = np.zeros(W)
        self.released = np.zeros(W, np.int64)   # how often each pair was released
        self.scale = scale

    @property
    def k(self) -> int:
        return int(self.active.sum())

    def values(self, coords):
        """Signed values of the active pairs (their constraint rows)."""
        if not self.k:
            return np.zeros(0)
        return self.prob.wall_values(coords, derivatives=False)[0][self.active]

    def project(self, coords, only_inactive: bool = True):
        """``(coords, hit)``: every movable vertex on the wrong side of one of its walls moved
        back onto it (Newton along the wall's gradient); ``hit`` marks the pairs moved."""
        hit = np.zeros(len(self.active), bool)
        if not len(hit):
            return coords, hit
        C = coords
        allowed = self.movable & (~self.active if only_inactive else True)
        for _ in range(20):
            c, g, _h = self.prob.wall_values(C)
            bad = allowed & (c < 0)
            if not bad.any():
                break
            if not hit.any():
                C = np.array(C, dtype=np.float64)
            hit |= bad
            # on the wall to round-off: a step of -c along the gradient, per pair
            step = -(c[bad] / np.maximum(np.sum(g[bad] ** 2, axis=1), 1e-300))[:, None] * g[bad]
            np.add.at(C, self.prob.wall_vertex[bad], step)
            # a vertex exactly on the wall reads c = 0: nudge by round-off to the allowed side
            c2 = self.prob.wall_values(C, derivatives=False)[0]
            under = bad & (c2 < 0) & (np.abs(c2) <= 1e-14 * self.scale)
            if under.any():
                gn = g[under] / np.linalg.norm(g[under], axis=1)[:, None]
                np.add.at(C, self.prob.wall_vertex[under], -c2[under, None] * gn)
        return C, hit

    def augment(self, lin, coords):
        """``lin`` with the active pairs' rows appended to the level-set rows."""
        if not self.k:
            return lin
        prob, a = self.prob, np.flatnonzero(self.active)
        c, g, h = (arr[a] for arr in prob.wall_values(coords))
        d = prob.wall_dofs[a]                    # (k, 2), free by construction
        k, n = len(a), lin.grad.shape[0]
        cat = np.concatenate
        cj = lin.cons_jac.tocoo()
        m = cj.shape[0]
        jac = sp.coo_matrix((cat([cj.data, g.ravel()]),
                             (cat([cj.row, m + np.repeat(np.arange(k), 2)]),
                              cat([cj.col, d.ravel()]))), shape=(m + k, n))
        Hc = lin.hess.tocoo()
        hb = (-self.mu[a, None, None] * h).ravel()
        rows = np.broadcast_to(d[:, :, None], (k, 2, 2)).ravel()
        cols = np.broadcast_to(d[:, None, :], (k, 2, 2)).ravel()
        H = sp.coo_matrix((cat([Hc.data, hb]), (cat([Hc.row, rows]), cat([Hc.col, cols]))),
                          shape=(n, n))
        return Linearization(lin.energy, lin.grad, lin.volumes, lin.volume_jac,
                             cat([lin.cons, c]), jac, H, all_volumes=lin.all_volumes)

    def activate(self, hit):
        new = hit & ~self.active
        self.active |= hit
        self.mu[new] = 0.0
        return bool(new.any())

    def release(self, mu_active, threshold):
        """Release the active pairs whose multiplier (``mu_active``, in active order) is below
        ``-threshold``; returns whether any was released. A pair released three times stays."""
        a = np.flatnonzero(self.active)
        self.mu[a] = mu_active
        out = a[(mu_active < -threshold) & (self.released[a] < 3)]
        if not len(out):
            return False
        self.active[out] = False
        self.mu[out] = 0.0
        self.released[out] += 1
        return True


def _valid_step(prob: Problem, old: np.ndarray, new: np.ndarray, old_len: np.ndarray,
                start_tangled: bool) -> bool:
    """Is the trial position acceptable? The line search halves the step until it is.

    Rejected: non-finite coordinates; an edge shrinking to under 1/100 of its length; an
    axisymmetric vertex at a negative radius; and a step that makes two non-adjacent edges
    cross or touch (``lisfem.mesh.edges_cross``, about linear in the number of edges). The
    crossing check is skipped when the start of the step is already tangled (a crude initial
    guess), so such a mesh can still untangle; ``start_tangled`` is computed once per Newton
    iteration by the caller.
    """
    if not np.all(np.isfinite(new)):
        return False
    e = prob.scene.edges
    L = np.linalg.norm(new[e[:, 1]] - new[e[:, 0]], axis=1)
    if np.any(L < 1e-2 * old_len):
        return False
    if prob.scene.model == "axisymmetric":
        scale = max(1.0, float(np.max(np.abs(new))))   # the same bound as Scene.validate
        if np.any(new[prob.free, 0] < -1e-12 * scale):
            return False
    if not start_tangled and edges_cross(new, e):
        return False
    return True


def _line_search(prob, spacing, walls, X, d, base, C, old_len, lin, proj, rho, cvec, cscale,
                 phi0, dphi, local, start_tangled=None):
    """Backtracking on the l1 merit ``E + rho . |c|``; returns ``(alpha, X_new, checked, hit)``
    or ``(0, None, False, None)``; ``checked``: the new point passed the crossing test; ``hit``:
    the wall pairs whose vertex the trial point was projected back onto its wall (each trial
    point is projected before it is judged, so iterates never cross a wall).

    ``start_tangled``: whether ``C`` has crossing edges, if known (a point accepted by the
    previous line search after a crossing test is not); ``None`` computes it.

    The full step is tried first, then the full step plus a second-order correction (the
    least-norm move back onto the linearised constraints, evaluated at the trial point), which
    avoids the Maratos effect (a good Newton step rejected because the constraints' curvature
    raises the merit), then halved steps.
    """
    targets = prob.targets
    if start_tangled is None:
        start_tangled = edges_cross(C, prob.scene.edges)
    checked = not start_tangled

    found = {}

    def merit(Xt):
        Ct, hit = walls.project(prob.unpack(Xt, base))
        if not _valid_step(prob, C, Ct, old_len, start_tangled):
            return None, None
        e_t, v_t, c_t = prob.values(Ct)
        cv_t = np.r_[c_t, spacing.values(Ct), walls.values(Ct), v_t - targets]
        found["point"] = (prob.pack(Ct), hit)
        return e_t + rho @ np.abs(cv_t), cv_t

    def acceptable(phi, cv_t, alpha):
        if phi is None or not np.isfinite(phi):
            return False
        armijo = phi <= phi0 + 1e-4 * alpha * dphi
        flat = abs(phi - phi0) <= 1e-14 * max(1.0, abs(phi0))
        # near the solution accept a full step whose merit rises only at second order while
        # the constraints improve, never a wild one
        maratos = (local and phi - phi0 <= 1e-8 * max(1.0, abs(phi0))
                   and np.all(np.abs(cv_t) <= 10 * np.abs(cvec) + 1e-13 * cscale))
        return armijo or flat or maratos

    phi, cv_t = merit(X + d)
    if acceptable(phi, cv_t, 1.0):
        return (1.0, *found["point"][:1], checked, found["point"][1])
    if cv_t is not None and len(cv_t):
        X_soc = found["point"][0] + _min_norm_step(lin, proj, cv_t)
        phi_s, cv_s = merit(X_soc)
        if acceptable(phi_s, cv_s, 1.0):
            return (1.0, *found["point"][:1], checked, found["point"][1])
    alpha = 0.5
    while alpha > 1e-10:
        phi, cv_t = merit(X + alpha * d)
        if acceptable(phi, cv_t, alpha):
            return (alpha, *found["point"][:1], checked, found["point"][1])
        alpha *= 0.5
    return 0.0, None, False, None


def _newton(prob: Problem, coords, nu_b, nu_c, *, tol, vol_rtol, max_iter, level, history,
            spacing=True):
    scene = prob.scene
    L, F, vscale = _scales(scene)
    n, m = prob.n, prob.m
    targets = prob.targets
    base = np.array(coords, dtype=np.float64)
    walls = _Walls(prob, L, base)
    start, hit = walls.project(base, only_inactive=False)   # a start through a wall: onto it
    walls.activate(hit)
    X = prob.pack(start)
    shift = 0.0
    rho = None
    edges = scene.edges
    kkt = None
    status = MAX_ITER
    lin = None
    res = verr = np.inf
    it = 0
    spacing = _Spacing(prob, enabled=spacing)
    untangled = False              # known to have no crossing edges (else tested when needed)
    proj0 = None                   # projector factorised at this point for the multipliers
    m_fix = m + spacing.k          # level-set rows, then spacing rows, then active wall rows
    need_multipliers = nu_b is None or nu_c is None or len(nu_c) != m_fix
    mu_floor = 1e-9 * F            # a wall multiplier below -mu_floor releases its vertex
    problem = None
    for it in range(max_iter + 1):
        C = prob.unpack(X, base)
        if need_multipliers:
            lin0 = walls.augment(spacing.augment(
                prob.linearize(C, np.zeros(len(targets)), np.zeros(m)), C,
                np.zeros(spacing.k)), C)
            proj0 = _projector(lin0)     # the constraints' Jacobian does not depend on the
            nb0, nc0 = _initial_multipliers(lin0, proj0)    # multipliers: reused below
            nu_b = nb0 if nu_b is None or len(nu_b) != len(targets) else nu_b
            nu_c = nc0[:m_fix]
            walls.mu[walls.active] = np.maximum(nc0[m_fix:], 0.0)
            need_multipliers = False
        lin_base = spacing.augment(prob.linearize(C, nu_b, nu_c[:m]), C, nu_c[m:])
        lin = walls.augment(lin_base, C)
        m_all = m_fix + walls.k
        nu_call = np.r_[nu_c, walls.mu[walls.active]]
        vals = [lin.energy, lin.grad, lin.volumes, lin.cons, lin.hess.data]
        if not all(np.all(np.isfinite(v)) for v in vals):
            status = NON_FINITE
            break
        r = lin.grad - lin.volume_jac.T @ nu_b - lin.cons_jac.T @ nu_call
        res = float(np.max(np.abs(r)) / F) if n else 0.0
        cvol = lin.volumes - targets
        verr = float(np.max(np.abs(cvol) / vscale)) if len(cvol) else 0.0
        cerr = float(np.max(np.abs(lin.cons)) / L) if m_all else 0.0
        # round-off floors: coordinates carry a relative error eps, which moves the forces by
        # up to eps |x| max|H_ii| and the volumes by eps |x| sum|dV/dx| (tiny ridges next to a
        # large droplet reach these before the requested tolerances)
        xmax = float(np.max(np.abs(C))) if len(C) else 1.0
        res_floor = 10 * _EPS * xmax * float(np.max(np.abs(lin.hess.diagonal()))) / F if n else 0.0
        vol_floor = (10 * _EPS * xmax * np.abs(lin.volume_jac).sum(axis=1) / vscale
                     if len(cvol) else np.zeros(0))
        res_tol = max(tol, res_floor)
        vol_ok = bool(np.all(np.abs(cvol) / vscale <= np.maximum(vol_rtol, vol_floor)))
        history.append(dict(level=level, iteration=it, energy=lin.energy, residual=res,
                            volume_error=verr, constraint_error=cerr, shift=shift,
                            residual_floor=res_floor, active_walls=walls.k))
        log.debug("level %d it %d E=%.15g res=%.3e verr=%.3e walls=%d", level, it, lin.energy,
                  res, verr, walls.k)
        if res <= res_tol and vol_ok and cerr <= tol:
            if walls.k and walls.release(walls.mu[walls.active], mu_floor):
                rho = None          # a vertex pulls away from its wall: not yet a minimum
                proj0 = None
                continue
            problem = admissibility(scene.with_vertices(C))
            status = CONVERGED if not problem else INADMISSIBLE
            break
        if it == max_iter:
            break
        cvec = np.r_[lin.cons, cvol]
        cscale = np.r_[np.full(m_all, L), vscale]
        local = res < 1e-5 and verr < 1e-6 and cerr < 1e-6
        rhs = np.r_[-lin.grad, -lin.cons, -cvol]
        proj = _lazy(lambda lin=lin: _projector(lin)) if proj0 is None else (lambda p=proj0: p)
        proj0 = None
        if rho is not None and len(rho) != len(cvec):
            rho = None              # the active set changed: new penalty weights
        if res <= res_tol:
            # stationary already: only the constraints are off. Restore them with the least-norm
            # correction, which (unlike a Newton step) is blind to exact null modes such as the
            # rotation of a free bubble
            history[-1]["step"] = "restore"
            Cn, hit = walls.project(prob.unpack(X + _min_norm_step(lin, proj, cvec), base))
            X = prob.pack(Cn)
            walls.activate(hit)
            untangled = False       # not checked: the next line search tests the start again
            continue
        step = None
        released = False
        attempt = 0
        while attempt < 12:
            attempt += 1
            try:
                kkt = BorderedKKT(lin.hess, lin.cons_jac, lin.volume_jac, shift=shift)
                z = kkt.solve(rhs)
            except SingularKKT:
                shift = max(1e-8, 100 * shift)
                continue
            d = z[:n]
            nu_new = -z[n:]
            if walls.k and not released and walls.release(nu_new[m_fix:m_all], mu_floor):
                # a vertex pulls away from its wall: drop its row and solve again
                released = True
                lin = walls.augment(lin_base, C)
                m_all = m_fix + walls.k
                nu_call = np.r_[nu_c, walls.mu[walls.active]]
                cvec = np.r_[lin.cons, cvol]
                cscale = np.r_[np.full(m_all, L), vscale]
                rhs = np.r_[-lin.grad, -lin.cons, -cvol]
                proj = _lazy(lambda lin=lin: _projector(lin))
                rho = None
                attempt -= 1
                continue
            big = np.max(np.abs(d)) > 0.5 * L if n else False
            descent = lin.grad @ d
            rho_try = np.maximum(rho if rho is not None else 0,
                                 1.5 * np.maximum(np.abs(nu_new), np.abs(np.r_[nu_call, nu_b]))
                                 + 1e-12 * F)
            dphi = descent - rho_try @ np.abs(cvec)
            ok = np.all(np.isfinite(z)) and not big
            if ok and not local:
                # curvature of the shifted Hessian along the step's tangential part only: the
                # normal part restores the constraints and may see any curvature. The split
                # uses this factorisation (d_n solves the same system with -g replaced by 0, so
                # dt = d - d_n has A dt = 0): one more solve instead of a projector factorisation
                d_n = kkt.solve(np.concatenate([np.zeros(n), -cvec]))[:n]
                dt = d - d_n
                curv = dt @ (lin.hess @ dt) + shift * np.sum((dt / kkt.d[:n]) ** 2)
                ok = dphi < 0 and curv >= -1e-12 * (abs(descent) + 1e-300)
            if ok:
                step = (d, nu_new, dphi, rho_try)
                break
            shift = max(1e-8, 100 * shift)
        if step is None:
            status = SINGULAR
            break
        d, nu_new, dphi, rho = step
        old_len = np.linalg.norm(C[edges[:, 1]] - C[edges[:, 0]], axis=1)
        phi0 = lin.energy + rho @ np.abs(cvec)
        alpha, X_new, untangled, hit = _line_search(
            prob, spacing, walls, X, d, base, C, old_len, lin, proj, rho, cvec, cscale, phi0,
            dphi, local, False if untangled else None)
        accepted = X_new is not None
        if not accepted:
            if shift < 1e6:  # try again with a larger shift before giving up
                shift = max(1e-8 if local else 1e-6, 100 * shift)
                continue
            status = LINE_SEARCH
            break
        history[-1]["step"] = alpha
        X = X_new
        nu_c = nu_c + alpha * (nu_new[:m_fix] - nu_c)
        a = np.flatnonzero(walls.active)
        walls.mu[a] = walls.mu[a] + alpha * (nu_new[m_fix:m_all] - walls.mu[a])
        nu_b = nu_b + alpha * (nu_new[m_all:] - nu_b)
        if walls.activate(hit):
            rho = None
        shift = 0.0 if shift < 1e-12 else shift / 10
    C = prob.unpack(X, base)
    a = np.flatnonzero(walls.active)
    contacts = tuple(dict(vertex=int(prob.wall_vertex[i]),
                          constraint=scene.constraints[prob.wall_constraint[i]].name,
                          force=float(walls.mu[i])) for i in a)
    return dict(coords=C, nu_b=nu_b, nu_c=nu_c, status=status, nit=it, lin=lin, kkt=kkt,
                residual=res, volume_error=verr, contacts=contacts, problem=problem)


def _status_message(out) -> str:
    """The status text, with what makes a stationary state inadmissible."""
    text = _MESSAGES[out["status"]]
    if out.get("problem"):
        text += ": " + "; ".join(out["problem"])
    return text


_DENSE_LIMIT = 1500   # unknowns: the reported mesh is checked up to this size


def _reduced_min_eig(lin, dense_limit: int = _DENSE_LIMIT):
    """Smallest eigenvalue of the Hessian of the Lagrangian on the constraints' tangent space.

    Dense (null-space basis by QR, then ``eigvalsh``) for at most ``dense_limit`` unknowns;
    ``None`` above (Lanczos on the reduced operator stalls on the N^-3 tangential mode). The
    coarse-to-fine minimiser checks the level it reports (its finest), never a coarser one: a
    coarse level can be a saddle where the refined answer is a minimum, and the other way round.
    """
    H = lin.hess
    n = H.shape[0]
    if n == 0 or n > dense_limit:
        return None
    # small dense algebra: with other processes on the cores, multithreaded BLAS spins (measured
    # 18 ms alone, 0.8-1.1 s beside a running benchmark); one thread is as fast here
    with threadpool_limits(1):
        return _reduced_min_eig_dense(H, lin)


def _reduced_min_eig_dense(H, lin):
    n = H.shape[0]
    A = sp.vstack([sp.csr_matrix(lin.volume_jac), lin.cons_jac]).toarray()
    if A.shape[0]:
        # null-space basis from a complete QR of A^T (cheaper than an SVD; A has full row rank
        # unless constraints repeat, which the rank test catches)
        Q, R = np.linalg.qr(A.T, mode="complete")
        dr = np.abs(np.diag(R)) if R.size else np.zeros(0)
        rank = int(np.sum(dr > 1e-12 * (dr.max() if dr.size else 1.0)))
        Z = Q[:, rank:]
    else:
        Z = np.eye(n)
    if Z.shape[1] == 0:
        return None
    return float(np.linalg.eigvalsh(Z.T @ (H @ Z)).min())


def _finish(prob, out, history, levels, check_stability, throw, stability_lin=None,
            level_solutions=(), attempts=(), message=None):
    scene = prob.scene.with_vertices(out["coords"])
    lin = out["lin"]
    status = out["status"]
    msgs = []
    min_eig = None
    check = stability_lin if stability_lin is not None else lin
    if check_stability and status == CONVERGED and check is not None:
        min_eig = _reduced_min_eig(check)
        hscale = float(abs(check.hess.tocsr()).max()) if check.hess.nnz else 1.0
        if min_eig is not None and min_eig < -1e-9 * hscale:
            text = (f"the reduced Hessian is not positive definite (smallest eigenvalue "
                    f"{min_eig:.3e}): the equilibrium is a saddle, not a minimum")
            msgs.append(text)
            warnings.warn(text, SaddleWarning, stacklevel=3)
    energy = lin.energy if lin is not None else float("nan")
    sol = Solution(
        x=scene.vertices, scene=scene, energy=float(energy), success=status == CONVERGED,
        status=status, message=message or _status_message(out), nit=sum(lv["nit"] for lv in levels),
        history=tuple(history),
        pressures=_pressures(prob, out["nu_b"]), volumes=_volumes(prob, lin),
        residual=float(out["residual"]), volume_error=float(out["volume_error"]),
        levels=tuple(levels), min_reduced_eigenvalue=min_eig, warnings=tuple(msgs),
        kkt=out["kkt"], level_solutions=level_solutions, attempts=attempts,
        contacts=out.get("contacts", ()))
    if throw and not sol.success:
        raise SolveError(f"{sol.message} (level {len(levels)}, residual {sol.residual:.3e}, "
                         f"volume error {sol.volume_error:.3e})")
    return sol


def newton(scene: Scene, *, tol: float = 1e-10, vol_rtol: float = 1e-12, max_iter: int = 50,
           pressures: Mapping | None = None, check_stability: bool = True,
           throw: bool = False, spacing: bool = True) -> Solution:
    """Newton/KKT iterations on the scene's mesh as given (no refinement).

    ``pressures`` seeds the volume multipliers (body name -> value); otherwise they start from a
    least-squares fit. ``max_iter=1`` is one Newton step (Surface Evolver's ``hessian``).
    ``spacing=False`` drops the equal-edge constraints (see ``_Spacing``): every coordinate is
    then free, which is the discrete problem Surface Evolver solves with ``hessian_normal off``.
    """
    require_float64()
    prob = Problem(scene)
    nu_b = None if pressures is None else np.array([pressures[b] for b in prob.body_names])
    history: list = []
    out = _newton(prob, np.asarray(scene.vertices), nu_b, None, tol=tol, vol_rtol=vol_rtol,
                  max_iter=max_iter, level=0, history=history, spacing=spacing)
    levels = [dict(edges=chain_edge_counts(scene), vertices=scene.n_vertices, nit=out["nit"],
                   residual=out["residual"])]
    return _finish(prob, out, history, levels, check_stability, throw)


def _pressures(prob, nu_b):
    """Body name -> pressure: the multipliers, and the prescribed pressures."""
    out = {b.name: float(b.pressure) for b in prob.scene.bodies if b.pressure is not None}
    if nu_b is not None:
        out.update(zip(prob.body_names, map(float, nu_b)))
    return MappingProxyType({name: out[name] for name in prob.all_body_names if name in out})


def _volumes(prob, lin):
    if lin is None:
        return MappingProxyType({})
    return MappingProxyType(dict(zip(prob.all_body_names, map(float, lin.all_volumes))))


def _level_solution(prob, out, history, level):
    """A light Solution for one level of a coarse-to-fine solve (no stability check)."""
    lin = out["lin"]
    scene = prob.scene.with_vertices(out["coords"])
    return Solution(
        x=scene.vertices, scene=scene,
        energy=float(lin.energy) if lin is not None else float("nan"),
        success=out["status"] == CONVERGED, status=out["status"],
        message=_status_message(out), nit=out["nit"], history=tuple(history),
        pressures=_pressures(prob, out["nu_b"]), volumes=_volumes(prob, lin),
        residual=float(out["residual"]), volume_error=float(out["volume_error"]),
        levels=(level,))


def _continue_parameters(start: Scene, scene: Scene, pressures, opts):
    """Solve ``start`` (same topology as ``scene``, the data its coordinates were made for),
    then walk its parameters to ``scene``'s (:mod:`lisfem.continuation`). Returns
    ``(scene with the walked coordinates or None, pressures, record)``."""
    from lisfem.continuation import scene_path, walk
    try:
        path = scene_path(start, scene)
    except ValueError as exc:
        log.info("no parameter continuation: %s", exc)
        return None, pressures, dict(t=0.0, reason=str(exc))

    def solve(sc, prev):
        return newton(sc, pressures=None if prev is None else dict(prev.pressures),
                      check_stability=False, **opts)

    first = newton(start, pressures=pressures, check_stability=False, **opts)
    if not first.success:
        log.info("no parameter continuation: the start scene does not converge (%s)",
                 first.message)
        return None, pressures, dict(t=0.0, nit=first.nit, reason=first.message)
    res = walk(path, solve, first)
    record = dict(t=res.t, nit=first.nit + res.nit, steps=len(res.steps))
    log.info("parameter continuation reached t = %g in %d steps (%d Newton iterations)",
             res.t, len(res.steps), record["nit"])
    if not res.success:
        return None, pressures, record
    return scene.with_vertices(res.solution.x), dict(res.solution.pressures), record


def _coarse_to_fine(scene, coarse, counts, pressures, opts, start=None, relax_volumes=False):
    """One pass of the schedule; returns (prob, out, history, levels, level_solutions, lin,
    continuation record)."""
    schedule = (level_counts(chain_edge_counts(scene) if counts is None else list(counts), coarse)
                if coarse is not None else [None])
    direct = schedule[0] is None or (len(schedule) == 1 and counts is None)
    current = scene if direct else resample(scene, schedule[0])
    record = None
    if start is not None or relax_volumes:
        try:
            first = current if start is None else start if direct else resample(start, schedule[0])
        except (ValueError, IndexError) as exc:
            first = None
            record = dict(t=0.0, reason=f"the start scene's chains differ ({exc})")
        if first is not None and relax_volumes:
            # the guess holds its own volumes: relax the shape at those, then walk the volumes
            _, vols, _ = Problem(first).values(np.asarray(first.vertices), all_bodies=True)
            first = first.with_targets({b.name: float(v) for b, v in zip(first.bodies, vols)
                                        if b.pressure is None and v != 0})
        if first is not None:
            walked, pressures, record = _continue_parameters(first, current, pressures, opts)
            current = walked if walked is not None else current
    history: list = []
    levels: list = []
    level_sols: list = []
    nu_b = None
    prob = out = stability_lin = None
    for k, counts_k in enumerate(schedule):
        if k > 0:
            current = refine(prob.scene.with_vertices(out["coords"]), counts_k)
        prob = Problem(current)
        if k == 0 and pressures is not None:
            nu_b = np.array([pressures[b] for b in prob.body_names], dtype=float)
        start = len(history)
        out = _newton(prob, np.asarray(current.vertices), nu_b, None, history=history, level=k,
                      **opts)
        levels.append(dict(edges=chain_edge_counts(current), vertices=current.n_vertices,
                           nit=out["nit"], residual=out["residual"]))
        level_sols.append(_level_solution(prob, out, history[start:], levels[-1]))
        if out["status"] != CONVERGED:
            break
        nu_b = out["nu_b"]
        stability_lin = out["lin"]     # the reported (finest) level is the one checked
    return prob, out, history, levels, level_sols, stability_lin, record


def minimize(scene: Scene, *, coarse: int = 8, refine_levels: bool = True, retry: bool = True,
             counts=None, pressures: Mapping | None = None, tol: float = 1e-10,
             vol_rtol: float = 1e-12, max_iter: int = 50, check_stability: bool = True,
             throw: bool = False, spacing: bool = True, start: Scene | None = None) -> Solution:
    """Minimise the scene's energy at its target volumes, coarse to fine (the default).

    Every chain is first resampled to at most ``coarse`` edges (halving), solved, then refined
    level by level up to ``counts`` edges per chain (default: the scene's own mesh), each level
    starting from the previous equilibrium and pressures (``pressures`` seeds the first level).
    If a level fails and ``retry`` is set, the whole schedule restarts with the coarse level
    doubled (up to a direct solve): a too-coarse first level can misrepresent a near-spreading
    oil. If the first try fails, the second starts from the volumes the guess holds (the shape
    relaxed at those, then the volumes walked to the targets, :mod:`lisfem.continuation`), the
    usual remedy for a guess made for other parameters; if every try fails, a last one solves
    without the equal-edge rows (``spacing``).
    ``refine_levels=False`` solves on the given mesh only. The result keeps every level
    (``level_solutions``, for error estimates) and every try (``attempts``). Failures are
    reported in the result (``success``, ``status``, ``message``, which then also names any
    condition that rules out an equilibrium, see :func:`lisfem.diagnose`) or raised as
    :class:`SolveError` with ``throw=True``. ``spacing`` keeps the edges of each chain equal in
    length; see ``_Spacing`` and :func:`newton`.

    ``start``: a scene with the same chains whose physical data the initial coordinates were
    made for (a datafile at its own PARAMETER values, when the caller changed some). The first
    level then solves ``start``, walks its data to this scene's (:mod:`lisfem.continuation`)
    on the coarse mesh, and only then refines; if that walk fails, the first level starts from
    the coordinates as given. Each try's record in ``attempts`` says how far it got.
    """
    require_float64()
    opts = dict(tol=tol, vol_rtol=vol_rtol, max_iter=max_iter, spacing=spacing)
    top = max(chain_edge_counts(scene) if counts is None else counts, default=1)
    c = max(1, int(coarse)) if refine_levels else None
    attempts = []
    c0 = c
    relax = False
    while True:
        prob, out, history, levels, level_sols, stability_lin, record = _coarse_to_fine(
            scene, c, counts if refine_levels else None, pressures, opts, start, relax)
        ok = out["status"] == CONVERGED
        attempts.append(dict(coarse=c, spacing=opts["spacing"], success=ok,
                             message=_status_message(out), levels=len(levels),
                             volumes_from_guess=relax,
                             **({"continuation": record} if record else {})))
        if ok or not retry:
            break
        if not relax and len(attempts) == 1:
            # a start far from any minimum (a guess made for other parameters): relax the shape
            # at the volumes the guess holds, then walk the volumes to the targets
            log.info("first try failed (%s); retrying from the guess's own volumes",
                     _status_message(out))
            relax = True
            continue
        if c is None or c >= top:
            if not opts["spacing"]:
                break
            # last resort: the equal-edge rows are a conditioning aid, not physics, and on a
            # few edges far from equilibrium they can make the constraints dependent (Surface
            # Evolver's slidestr.fe, 3 edges); solve with every coordinate free
            log.info("every coarse level failed with equal-edge rows; retrying without them")
            opts = dict(opts, spacing=False)
            c = c0
            continue
        log.info("coarse level %d failed at level %d (%s); retrying with %d", c, len(levels),
                 _status_message(out), 2 * c)
        c *= 2
    message = None
    if not ok:
        from lisfem.diagnosis import diagnose

        message = _status_message(out)
        if len(attempts) > 1:
            message += " (tried coarse levels " + ", ".join(
                str(a["coarse"]) + ("" if a["spacing"] else " without equal edges")
                + (" from the guess's volumes" if a["volumes_from_guess"] else "")
                for a in attempts) + ")"
        why = diagnose(scene)
        if why:
            message += "; " + "; ".join(why)
    return _finish(prob, out, history, levels, check_stability, throw, stability_lin,
                   level_solutions=tuple(level_sols), attempts=tuple(attempts), message=message)
