"""The catalogue drops' measures as differentiable functions of the state (JAX): the
sensitivity hooks of the ``sessile_drop``, ``pendant_drop`` and ``free_bubble`` kinds
(:mod:`lisfem.solver.sensitivity`: ``quantities``, ``measure_gradients``, ``parameter_model``).

The formulas are :mod:`lisfem.exact.measure`'s own (its helpers take ``xp``), traced with
``jax.numpy``; the discrete choices (which points a local fit uses) are taken from the NumPy
measure and held fixed (they are locally constant). The least-squares circle of the bubble is
differentiated by the implicit function theorem, as :mod:`lisfem.lis.differentiable` does: one
Newton step ``t* - H^-1 g(t*, P)`` from the converged fit, ``H`` held constant.

Which quantities have derivatives (:func:`quantities`):

- sessile drop: ``apex_height``, ``contact_radius``, ``theta_contact`` (straight or arc edges);
- pendant drop: ``height`` and ``neck_diameter`` (both elements), ``equatorial_diameter`` and
  ``shape_factor`` on straight edges only (on arcs they are read from points along the arcs,
  which are not written in JAX here);
- free bubble: ``radius`` on straight edges only (the same reason);
- liquid bridge: ``neck_radius`` on straight edges only (the same reason).

``enclosed_volume`` and ``surface_area`` have none: the volume is the body's constraint (its derivative is the
target's own), and the area is not written as a JAX function of the state here.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lisfem.exact import measure as M
from lisfem.mesh.curve_geometry import circle_fit_hessian, circle_fit_objective


def quantities(solution) -> tuple:
    """The measured names :func:`measure_gradients` differentiates for this solution's scene
    (module docstring)."""
    scene = solution.scene
    arc = bool(scene.n_edge_dofs)
    kind = M.kind_name(scene)
    if kind == M.SESSILE:
        return ("apex_height", "contact_radius", "theta_contact")
    if kind == M.PENDANT:
        return ("height", "neck_diameter") + (() if arc else ("equatorial_diameter",
                                                                "shape_factor"))
    if kind == M.BUBBLE:
        return () if arc else ("radius",)
    if kind == M.BRIDGE:
        return () if arc else ("neck_radius",)
    return ()


#: every name :func:`quantities` can list (the hook's static list, for documentation)
QUANTITIES = ("apex_height", "contact_radius", "theta_contact", "height", "neck_diameter",
              "equatorial_diameter", "shape_factor", "radius", "neck_radius")


@lru_cache(maxsize=32)
def _compiled(key):
    """The jitted ``(values, d values / d state)`` of one mesh's quantities (``key``: kind,
    quantities, model, arc, the vertex indices and windows the measure uses)."""
    from lisfem.runtime.kernels import jax, jnp
    kind, names, model, arc, nv, idx = key

    def f(S, consts):
        out = {}
        if kind == M.SESSILE:
            apex, contact, p1, p2, edge_row, edge_sign = idx
            out["apex_height"] = S[apex, 1]
            out["contact_radius"] = S[contact, 0]
            if arc:      # the arc's tangent at the contact: the chord turned by -phi/2
                d = S[p1] - S[contact]
                a = -0.5 * S[edge_row, 0] * edge_sign
                t = jnp.stack([jnp.cos(a) * d[0] - jnp.sin(a) * d[1],
                               jnp.sin(a) * d[0] + jnp.cos(a) * d[1]])
            else:
                t = M.end_tangent(S[contact], S[p1], S[p2], jnp)
            out["theta_contact"] = M.angle_through_drop(t, jnp)
        elif kind == M.PENDANT:
            apex, contact, path, k_e, k_s = idx
            out["height"] = S[contact, 1] - S[apex, 1]
            out["neck_diameter"] = 2.0 * S[contact, 0]
            if not arc:
                P = S[np.asarray(path)]
                if k_e is None:
                    r_e = P[-1, 0]
                else:
                    r_e = M.cubic_peak(P[k_e:k_e + 4, 1], P[k_e:k_e + 4, 0], jnp)
                out["equatorial_diameter"] = 2.0 * r_e
                if k_s is not None:
                    y = P[0, 1] + 2.0 * r_e
                    out["shape_factor"] = M.cubic_at(P[k_s:k_s + 4, 1], P[k_s:k_s + 4, 0], y,
                                                     jnp) / r_e
        elif kind == M.BRIDGE:
            path, j = idx
            P = S[np.asarray(path)]
            out["neck_radius"] = (jnp.minimum(P[0, 0], P[-1, 0]) if j is None
                                  else -M.cubic_peak(P[j:j + 4, 1], -P[j:j + 4, 0], jnp))
        else:
            (path,) = idx
            P = S[np.asarray(path)]
            if model == "axisymmetric":
                P = jnp.concatenate([P, P[1:-1] * jnp.array([-1.0, 1.0])])
            theta_star, H_inv = consts[:3], consts[3:].reshape(3, 3)
            g = jax.grad(lambda t: circle_fit_objective(t, P, jnp))(theta_star)
            out["radius"] = (theta_star - H_inv @ g)[2]
        return jnp.stack([out[n] for n in names])

    def full(S, consts):
        return f(S, consts), jax.jacrev(f)(S, consts)

    return jax.jit(full)


def measure_gradients(solution, names=None):
    """``(values, d_state, d_pressures)`` of the solution's measured quantities ``names``
    (default :func:`quantities`): ``values`` as the NumPy measure gives them, ``d_state``
    name -> the gradient with respect to every entry of ``scene.state``, ``d_pressures`` name ->
    ``{}`` (no measure here depends on a pressure). Raises
    :class:`~lisfem.solver.sensitivity.SensitivityError` for a name without a derivative here
    (:func:`quantities`), and RuntimeError if the traced value differs from the NumPy
    measure's."""
    from lisfem.solver.sensitivity import SensitivityError
    scene = solution.scene
    have = quantities(solution)
    names = tuple(have if names is None else names)
    missing = [n for n in names if n not in have]
    if missing:
        raise SensitivityError(f"no derivative of {', '.join(missing)} here; the "
                               f"differentiable measures of this scene are "
                               f"{', '.join(have) or 'none'} (lisfem.exact.differentiable)")
    kind = M.kind_name(scene)
    ref = {M.SESSILE: M.measure_sessile, M.PENDANT: M.measure_pendant,
           M.BUBBLE: M.measure_bubble, M.BRIDGE: M.measure_bridge}[kind](solution).asdict()
    arc = bool(scene.n_edge_dofs)
    S0 = np.asarray(scene.state, dtype=float)
    nv = scene.n_vertices
    if S0.shape[0] != nv + (scene.n_edges if arc else 0):
        raise SensitivityError("the scene's state holds more than its vertices and edge dofs "
                               "(boundary parameters): the measures' derivatives are not "
                               "written for it")
    consts = np.zeros(12)
    if kind == M.SESSILE:
        contact = int(scene.landmarks["contact"])
        path = M.profile_path(scene, contact)
        row, sign = 0, 1.0
        if arc:
            e = next(i for i, (a, b) in enumerate(scene.edges)
                     if {int(a), int(b)} == {int(path[0]), int(path[1])})
            row, sign = nv + e, (1.0 if int(scene.edges[e][0]) == int(path[0]) else -1.0)
        idx = (int(scene.landmarks["apex"]), contact, int(path[1]),
               int(path[2]) if len(path) > 2 else int(path[1]), row, sign)
    elif kind == M.PENDANT:
        P, path = M.pendant_points(scene)
        k_e, k_s = None, None
        if not arc:
            k_e = M.peak_window(P)
            r_e = M.equatorial_radius(P)
            k_s = M.height_window(P, P[0, 1] + 2.0 * r_e)
        idx = (int(scene.landmarks["apex"]), int(scene.landmarks["contact"]),
               tuple(int(v) for v in path), k_e, k_s)
    elif kind == M.BRIDGE:
        path = M.profile_path(scene, int(scene.landmarks["bottom"]))
        idx = (tuple(int(v) for v in path), M.neck_window(S0[path]))
    else:
        from lisfem.mesh.curve_geometry import fit_circle
        from lisfem.mesh.topology import chains
        ch = chains(scene)[0]
        path = [int(v) for v in ch.vertices]
        if ch.closed and path[0] == path[-1]:
            path = path[:-1]
        P = S0[path]
        if scene.model == "axisymmetric":
            P = np.concatenate([P, P[1:-1] * np.array([-1.0, 1.0])])
        c, R = fit_circle(P)
        theta = np.r_[c, R]
        consts = np.r_[theta, np.linalg.inv(circle_fit_hessian(P, theta)).ravel()]
        idx = (tuple(path),)
    key = (kind, names, scene.model, arc, nv, idx)
    vals, jac = (np.asarray(a) for a in _compiled(key)(S0, consts))
    values, d_state = {}, {}
    for i, n in enumerate(names):
        v = float(vals[i])
        if not np.isclose(v, ref[n], rtol=1e-9, atol=1e-12 * max(1.0, abs(v))):
            raise RuntimeError(f"the differentiable {n} ({v!r}) differs from the NumPy "
                               f"measure's ({ref[n]!r}): the two measures disagree")
        values[n] = float(ref[n])
        d_state[n] = jac[i]
    return values, d_state, {n: {} for n in names}


