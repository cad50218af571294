"""Exact sensitivities of a converged surface equilibrium (the surface model's counterpart of
:mod:`lisfem.solver.sensitivity`, which dispatches here for a
:class:`~lisfem.solver.solution.SurfaceSolution`).

At a converged state the KKT conditions of :mod:`lisfem.solver.tangential` hold,
``g - J^T nu - C^T mu = 0``, ``c = 0`` (level sets and active walls), ``V - V0 = 0`` (volumes
and centroid rows). Differentiating in a parameter ``p``,

    [ H   C^T  J^T ] [ dX/dp ]      [ d(grad E)/dp ]
    [ C   0    0   ] [ w_c   ] = -  [ 0            ],     d nu/dp = -w_b,  d mu/dp = -w_c
    [ J   0    0   ] [ w_b   ]      [ -dV0/dp      ]

with ``H`` the EXACT Hessian of the Lagrangian at the state and its least-squares multipliers
(the assembly's JAX Hessians; no tangential shift: the shift ``mu_k T`` of the Newton steps
vanishes with the residual and is no part of the KKT conditions, so the derivatives do not
depend on it), the rigid motions that nothing stops pinned as in the solver
(:meth:`~lisfem.assembly.surface_problem.SurfaceProblem.gauge_pins`: they are symmetries of the
energy, the rows and the parameters' terms, so they change no derivative of the energy, the
pressures or the measures below), factored by the solver's bordered solve
(:class:`lisfem.solver.bordered.BorderedKKT`). ``d(grad E)/dp`` and the explicit ``dE/dp``
come from the surface of the coefficients' derivatives
(:func:`lisfem.model.surface_parameters.derivative_surface`: the energy is linear in every
coefficient, the laws are differentiated by JAX), so they are exact. The energy's derivative
is the envelope theorem's ``dE*/dp = dE/dp + nu . dV0/dp``; the chain rule ``g . dX/dp +
dE/dp`` is computed beside it (``envelope_gap``).

Quantities: ``energy``, ``pressure_<body>`` (a centroid row's force under its name too) and,
for ``sessile_drop("surface")``, ``apex_height`` (the apex vertex's ``z``) and
``contact_radius`` (``sqrt(A_w / pi)``, the wetted polygon's area ``A_w`` quadratic in the
coordinates, so its derivative along ``dX/dp`` is its exact central difference there).
Parameters: those with laws (``Surface.laws``: the builders' ``volume``, ``tension``,
``theta_young`` in radians, ``gravity``, ``density``). Refused with
:class:`~lisfem.solver.sensitivity.SensitivityError`: an unconverged solution, a saddle or a
singular KKT matrix, a wall contact with about zero force or a free vertex touching a wall it
is not held on (one-sided derivatives), vertices sliding on a BOUNDARY (their unknowns are
curve parameters), a parameter the surface does not declare. A SOAPFILM file's PARAMETER
without a law (a level set, an integrand, a VOLCONST, a fixed vertex): the same implicit solve
with the re-read data's whole KKT residual differenced (:func:`interim_sensitivities`), on each
level through :func:`surface_with_errors`'s ``compute``.
"""

from __future__ import annotations

import math

import numpy as np

from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.solver.sensitivity import DERIVATIVE_NOISE, SensitivityError, Sensitivities

__all__ = ["sensitivities", "surface_sensitivities", "interim_sensitivities", "surface_quantity_names", "surface_with_errors",
           "SurfaceKKTPoint"]

#: a wall contact force at most this fraction of the largest gradient entry counts as zero
WEAK_CONTACT = 1e-8


def _active_walls(solution, surface) -> list:
    names = [c.name for c in surface.constraints]
    forces = dict(solution.levels[-1].get("wall_forces", {})) if solution.levels else {}
    return [(int(v), names.index(c)) for (v, c) in forces]


