"""Closed-form gradients of the LIS measures in the state, the pressures and the tensions (NumPy).

The same function as the JAX kernel of :mod:`lisfem.lis.differentiable` (``method="autodiff"``
there, kept as its check), written as chain rules by hand: every quantity is a composition of
a few small closed forms, and each gets its derivative here.

- The interfaces' points: a vertex (linear edges) or a point of a circular arc,
  ``mid + (along/2) d - (right/2) perp(d)`` with ``d = p1 - p0``, ``along = sin(h s)/sin h``,
  ``right = (cos(h s) - cos h)/sin h``, ``h = phi/2``, ``s = 2 t - 1`` (the formulas of
  :func:`lisfem.model.elements.arc_points`, with the same flat-arc branch).
- The least-squares circle fits: at the converged fit ``t*`` the fit is written as one Newton
  step ``t(P) = t* - H^-1 g(t*, P)`` (module docstring of :mod:`lisfem.lis.differentiable`), so
  ``dt/dP_i = H^-1 [[H_cc,i], [u_i^T]]``: the gradient ``g`` depends on ``P_i - c`` only, and
  its derivative in ``P_i`` is minus its derivative in the centre, the point's own term of the
  Hessian.
- The circle through three points: ``|u - p_i|^2 = R^2`` for the three points, differentiated
  implicitly (a 3 x 3 system).
- The tangent angle ``pi - atan2(t_y, t_x)``, the pressure radii ``gamma/dP``, ratios.

Why by hand: the JAX kernel is exact too, but its executable (one fused reverse-mode program
per mesh, 0.45-1.6 MB) costs more to load in a new process than the whole warm call
(docs/benchmarks.md, the cold-start table); these formulas cost nothing to load, and a test
compares them with the autodiff kernel to round-off on the 2D, the arc and the axisymmetric
droplet (tests/test_measure_jacobian.py).

Units and signs: as :func:`lisfem.lis.measure_lis` (angles in radians, lengths in the scene's
units; ``dP`` the pressure of the drop and of the oil).
"""

from __future__ import annotations

import numpy as np

#: the order of the 45 constants of a mesh (as :func:`lisfem.lis.differentiable.measure_gradients`
#: packs them): the three fits (centre x, y, radius of wg, ow, og), six signs, three tensions,
#: then the three fits' inverse Hessians (3 x 3 each, row-major)
N_CONSTS = 45

_PERP_T = np.array([[0.0, 1.0], [-1.0, 0.0]])     # G -> Perp^T G, Perp = [[0, -1], [1, 0]]