#: the pendant builder's parameters varied one at a time (the ring's radius moves a fixed
#: vertex, which a change of physical data on the solution's mesh cannot)
PENDANT_PARAMETERS = ("bond", "volume")


def parameter_model(scene):
    """The :class:`~lisfem.solver.sensitivity.ParameterModel` of a scene without declared
    parameters: a pendant drop of :func:`lisfem.pendant_drop` (its builder at the scene's
    model, radius, tension, resolution and element, :data:`PENDANT_PARAMETERS` free). The
    sessile drop and the bubble declare theirs (``Scene.parameters``), which the sensitivity
    module uses first."""
    from lisfem.solver.sensitivity import ParameterModel, SensitivityError
    md = scene.metadata
    if M.kind_name(scene) != M.PENDANT or md.get("kind") != M.PENDANT:
        raise SensitivityError("this scene was not made by a catalogue builder that declares "
                               "its parameters: pass builder= and params=")
    from lisfem.exact.catalogue import pendant_drop
    fixed = dict(radius=md["radius"], tension=md["tension"], resolution=md.get("resolution"),
                 element=md.get("element", "linear"))

    def build(values):
        return pendant_drop(md["model"], **fixed, **values)

    return ParameterModel(build=build, values={k: float(md[k]) for k in PENDANT_PARAMETERS},
                          units=dict(bond="", volume=""))