class SurfaceKKTPoint:
    """The KKT system of a converged :class:`~lisfem.solver.solution.SurfaceSolution`: its
    problem (with the active walls), least-squares multipliers, the exact Hessian of the
    Lagrangian, the gauge and the factorisation. Raises :class:`SensitivityError` where
    implicit differentiation does not apply (module docstring)."""

    def __init__(self, solution):
        from lisfem.solver.bordered import BorderedKKT, SingularKKT
        from lisfem.solver.inertia import reduced_negative_count
        from lisfem.solver.tangential import kkt_residual, tension_force_norm

        if not solution.success:
            raise SensitivityError(f"the solution did not converge ({solution.message}): no "
                                   f"derivative of an equilibrium that was not found")
        s = solution.scene
        self.solution, self.surface = solution, s
        slide = s.sliding_vertices
        if len(slide):
            raise SensitivityError(
                f"the surface has {len(slide)} vertices sliding on a BOUNDARY (vertex "
                f"{int(slide[0])} first): their unknowns are boundary parameters, which the "
                f"implicit solve here does not take; no derivative")
        prob = SurfaceProblem(s, active_walls=_active_walls(solution, s))
        self.prob = prob
        self.coords = np.asarray(s.vertices, dtype=float)
        nb = len(prob.body_names)
        lin0 = prob.linearize(self.coords, np.zeros(nb), np.zeros(prob.m))
        scale = None if (nb or prob.m) else tension_force_norm(prob, self.coords)
        self.residual, self.nu_b, self.nu_c = kkt_residual(lin0, scale)
        self.lin = prob.linearize(self.coords, self.nu_b, self.nu_c)
        self._check_walls()
        self.keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(self.coords))
        k = self.keep
        H = self.lin.hess.tocsr()[k][:, k]
        C = self.lin.cons_jac.tocsr()[:, k]
        J = np.atleast_2d(self.lin.volume_jac).reshape(nb, prob.n)[:, k]
        neg = reduced_negative_count(H, J, C)
        if neg:
            raise SensitivityError(f"the solution is a saddle (the reduced Hessian has {neg} "
                                   f"negative eigenvalues): no derivative")
        self.negative = neg
        try:
            self.kkt = BorderedKKT(H, C, J)
        except SingularKKT as exc:
            raise SensitivityError(f"the KKT matrix at the solution is singular ({exc}): the "
                                   f"equilibrium is not isolated (a fold, or a free motion)")

    def _check_walls(self):
        prob = self.prob
        if not prob.n_walls:
            return
        from lisfem.solver.surface_walls import contact_forces
        c, _ = prob.wall_values(self.coords)
        size = float(np.linalg.norm(self.coords.max(axis=0) - self.coords.min(axis=0))) or 1.0
        active = np.array([(int(v), int(w)) in prob.active_walls
                           for v, w in zip(prob.wall_vertex, prob.wall_constraint)], bool)
        loose = ~active & (c <= 1e-9 * size)
        if loose.any():
            i = int(np.flatnonzero(loose)[0])
            raise SensitivityError(
                f"vertex {int(prob.wall_vertex[i])} touches a wall it is not held on "
                f"(distance {c[i]:.2e}): the wall is about to become active and the "
                f"derivative is one-sided")
        mu = contact_forces(prob, self.nu_c)
        big = float(np.max(np.abs(self.lin.grad))) or 1.0
        weak = active & (np.abs(mu) <= WEAK_CONTACT * big)
        if weak.any():
            i = int(np.flatnonzero(weak)[0])
            raise SensitivityError(
                f"vertex {int(prob.wall_vertex[i])} is held on a wall by a force of "
                f"{mu[i]:.2e} (about zero): the contact is about to release and the "
                f"derivative is one-sided")

    def solve(self, d_grad, d_rows, d_cons=None):
        """``(dX (n,), d nu_b, d mu)`` for ``d(grad E)/dp`` (n,) (of the Lagrangian's gradient
        when the rows move too), ``d(rows)/dp`` (volume and centroid rows,
        :attr:`SurfaceProblem.body_names` order; ``V - V0``: ``-dV0/dp``) and ``d(c)/dp`` of
        the level-set rows at the fixed state (default 0)."""
        prob, k = self.prob, self.keep
        dc = np.zeros(prob.m) if d_cons is None else np.asarray(d_cons, float)
        rhs = -np.r_[np.asarray(d_grad, float)[k], dc, np.asarray(d_rows, float)]
        z = self.kkt.solve(rhs)
        dX = np.zeros(prob.n)
        dX[k] = z[: len(k)]
        w_c = z[len(k): len(k) + prob.m]
        w_b = z[len(k) + prob.m:]
        return dX, -w_b, -w_c


def _sessile(surface) -> bool:
    return surface.metadata.get("kind") == "sessile_drop" and "apex" in surface.landmarks


def surface_quantity_names(solution) -> tuple:
    """``energy``, ``pressure_<name>`` of every body and centroid row and, for a sessile drop,
    ``apex_height`` and ``contact_radius``."""
    extra = ("apex_height", "contact_radius") if _sessile(solution.scene) else ()
    return ("energy", *(f"pressure_{b}" for b in solution.pressures), *extra)


