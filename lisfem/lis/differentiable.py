"""The LIS measures as differentiable functions of the state and the pressures (JAX).

:func:`measure_gradients` returns, for the quantities :func:`lisfem.lis.measure_lis` reports
that are functions of the equilibrium (the apparent angle, the triple point, the contacts, the
fitted and the pressure radii, the pressures and their ratio), their exact gradients with
respect to the solution's state (:attr:`Scene.state`: vertex coordinates, and for arc edges
their turning angles) and to the two pressures. :func:`lisfem.solver.sensitivity.sensitivities` chains
them with the derivatives of the equilibrium.

The circle fits are least-squares problems solved iteratively in NumPy
(:func:`lisfem.mesh.curve_geometry.fit_circle`); their derivatives come from the implicit function theorem
without hand-written formulas: at the converged fit ``t*`` (held constant) the fit is written
as one Newton step ``t(P) = t* - H(t*, P)^-1 g(t*, P)`` on the fit's own objective. Its value is
``t*`` (``g = 0`` there, to round-off) and its first derivative is exactly
``-H^-1 dg/dP``, the implicit derivative (the term from differentiating ``H^-1`` multiplies
``g = 0``). The discrete choices of :func:`measure_lis` (the sign of a radius, the orientation
of a tangent) are taken from the NumPy measure and held fixed: they are locally constant.

The paper's predictions (``theta_app_eq13``, ``h_eq4_*``, ...) are closed forms of these
quantities and the angles; they are not differentiated here.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lisfem.runtime.kernels import Kernel, jax, jnp
from lisfem.lis.measure import body_names, measure_lis
from lisfem.lis.measure_jacobian import gradients as closed_form_gradients
from lisfem.model.elements import arc_points
from lisfem.mesh.curve_geometry import (circle_fit_hessian, circle_fit_objective,
                                        circle_through, fit_circle, interface_path, turn_sign)

#: the quantities :func:`measure_gradients` differentiates (names of :class:`LISMeasures`)
QUANTITIES = ("theta_app", "theta_app_edge", "h", "r", "a", "b", "r_wg", "r_ow_fit3",
              "r_og_fit3", "r_ow_lsq", "r_og_lsq", "r_wg_pressure", "r_ow_pressure",
              "r_og_pressure", "dP_wg", "dP_og", "pressure_ratio", "h_over_r_wg")

PER_EDGE = 16     # points per arc edge in the fits (as lisfem.mesh.curve_geometry.path_points)


def _arc_points(p0, p1, phi, t):
    """JAX form of :func:`lisfem.model.elements.arc_points` (same formulas)."""
    d = p1 - p0
    c = jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    u = d / c[:, None]
    nl = jnp.stack([-u[:, 1], u[:, 0]], axis=1)
    half = 0.5 * phi
    s = 2 * t[None, :] - 1
    th = half[:, None] * s
    small = jnp.abs(half) < 1e-8
    sh = jnp.where(small, 1.0, jnp.sin(half))
    along = jnp.where(small[:, None], s, jnp.sin(th) / sh[:, None])
    right = jnp.where(small[:, None], half[:, None] * (1 - s ** 2) / 2,
                      (jnp.cos(th) - jnp.cos(half)[:, None]) / sh[:, None])
    mid = 0.5 * (p0 + p1)
    hc = 0.5 * c[:, None, None]
    return (mid[:, None, :] + hc * along[:, :, None] * u[:, None, :]
            - hc * right[:, :, None] * nl[:, None, :])


class _Path:
    """One interface's points as a JAX function of the state (vertices, or points on arcs)."""

    def __init__(self, scene, path):
        self.path = np.asarray(path)
        self.nv = scene.n_vertices
        self.arc = bool(scene.n_edge_dofs)
        if self.arc:
            index = {}
            for e, (a, b) in enumerate(scene.edges):
                index[(int(a), int(b))] = (e, 1.0)
                index[(int(b), int(a))] = (e, -1.0)
            es = [index[(int(a), int(b))] for a, b in zip(self.path[:-1], self.path[1:])]
            self.edge_rows = np.array([self.nv + e for e, _ in es])
            self.edge_sign = np.array([s for _, s in es])

    def turning(self, S):
        return S[self.edge_rows, 0] * self.edge_sign

    def points(self, S):
        V = S[self.path]
        if not self.arc:
            return V
        t = jnp.linspace(0.0, 1.0, PER_EDGE + 1)[:-1]
        pts = _arc_points(V[:-1], V[1:], self.turning(S), t).reshape(-1, 2)
        return jnp.concatenate([pts, V[-1:]])

    def points_numpy(self, S):
        """:meth:`points` at a NumPy state, in NumPy (:func:`lisfem.model.elements.arc_points`,
        the same formulas; the points :func:`lisfem.mesh.curve_geometry.path_points` gives)."""
        S = np.asarray(S, dtype=float)
        V = S[self.path]
        if not self.arc:
            return V
        t = np.linspace(0.0, 1.0, PER_EDGE + 1)[:-1]
        pts = arc_points(V[:-1], V[1:], S[self.edge_rows, 0] * self.edge_sign, t)
        return np.concatenate([pts.reshape(-1, 2), V[-1:]])