def _perp(v):
    """``(-v_y, v_x)`` of the last axis."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


class PathJacobian:
    """One interface's points as a function of the state, with the transpose of its Jacobian.

    ``path``: :class:`lisfem.lis.differentiable._Path` (its vertex path, and for arcs the
    edges' state rows and orientation signs); ``S``: the state ``(n_state, 2)``; ``per_edge``:
    points per arc edge."""

    def __init__(self, path, S, per_edge: int):
        self.path = path
        S = np.asarray(S, dtype=float)
        self.n_state = S.shape[0]
        self.points = path.points_numpy(S)
        if not path.arc:
            return
        V = S[path.path]
        p0, p1 = V[:-1], V[1:]
        phi = S[path.edge_rows, 0] * path.edge_sign
        t = np.linspace(0.0, 1.0, per_edge + 1)[:-1]
        s = 2 * t[None, :] - 1                                     # (1, K)
        half = 0.5 * phi[:, None]                                  # (E, 1)
        small = np.abs(half) < 1e-8
        sh = np.where(small, 1.0, np.sin(half))
        ch = np.cos(half)
        th = half * s
        along = np.where(small, s, np.sin(th) / sh)
        right = np.where(small, half * (1 - s ** 2) / 2, (np.cos(th) - ch) / sh)
        # d along / d half and d right / d half (the flat branch: 0 and (1 - s^2)/2)
        da = np.where(small, 0.0, (s * np.cos(th) * sh - np.sin(th) * ch) / sh ** 2)
        dr = np.where(small, (1 - s ** 2) / 2,
                      (1 - s * np.sin(th) * sh - np.cos(th) * ch) / sh ** 2)
        d = (p1 - p0)[:, None, :]                                  # (E, 1, 2)
        # d point / d phi = (1/2)(d point / d half)
        self._w_phi = 0.25 * (da[..., None] * d - dr[..., None] * _perp(d))   # (E, K, 2)
        self._a0, self._a1 = 0.5 - along / 2, 0.5 + along / 2     # (E, K)
        self._b = right / 2
        self._i0 = np.asarray(path.path[:-1])
        self._i1 = np.asarray(path.path[1:])

    def pullback(self, G):
        """``G`` ``(m, n_points, 2)`` (gradients of m functions in the points) -> their
        gradients in the state, ``(m, n_state, 2)``."""
        G = np.asarray(G, dtype=float)
        m = G.shape[0]
        out = np.zeros((m, self.n_state, 2))
        p = self.path
        if not p.arc:
            np.add.at(out, (slice(None), np.asarray(p.path)), G)
            return out
        E, K = self._a0.shape
        Ge = G[:, :E * K].reshape(m, E, K, 2)
        GpT = Ge @ _PERP_T.T                                      # Perp^T G, row-wise
        to0 = (self._a0[None, ..., None] * Ge + self._b[None, ..., None] * GpT).sum(axis=2)
        to1 = (self._a1[None, ..., None] * Ge - self._b[None, ..., None] * GpT).sum(axis=2)
        np.add.at(out, (slice(None), self._i0), to0)
        np.add.at(out, (slice(None), self._i1), to1)
        np.add.at(out, (slice(None), np.asarray(p.path[-1:])), G[:, E * K:])
        dphi = (Ge * self._w_phi[None]).sum(axis=(2, 3)) * p.edge_sign[None, :]   # (m, E)
        np.add.at(out, (slice(None), np.asarray(p.edge_rows), 0), dphi)
        return out


def fit_with_gradient(P, theta_star, H_inv):
    """``(t, dt/dP)``: the least-squares circle ``t = (cx, cy, R)`` of the points ``P`` as one
    Newton step from the converged ``theta_star`` with the inverse Hessian ``H_inv`` held
    (module docstring), and its derivative ``(3, n, 2)``."""
    diff = P - theta_star[:2]
    dist = np.sqrt(np.sum(diff * diff, axis=1))
    u = diff / dist[:, None]
    res = dist - theta_star[2]
    g = np.r_[-(res[:, None] * u).sum(axis=0), -res.sum()]
    t = theta_star - H_inv @ g
    w = res / dist
    uu = u[:, :, None] * u[:, None, :]
    J = np.empty((len(P), 3, 2))
    J[:, :2, :] = uu + w[:, None, None] * (np.eye(2) - uu)
    J[:, 2, :] = u
    return t, np.einsum("ij,njk->ink", H_inv, J)


def circle3_with_gradient(a, b, c):
    """``(R, dR/da, dR/db, dR/dc)``: the radius of the circle through three points (the formula
    of :func:`lisfem.mesh.curve_geometry.circle_through`) and its gradients, from
    ``|u - p_i|^2 = R^2`` differentiated implicitly."""
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    u = np.array([ux, uy])
    R = float(np.sqrt(np.sum((a - u) ** 2)))
    pts = (a, b, c)
    M = np.array([[2 * (u[0] - p[0]), 2 * (u[1] - p[1]), -2 * R] for p in pts])
    Minv = np.linalg.inv(M)
    return (R,) + tuple(Minv[2, i] * 2 * (u - p) for i, p in enumerate(pts))


def _angle_gradient(v):
    """Gradient of ``pi - atan2(v_y, v_x)`` in ``v``."""
    return -np.array([-v[1], v[0]]) / (v @ v)


def gradients(paths, S, pr, k, quantities, *, model, arc, T, C1, C2, per_edge):
    """``(values, d_state, d_pressures, d_tensions)`` of ``quantities`` (names of
    :data:`lisfem.lis.differentiable.QUANTITIES`): arrays ``(m,)``, ``(m, n_state, 2)``,
    ``(m, 2)`` (drop, oil) and ``(m, 3)`` (gamma wg, ow, og), the same as the autodiff kernel
    of :mod:`lisfem.lis.differentiable` gives for ``(S, pr, k)``.

    ``paths``: interface -> its :class:`~lisfem.lis.differentiable._Path`; ``k``: the
    :data:`N_CONSTS` constants; ``T``, ``C1``, ``C2``: the triple point's and the two contacts'
    vertices; ``model``: ``"string"`` or ``"axisymmetric"``; ``arc``: arc edges."""
    S = np.asarray(S, dtype=float)
    k = np.asarray(k, dtype=float)
    sign_wg, tan_sign, s_ow3, s_og3, s_owl, s_ogl, g_wg, g_ow, g_og = k[9:18]
    dP_wg, dP_og = float(pr[0]), float(pr[1])
    alpha = 2.0 if model == "axisymmetric" else 1.0
    n = S.shape[0]
    jac = {key: PathJacobian(paths[key], S, per_edge) for key in ("wg", "ow", "og")}
    P = {key: j.points for key, j in jac.items()}

    # per quantity: its value, its gradient in each path's points, directly in the state, in
    # the pressures and in the tensions
    m = len(quantities)
    row = {q: i for i, q in enumerate(quantities)}
    vals = np.zeros(m)
    gpts = {key: np.zeros((m, len(P[key]), 2)) for key in P}
    gS = np.zeros((m, n, 2))
    gP = np.zeros((m, 2))
    gT = np.zeros((m, 3))
    want = set(quantities)

    def put(q, value):
        if q in want:
            vals[row[q]] = value
            return row[q]
        return None

    # the wg fit and the apparent angle
    t_wg, dt_wg = fit_with_gradient(P["wg"], k[0:3], k[18:27].reshape(3, 3))
    wpath = paths["wg"].path
    d0 = S[wpath[1]] - S[wpath[0]]
    if arc:
        a = -0.5 * S[paths["wg"].edge_rows[0], 0] * paths["wg"].edge_sign[0]
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        tan = rot @ d0
        i = put("theta_app", np.pi - np.arctan2(tan[1], tan[0]))
        if i is not None:
            gt = _angle_gradient(tan)
            gS[i, wpath[1]] += rot.T @ gt
            gS[i, wpath[0]] -= rot.T @ gt
            # d theta / d a = -1 (a rotation by a turns the tangent by a); a = -phi_0 / 2
            gS[i, paths["wg"].edge_rows[0], 0] += 0.5 * paths["wg"].edge_sign[0]
    else:
        rad = P["wg"][0] - t_wg[:2]
        tan = tan_sign * np.array([-rad[1], rad[0]])
        i = put("theta_app", np.pi - np.arctan2(tan[1], tan[0]))
        if i is not None:
            g_rad = tan_sign * (_PERP_T @ _angle_gradient(tan))   # d tan/d rad = s Perp
            gpts["wg"][i, 0] += g_rad
            gpts["wg"][i] -= np.einsum("j,jnk->nk", g_rad, dt_wg[:2])
    i = put("theta_app_edge", np.pi - np.arctan2(d0[1], d0[0]))
    if i is not None:
        ge = _angle_gradient(d0)
        gS[i, wpath[1]] += ge
        gS[i, wpath[0]] -= ge
    for q, vertex, axis in (("h", T, 1), ("r", T, 0), ("a", C1, 0), ("b", C2, 0)):
        i = put(q, S[vertex, axis])
        if i is not None:
            gS[i, vertex, axis] += 1.0
    R_wg = t_wg[2]
    r_wg = sign_wg * abs(R_wg)
    dr_wg = sign_wg * np.sign(R_wg) * dt_wg[2]                   # (n_wg, 2)
    i = put("r_wg", r_wg)
    if i is not None:
        gpts["wg"][i] += dr_wg
    i = put("h_over_r_wg", S[T, 1] / r_wg)
    if i is not None:
        gS[i, T, 1] += 1.0 / r_wg
        gpts["wg"][i] -= S[T, 1] / r_wg ** 2 * dr_wg

    # the ow and og fits: through three points, and least squares
    for key, s3, sl, lo in (("ow", s_ow3, s_owl, 3), ("og", s_og3, s_ogl, 6)):
        pts = P[key]
        mid = len(pts) // 2
        R3, da, db, dc = circle3_with_gradient(pts[0], pts[mid], pts[-1])
        i = put(f"r_{key}_fit3", s3 * R3)
        if i is not None:
            gpts[key][i, 0] += s3 * da
            gpts[key][i, mid] += s3 * db
            gpts[key][i, -1] += s3 * dc
        hi = 18 + 9 * (lo // 3)
        t_l, dt_l = fit_with_gradient(pts, k[lo:lo + 3], k[hi:hi + 9].reshape(3, 3))
        i = put(f"r_{key}_lsq", sl * abs(t_l[2]))
        if i is not None:
            gpts[key][i] += sl * np.sign(t_l[2]) * dt_l[2]

    # the pressures and the pressure radii (gamma / dP)
    dd = dP_wg - dP_og
    for q, value, d_pr, d_gamma in (
            ("r_wg_pressure", alpha * g_wg / dP_wg, (-alpha * g_wg / dP_wg ** 2, 0.0),
             (alpha / dP_wg, 0.0, 0.0)),
            ("r_ow_pressure", g_ow / dd, (-g_ow / dd ** 2, g_ow / dd ** 2), (0.0, 1 / dd, 0.0)),
            ("r_og_pressure", -g_og / dP_og, (0.0, g_og / dP_og ** 2), (0.0, 0.0, -1 / dP_og)),
            ("dP_wg", dP_wg, (1.0, 0.0), (0.0, 0.0, 0.0)),
            ("dP_og", dP_og, (0.0, 1.0), (0.0, 0.0, 0.0)),
            ("pressure_ratio", -dP_wg / dP_og, (-1 / dP_og, dP_wg / dP_og ** 2),
             (0.0, 0.0, 0.0))):
        i = put(q, value)
        if i is not None:
            gP[i] += d_pr
            gT[i] += d_gamma

    for key, j in jac.items():
        gS += j.pullback(gpts[key])
    return vals, gS, gP, gT