def _wetted_area(surface, V, plane: str = "z = 0") -> float:
    """The area enclosed by the edges on ``plane`` at coordinates ``V`` (the shoelace, as
    :func:`lisfem.exact.surface_measure.wetted_area` measures it)."""
    k = [c.name for c in surface.constraints].index(plane)
    e = [i for i, cs in enumerate(surface.edge_constraints) if k in cs]
    t, h = V[surface.edges[e, 0]], V[surface.edges[e, 1]]
    return abs(0.5 * float(np.sum(t[:, 0] * h[:, 1] - h[:, 0] * t[:, 1])))


def _measure_rates(surface, prob, dX, wanted) -> dict:
    """The derivatives of the sessile drop's measures along ``dX`` (module docstring)."""
    wetted_area = (lambda s_: _wetted_area(surface, np.asarray(s_.vertices, dtype=float)))
    out = {}
    V = np.asarray(surface.vertices, dtype=float)
    dV = prob.unpack(dX, np.zeros_like(V))
    if "apex_height" in wanted:
        out["apex_height"] = float(dV[int(surface.landmarks["apex"]), 2])
    if "contact_radius" in wanted:
        A = wetted_area(surface)
        big = float(np.max(np.abs(dV))) or 1.0
        t = 1e-3 * math.sqrt(A) / big     # the area is quadratic: exact for any t (no sign flip)
        Ap, Am = (wetted_area(surface.with_vertices(V + s * t * dV)) for s in (1, -1))
        out["contact_radius"] = (Ap - Am) / (2 * t) / (2 * math.sqrt(math.pi * A))
    return out


def surface_sensitivities(solution, wrt, quantities=None) -> Sensitivities:
    """:func:`lisfem.sensitivities` of a converged surface solution (module docstring).

    Parameters
    ----------
    solution : SurfaceSolution
        A converged equilibrium (any level of ``minimize``).
    wrt : sequence of str
        Parameters the surface declares (``Surface.parameters`` with laws).
    quantities : sequence of str, optional
        Default every one of :func:`surface_quantity_names`.

    Returns
    -------
    Sensitivities
        ``{quantity: {parameter: derivative}}``; ``state[p]`` is ``d(vertices)/dp`` (N, 3).
    """
    from lisfem.model.surface_parameters import derivative_surface

    s = solution.scene
    wrt = list(dict.fromkeys(wrt))
    if not wrt:
        raise SensitivityError("no parameter to differentiate with respect to (wrt is empty)")
    missing = [p for p in wrt if p not in s.parameters]
    if missing:
        raise SensitivityError(f"the surface has no parameter {', '.join(map(repr, missing))}; "
                               f"its parameters are {', '.join(s.parameters) or 'none'}")
    if not s.laws:
        raise SensitivityError("the surface declares no laws (Surface.laws): how its "
                               "coefficients depend on the parameters is unknown")
    names = surface_quantity_names(solution)
    want = list(names if quantities is None else quantities)
    unknown = [q for q in want if q not in names]
    if unknown:
        raise SensitivityError(f"no derivative of {', '.join(unknown)}; the quantities here are "
                               f"{', '.join(names)}")
    pt = SurfaceKKTPoint(solution)

    def rates(p):
        D, target_rates = derivative_surface(s, p)
        pd = SurfaceProblem(D)
        lin_d = pd.linearize(pt.coords, np.zeros(len(pd.body_names)), np.zeros(pd.m))
        press = {b.name: float(b.pressure) for b in D.bodies if b.pressure is not None}
        return lin_d.grad, float(lin_d.energy), target_rates, press

    return _implicit(solution, pt, wrt, want, rates,
                     "exact: implicit differentiation of the surface KKT system, dF/dp from the "
                     "derivative surface (laws differentiated by JAX)",
                     {p: "exact" for p in wrt})