def _fit_circle_diff(P, theta_star, H_inv):
    """``(centre, radius)`` of the least-squares circle of ``P`` with its exact first
    derivative: one Newton step from the converged ``theta_star`` (module docstring), with the
    Hessian's inverse ``H_inv`` at the fit held constant (its derivative multiplies the
    gradient, which is zero there)."""
    g = jax.grad(circle_fit_objective)(theta_star, P, jnp)
    t = theta_star - H_inv @ g
    return t[:2], t[2]


def _circle_through(a, b, c):
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    sa, sb, sc = a @ a, b @ b, c @ c
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    centre = jnp.stack([ux, uy])
    return centre, jnp.sqrt(jnp.sum((a - centre) ** 2))


def _signed_fit3_sign(P, positive_turn):
    c, _ = circle_through(P[0], P[len(P) // 2], P[-1])
    return 1.0 if turn_sign(P, c) == positive_turn else -1.0


class _Spec:
    """The structure of one LIS mesh (index paths, element, model) as a hashable key."""

    def __init__(self, scene, quantities):
        T = scene.landmarks["triple"]
        self.paths = {k: _Path(scene, interface_path(scene, k, T)) for k in ("wg", "ow", "og")}
        arc = bool(scene.n_edge_dofs)
        parts = [tuple(quantities), scene.model, arc, T, scene.landmarks["contact_ow"],
                 scene.landmarks["contact_og"], scene.n_vertices]
        for k in ("wg", "ow", "og"):
            p = self.paths[k]
            parts.append(tuple(p.path.tolist()))
            if arc:
                parts.append(tuple(p.edge_rows.tolist()) + tuple(p.edge_sign.tolist()))
        self.key = tuple(parts)

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return self.key == other.key


@lru_cache(maxsize=32)
def _jacobian(spec: _Spec):
    """The compiled ``(values, d/d state, d/d pressures)`` of the quantities on one mesh."""
    quantities, model, arc, T, C1, C2 = spec.key[:6]
    paths = spec.paths
    alpha = 2.0 if model == "axisymmetric" else 1.0

    def n_points(k):     # points of a path (as _Path.points makes them)
        n = len(paths[k].path)
        return (n - 1) * PER_EDGE + 1 if arc else n

    mid_ow, mid_og = n_points("ow") // 2, n_points("og") // 2

    def q(S, pr, k):
        # k: fits (wg, ow, og: centre x, y, radius), the signs, the tensions, then the inverse
        # Hessians of the three fits
        sign_wg, tan_sign, s_ow3, s_og3, s_owl, s_ogl, g_wg, g_ow, g_og = (k[9 + i]
                                                                           for i in range(9))
        dP_wg, dP_og = pr[0], pr[1]
        wg = paths["wg"].points(S)
        ow = paths["ow"].points(S)
        og = paths["og"].points(S)
        c_wg, R_wg = _fit_circle_diff(wg, k[0:3], k[18:27].reshape(3, 3))
        if arc:    # the tangent of the arc element at T (lisfem.mesh.curve_geometry.start_tangent)
            pw = paths["wg"]
            d = S[pw.path[1]] - S[pw.path[0]]
            a = -0.5 * pw.turning(S)[0]
            tan = jnp.stack([jnp.cos(a) * d[0] - jnp.sin(a) * d[1],
                             jnp.sin(a) * d[0] + jnp.cos(a) * d[1]])
        else:
            rad = wg[0] - c_wg
            tan = tan_sign * jnp.stack([-rad[1], rad[0]])
        theta_app = jnp.pi - jnp.arctan2(tan[1], tan[0])
        d = S[paths["wg"].path[1]] - S[paths["wg"].path[0]]
        r_wg = sign_wg * jnp.abs(R_wg)
        _, R3o = _circle_through(ow[0], ow[mid_ow], ow[-1])
        _, R3g = _circle_through(og[0], og[mid_og], og[-1])
        _, Rlo = _fit_circle_diff(ow, k[3:6], k[27:36].reshape(3, 3))
        _, Rlg = _fit_circle_diff(og, k[6:9], k[36:45].reshape(3, 3))
        out = dict(
            theta_app=theta_app, theta_app_edge=jnp.pi - jnp.arctan2(d[1], d[0]),
            h=S[T, 1], r=S[T, 0], a=S[C1, 0], b=S[C2, 0], r_wg=r_wg,
            r_ow_fit3=s_ow3 * R3o, r_og_fit3=s_og3 * R3g,
            r_ow_lsq=s_owl * jnp.abs(Rlo), r_og_lsq=s_ogl * jnp.abs(Rlg),
            r_wg_pressure=alpha * g_wg / dP_wg, r_ow_pressure=g_ow / (dP_wg - dP_og),
            r_og_pressure=-g_og / dP_og, dP_wg=dP_wg, dP_og=dP_og,
            pressure_ratio=-dP_wg / dP_og, h_over_r_wg=S[T, 1] / r_wg)
        return jnp.stack([out[n] for n in quantities])

    def full(S, pr, k):
        jS, jP, jK = jax.jacrev(q, argnums=(0, 1, 2))(S, pr, k)
        return q(S, pr, k), jS, jP, jK[:, 15:18]     # jK: in the three tensions

    # a Kernel: compiled once per mesh structure and kept on disk (the key is the structure,
    # spec.key: paths, element, model, quantities; the package's sources are in every key)
    return Kernel(full, key=("lis.measure_gradients",) + spec.key)


def measure_gradients(solution, quantities=QUANTITIES, *, with_tensions: bool = False,
                      method: str = "closed"):
    """``(values, d_state, d_pressures)`` of an LIS solution's quantities.

    ``values``: name -> value (as :func:`measure_lis`); ``d_state``: name -> array of the state's
    shape, the gradient with respect to every state entry; ``d_pressures``: name -> {body name:
    derivative}; with ``with_tensions`` a fourth, ``d_tensions``: name -> the gradient ``(3,)``
    in ``(gamma_wg, gamma_ow, gamma_og)``. Raises ``ValueError`` for a name not in
    :data:`QUANTITIES` or an unknown ``method``.

    ``method``: ``"closed"`` (the default), the chain rules written out in NumPy
    (:mod:`lisfem.lis.measure_jacobian`: nothing to compile or load); ``"autodiff"``, the same
    function differentiated by JAX, one compiled kernel per mesh structure (a
    :class:`~lisfem.runtime.kernels.Kernel`, kept on disk), the check of the closed forms
    (they agree to round-off, tests/test_measure_jacobian.py).
    """
    unknown = [q for q in quantities if q not in QUANTITIES]
    if unknown:
        raise ValueError(f"no derivative of {', '.join(unknown)}: the differentiable LIS "
                         f"quantities are {', '.join(QUANTITIES)}")
    if method not in ("closed", "autodiff"):
        raise ValueError(f"measure_gradients: method must be 'closed' or 'autodiff', not "
                         f"{method!r}")
    scene = solution.scene
    ref = measure_lis(solution)       # the NumPy measure: values, signs, orientations
    drop, oil = body_names(scene)
    spec = _Spec(scene, tuple(quantities))
    S0 = np.asarray(scene.state, dtype=float)
    P0 = {k: p.points_numpy(S0) for k, p in spec.paths.items()}
    fits = {}
    for k in ("wg", "ow", "og"):
        c, R = fit_circle(P0[k])
        fits[k] = np.r_[c, R]
    # discrete choices, from the converged shape (locally constant)
    wg0 = P0["wg"]
    sign_wg = 1.0 if turn_sign(wg0, fits["wg"][:2]) > 0 else -1.0
    rad0 = wg0[0] - fits["wg"][:2]
    tan0 = np.array([-rad0[1], rad0[0]])
    tan_sign = 1.0 if tan0 @ (wg0[1] - wg0[0]) >= 0 else -1.0
    s_ow3, s_og3 = _signed_fit3_sign(P0["ow"], -1), _signed_fit3_sign(P0["og"], +1)
    s_owl = 1.0 if turn_sign(P0["ow"], fits["ow"][:2]) == -1 else -1.0
    s_ogl = 1.0 if turn_sign(P0["og"], fits["og"][:2]) == 1 else -1.0
    g_wg, g_ow, g_og = _tensions(scene)
    # np.concatenate, not np.r_[..., *(...)]: a starred expression in a subscript is Python 3.11
    # syntax, and lisfem supports 3.10 (ruff's target-version caught it)
    consts = np.concatenate([
        np.r_[fits["wg"], fits["ow"], fits["og"],
              sign_wg, tan_sign, s_ow3, s_og3, s_owl, s_ogl, g_wg, g_ow, g_og],
        *(np.linalg.inv(circle_fit_hessian(P0[k], fits[k])).ravel() for k in ("wg", "ow", "og"))])
    pr0 = np.array([solution.pressures[drop], solution.pressures[oil]], dtype=float)
    if method == "autodiff":
        vals, jS, jP, jT = (np.asarray(a) for a in _jacobian(spec)(S0, pr0, consts))
    else:
        quantities_, model, arc, T, C1, C2 = spec.key[:6]
        vals, jS, jP, jT = closed_form_gradients(
            spec.paths, S0, pr0, consts, quantities_, model=model, arc=arc, T=T, C1=C1,
            C2=C2, per_edge=PER_EDGE)
    values, d_state, d_press, d_tension = {}, {}, {}, {}
    ref_d = ref.asdict()
    for i, name in enumerate(quantities):
        v = float(vals[i])
        if not np.isclose(v, ref_d[name], rtol=1e-9, atol=1e-12 * max(1.0, abs(v))):
            raise RuntimeError(f"the differentiable {name} ({v!r}) differs from measure_lis's "
                               f"({ref_d[name]!r}): the two measures disagree")
        values[name] = float(ref_d[name])
        d_state[name] = jS[i]
        d_press[name] = {drop: float(jP[i, 0]), oil: float(jP[i, 1])}
        d_tension[name] = jT[i]
    if with_tensions:
        return values, d_state, d_press, d_tension
    return values, d_state, d_press


def _tensions(scene) -> np.ndarray:
    """``(gamma_wg, gamma_ow, gamma_og)`` as :func:`measure_lis` reads them (each interface's
    first edge)."""
    return np.array([float(scene.tensions[scene.interface_edges(k)[0]])
                     for k in ("wg", "ow", "og")])


def measure_derivatives(solution, quantities, scenes, rates=None):
    """:func:`measure_gradients` and the quantities' explicit derivatives in parameters, at the
    fixed state and pressures. The quantities depend on a scene's data only through the three
    tensions (the pressure radii, ``gamma / dP``), so the explicit derivative is their exact
    gradient in the tensions (from the same kernel) times the tensions' rates: from ``rates``
    (parameter -> {coefficient address: d coefficient / dp}, the declared parameters' exact
    ones; ``tension/<interface>``, none: 0) where given, else the difference quotient of
    ``scenes`` (parameter -> ``(scene at p - h, scene at p + h, 2 h)`` on the solution's mesh,
    :class:`lisfem.solver.sensitivity.ParameterDerivatives`). No scene is measured again.
    Returns ``(values, d_state, d_pressures, explicit)``, ``explicit``: name -> {parameter:
    derivative}, for every parameter of ``scenes``."""
    values, d_state, d_press, d_tension = measure_gradients(solution, quantities,
                                                            with_tensions=True)
    dg = {}
    for p in scenes:
        if rates is not None and p in rates:
            r = rates[p]
            dg[p] = np.array([float(np.ravel(r[f"tension/{k}"])[0]) if f"tension/{k}" in r
                              else 0.0 for k in ("wg", "ow", "og")])
        else:
            sm, sp_, dh = scenes[p]
            dg[p] = (_tensions(sp_) - _tensions(sm)) / dh
    explicit = {q: {p: float(d_tension[q] @ g) for p, g in dg.items()} for q in quantities}
    return values, d_state, d_press, explicit


#: the LIS builder's parameters that can be varied one at a time (radians, areas/volumes);
#: the Neumann angles sum to 2 pi, so one of them changes only with another (pass a builder)
BUILDER_PARAMETERS = ("theta_ow_cb", "theta_og_cb", "droplet_volume", "oil_volume")


def parameter_model(scene):
    """The :class:`~lisfem.solver.sensitivity.ParameterModel` of a scene made by
    :func:`lisfem.lis.lis_droplet`: its builder at the scene's model, element and resolution,
    with the Neumann angles fixed and :data:`BUILDER_PARAMETERS` free."""
    from lisfem.lis.droplet import lis_droplet
    from lisfem.solver.sensitivity import ParameterModel, SensitivityError

    md = scene.metadata
    if md.get("source") is not None or not all(k in md for k in BUILDER_PARAMETERS):
        raise SensitivityError(
            "this LIS scene was not made by lisfem.lis_droplet (a datafile's?): its parameters "
            "are not known; pass builder= (for a datafile lisfem.solver.sensitivity.datafile_model)")
    fixed = dict(theta_o=md["theta_o"], theta_w=md["theta_w"], theta_g=md["theta_g"],
                 resolution=md.get("resolution"), element=md.get("element", "linear"))
    model = md["model"]

    def build(values):
        return lis_droplet(model, **fixed, **values)

    return ParameterModel(
        build=build, values={k: float(md[k]) for k in BUILDER_PARAMETERS},
        units=dict(theta_ow_cb="rad", theta_og_cb="rad", droplet_volume="", oil_volume=""),
        note=" (the Neumann angles theta_o, theta_w, theta_g sum to 2 pi and cannot change "
             "alone: pass builder= and params= that keep the sum)")
