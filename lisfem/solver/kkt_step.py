"""The KKT step (the descent direction): multipliers, least-norm corrections, and the
Newton step with its Levenberg shift and curvature test.

The step solves the KKT system of the Lagrangian ``L = E - sum nu_b (V_b - V_b^0) - sum mu_k
g_k`` (:class:`lisfem.solver.bordered.BorderedKKT`) and returns new multipliers; ``nu_b`` is the pressure
``P_b = dE*/dV_b`` of body ``b``. If the step is not a descent direction of the l1 merit, has
negative curvature on the constraints' tangent space, or the matrix is singular (a free bubble
can translate), a Levenberg shift is added to the diagonal of the equilibrated Hessian block and
raised until the step is acceptable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from lisfem.solver.bordered import BorderedKKT, SingularKKT
from lisfem.model.scene import Scene

EPS = float(np.finfo(float).eps)


def scales(scene: Scene):
    V = np.asarray(scene.vertices)
    L = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    tmax = float(np.max(np.abs(scene.tensions))) if scene.n_edges else 1.0
    F = tmax * (L if scene.model == "axisymmetric" else 1.0)
    dim = 3 if scene.model == "axisymmetric" else 2
    vols = np.array([abs(b.target) for b in scene.bodies if b.pressure is None])
    vscale = np.where(vols > 0, vols, L ** dim) if len(vols) else vols
    other = scene.global_constraints()[len(scene.bodies):]   # constraint terms: |target| or 1
    if other:
        t = np.array([abs(c.target) for c in other])
        vscale = np.r_[vscale, np.where(t > 0, t, 1.0)]
    return L, F or 1.0, vscale


def projector(lin):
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


def lazy(make):
    """A callable that computes ``make()`` once, on first call."""
    box = []

    def get():
        if not box:
            box.append(make())
        return box[0]

    return get


def initial_multipliers(lin, proj):
    """Least-squares multipliers: minimise |grad E - A^T nu| (level sets, then volumes)."""
    m, nb = lin.cons_jac.shape[0], lin.volume_jac.shape[0]
    if proj is None:
        return np.zeros(nb), np.zeros(m)
    n = lin.grad.shape[0]
    w = proj.solve(np.r_[lin.grad, np.zeros(m + nb)])[n:]
    return w[m:], w[:m]


def min_norm_step(lin, proj, cvec):
    """The least-norm ``d`` with ``A d = -c`` (``cvec``: level sets then volumes).

    ``proj`` is a callable returning the :func:`projector` factorisation (built on first use:
    most iterations near the solution never need it)."""
    n = lin.grad.shape[0]
    P = proj()
    if P is None:
        return np.zeros(n)
    return P.solve(np.r_[np.zeros(n), -cvec])[:n]


@dataclass
class Step:
    """An accepted KKT step: direction ``d``, the new multipliers ``nu`` (level sets, equal
    edges, active walls, volumes), the merit's directional derivative ``dphi`` and penalty
    weights ``rho``; ``lin``, ``cvec``, ``cscale``, ``proj`` as the step saw them (a released
    wall drops a row); ``kkt`` the factorisation; ``shift`` the Levenberg shift it needed."""

    d: np.ndarray
    nu: np.ndarray
    dphi: float
    rho: np.ndarray
    lin: object
    cvec: np.ndarray
    cscale: np.ndarray
    proj: object
    kkt: object
    shift: float


def kkt_step(state, lin, lin_base, C, cvol, *, L, F, vscale, local, mu_floor, max_tries=12):
    """The Newton step from ``lin`` with the Levenberg shift ``state.shift`` raised until the
    step is acceptable, or None (then ``state.kkt`` holds the last factorisation tried).

    An active wall whose new multiplier is below ``-mu_floor`` (its vertex pulls away) is
    released once per step and the step solved again without its row (``lin_base`` is the
    linearisation without wall rows). Updates ``state.shift``, ``state.rho`` and ``state.kkt``.
    """
    n = lin.grad.shape[0]
    walls, nu_c, nu_b = state.walls, state.nu_c, state.nu_b
    m_fix = len(nu_c)
    m_all = m_fix + walls.k
    nu_call = np.r_[nu_c, walls.mu[walls.active]]
    cvec = np.r_[lin.cons, cvol]
    cscale = np.r_[np.full(m_all, L), vscale]
    rhs = np.r_[-lin.grad, -lin.cons, -cvol]
    proj = state.proj
    released = False
    attempt = 0
    while attempt < max_tries:
        attempt += 1
        try:
            state.kkt = BorderedKKT(lin.hess, lin.cons_jac, lin.volume_jac, shift=state.shift)
            z = state.kkt.solve(rhs)
        except SingularKKT:
            state.shift = max(1e-8, 100 * state.shift)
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
            proj = lazy(lambda lin=lin: projector(lin))
            state.rho = None
            attempt -= 1
            continue
        big = np.max(np.abs(d)) > 0.5 * L if n else False
        descent = lin.grad @ d
        rho_try = np.maximum(state.rho if state.rho is not None else 0,
                             1.5 * np.maximum(np.abs(nu_new), np.abs(np.r_[nu_call, nu_b]))
                             + 1e-12 * F)
        dphi = descent - rho_try @ np.abs(cvec)
        ok = np.all(np.isfinite(z)) and not big
        if ok and not local:
            # curvature of the shifted Hessian along the step's tangential part only: the
            # normal part restores the constraints and may see any curvature. The split
            # uses this factorisation (d_n solves the same system with -g replaced by 0, so
            # dt = d - d_n has A dt = 0): one more solve instead of a projector factorisation
            d_n = state.kkt.solve(np.concatenate([np.zeros(n), -cvec]))[:n]
            dt = d - d_n
            curv = dt @ (lin.hess @ dt) + state.shift * np.sum((dt / state.kkt.d[:n]) ** 2)
            ok = dphi < 0 and curv >= -1e-12 * (abs(descent) + 1e-300)
        if ok:
            return Step(d=d, nu=nu_new, dphi=dphi, rho=rho_try, lin=lin, cvec=cvec,
                        cscale=cscale, proj=proj, kkt=state.kkt, shift=state.shift)
        state.shift = max(1e-8, 100 * state.shift)
    return None