def _implicit(solution, pt, wrt, want, rates, method, methods) -> Sensitivities:
    """The derivatives of ``want`` at the KKT point ``pt``: ``rates(p)`` gives ``d(grad E)/dp``
    (n,), the explicit ``dE/dp``, ``d target/dp`` by row name and ``dP/dp`` of the prescribed
    pressures by body name, or those and a fifth entry ``{"rows", "cons", "lagrangian"}``
    when the rows move with ``p`` (:func:`interim_sensitivities`): then the first entry is the
    Lagrangian's gradient's rate, ``rows`` and ``cons`` the rows' rates at the fixed state and
    ``lagrangian`` ``dL/dp`` (the envelope theorem's ``dE*/dp``)."""
    s, prob = solution.scene, pt.prob
    values = {q: {} for q in want}
    states, gaps = {}, {}
    row_names = prob.body_names
    for p in wrt:
        d_grad, e_d, target_rates, press, *extra = rates(p)
        dV0 = np.array([target_rates.get(n, 0.0) for n in row_names], dtype=float)
        if extra:
            dX, dnu, _ = pt.solve(d_grad, extra[0]["rows"], extra[0]["cons"])
            env = float(extra[0]["lagrangian"])
        else:
            dX, dnu, _ = pt.solve(d_grad, -dV0)
            env = e_d + float(pt.nu_b @ dV0) if len(dV0) else e_d
        states[p] = prob.unpack(dX, np.zeros_like(pt.coords))
        direct = float(pt.lin.grad @ dX) + e_d
        gaps[p] = abs(env - direct) / max(abs(env), abs(direct), 1e-300)
        if "energy" in values:
            values["energy"][p] = env
        d_press = dict(zip(row_names, map(float, dnu)))
        d_press.update(press)
        for name in solution.pressures:
            if f"pressure_{name}" in values:
                values[f"pressure_{name}"][p] = d_press.get(name, 0.0)
        measured = [q for q in want if q in ("apex_height", "contact_radius")]
        if measured:
            for q, v in _measure_rates(s, prob, dX, measured).items():
                values[q][p] = v
    return Sensitivities(values, {p: float(s.parameters.get(p, math.nan)) for p in wrt},
                         states, gaps, solution.min_reduced_eigenvalue, method,
                         methods=methods)


def interim_sensitivities(solution, scenes, quantities=None) -> Sensitivities:
    """The derivatives of a converged surface solution in parameters that have no laws (a
    SOAPFILM file's PARAMETERs in a level set, a CONTENT integrand, a VOLCONST, a fixed
    vertex, ...): ``scenes[p] = (minus, plus, dp)``, the solution's mesh with the physical data
    at ``p -/+ h`` (the file re-read and put on the mesh,
    :func:`lisfem.model.surface_parameters.with_data_of`, its fixed vertices moved by
    :func:`lisfem.mesh.fixed_vertices.with_fixed_vertices_of`), ``dp = 2h``.

    The string model's method (:func:`lisfem.solver.sensitivity.residual_parameter_derivatives`,
    its interim path): the whole KKT residual ``F = (g - J^T nu - C^T mu, c, V - V0)`` and the
    Lagrangian ``L = E - nu (V - V0) - mu c`` are differenced in ``p`` at the FIXED free
    coordinates and multipliers (no re-solve; the data are smooth closed forms of ``p``, so the
    difference's error is their third derivative times ``h^2``, about 1e-10 relative at the
    CLI's ``h = 1e-5 |p|``), then the implicit solve is the exact one
    (:class:`SurfaceKKTPoint`); the energy's derivative is ``dL/dp`` (the envelope theorem: the
    explicit ``dE/dp`` less the multiplier-weighted rates of the rows). Raises
    :class:`SensitivityError` where a scene's rows differ from the solution's."""
    names = surface_quantity_names(solution)
    want = list(names if quantities is None else quantities)
    pt = SurfaceKKTPoint(solution)
    prob = pt.prob
    free = np.asarray(prob.free, bool)

    def at(sc):
        pr = SurfaceProblem(sc, active_walls=prob.active_walls)
        if (pr.n, pr.m, pr.body_names) != (prob.n, prob.m, prob.body_names) \
                or pr.cons_vertices != prob.cons_vertices:
            raise SensitivityError("the re-read data do not give the solution's unknowns and "
                                   "rows (another mesh, constraint or body): no derivative")
        X = np.where(free[:, None], pt.coords, np.asarray(sc.vertices, dtype=float))
        lin = pr.linearize(X, np.zeros(len(pr.body_names)), np.zeros(pr.m))
        nb = len(pt.nu_b)
        jac = np.atleast_2d(lin.volume_jac).reshape(nb, pr.n)
        rows = np.asarray(lin.volumes, float) - np.asarray(pr.targets, float)
        cons = np.asarray(lin.cons, float)
        g_l = lin.grad - (jac.T @ pt.nu_b if nb else 0.0)
        if pr.m:
            g_l = g_l - lin.cons_jac.tocsr().T @ pt.nu_c
        lag = float(lin.energy) - float(pt.nu_b @ rows) - float(pt.nu_c @ cons)
        press = {b.name: float(b.pressure) for b in sc.bodies if b.pressure is not None}
        return g_l, float(lin.energy), rows, cons, lag, press

    def rates(p):
        sm, sp_, dp = scenes[p]
        (gm, em, rm, cm, lm, pm), (gp, ep, rp, cp, lp, pp) = at(sm), at(sp_)
        extra = {"rows": (rp - rm) / dp, "cons": (cp - cm) / dp, "lagrangian": (lp - lm) / dp}
        return ((gp - gm) / dp, (ep - em) / dp, {}, {n: (pp[n] - pm[n]) / dp for n in pp},
                extra)

    return _implicit(solution, pt, list(scenes), want, rates,
                     "interim: central differences of the re-read data (the whole KKT residual "
                     "and the Lagrangian) at the fixed state, the implicit solve exact",
                     {p: "interim (the file re-read at p +/- h)" for p in scenes})


def sensitivities(solution, wrt, *, builder=None, params=None, quantities=None):
    """``lisfem.sensitivities``: the derivatives of a solution's quantities with respect to its
    parameters, for every model: a surface solution here (:func:`surface_sensitivities`; its
    parameters are its laws, so ``builder``/``params`` are refused), any other by
    :func:`lisfem.solver.sensitivity.sensitivities` (the arguments and result described there).

    Parameters
    ----------
    solution : Solution or SurfaceSolution
        A converged equilibrium.
    wrt : sequence of str, or str
        The parameters (a string: comma-separated names).
    builder : callable, optional
        Not for surfaces: how a chain scene depends on its parameters, with ``params``.
    params : mapping, optional
        Not for surfaces: the parameters' values for ``builder``.
    quantities : sequence of str, optional
        Default every one the model and kind have (energy, pressures, measures).

    Returns
    -------
    Sensitivities
        ``{quantity: {parameter: derivative}}``.

    Raises
    ------
    SensitivityError
        No parameter, an unknown one, a degenerate or unconverged equilibrium.
    """
    from lisfem.solver import sensitivity
    if getattr(solution.scene, "model", None) != "surface":
        return sensitivity.sensitivities(solution, wrt, builder=builder, params=params,
                                         quantities=quantities)
    if builder is not None or params is not None:
        raise SensitivityError("a surface's parameters are its laws (Surface.laws); builder= "
                               "and params= are not supported for surfaces")
    if isinstance(wrt, str):
        wrt = [w.strip() for w in wrt.split(",") if w.strip()]
    return surface_sensitivities(solution, wrt, quantities)


def surface_with_errors(estimate, wrt, *, estimator, quantities=None, levels: int = 4,
                        compute=None):
    """The finest level's :class:`Sensitivities` of a surface :class:`~lisfem.accuracy.loop.
    ErrorEstimate` with an error estimate per derivative from the last ``levels`` converged
    levels (``estimator``: :func:`lisfem.accuracy.surface_levels.surface_best_levels`, passed
    in because lisfem.accuracy calls this function; the levels' ``h`` halves from one to the
    next). The finest level must give them (its errors raise); a coarser level that cannot
    is left out. ``compute(solution, quantities)``: the derivatives of one level (default
    :func:`surface_sensitivities` in ``wrt``; a SOAPFILM file's PARAMETERs without laws:
    :func:`interim_sensitivities` with the re-read data put on that level)."""
    if compute is None:
        def compute(x, q):
            return surface_sensitivities(x, wrt, q)
    sol = estimate.solution
    finest = compute(sol, quantities)
    good = [x for x in sol.level_solutions if x.success]
    if good and good[-1].scene.n_vertices == sol.scene.n_vertices:
        good = good[:-1]
    good = good[-(levels - 1):] if levels > 1 else []
    ms, ed = [], []
    for x in good:
        try:
            r = compute(x, list(finest))
        except SensitivityError:
            continue
        ms.append({f"{q}|{p}": r[q][p] for q in r for p in r[q]})
        ed.append(x.scene.n_facets)
    ms.append({f"{q}|{p}": finest[q][p] for q in finest for p in finest[q]})
    ed.append(sol.scene.n_facets)
    errors = {q: {p: math.nan for p in finest[q]} for q in finest}
    if len(ms) >= 2:
        # h halves per 1->4 refinement: the levels' "edges" (1/h) are sqrt(facets)
        best, err, _ = estimator(ms, [math.sqrt(e) for e in ed], noise=DERIVATIVE_NOISE)
        for key, e in err.items():
            q, p = key.split("|")
            finest._values[q][p] = float(best[key])
            errors[q][p] = float(e)
    finest.errors = errors
    return finest

