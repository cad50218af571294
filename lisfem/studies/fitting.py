"""Fits of a scene's parameters to measurements: Levenberg-Marquardt on exact Jacobians.

``fit(builder, data, free, fixed=...)`` finds the parameters ``free`` (name -> starting value)
for which the equilibrium's quantities best match ``data``, in the least-squares sense
weighted by the measurements' uncertainties:

    chi2(p) = sum_i ((Q_i(p) - value_i) / sigma_i)^2

``data`` maps a quantity name (those of :func:`lisfem.solve_with_error` and
:func:`lisfem.solver.sensitivity.sensitivities`: ``theta_app`` in radians, ``h``, ``r``,
``pressure_<body>``, ``energy``, ...) to ``(value, sigma)``, or a name of your choice to a
:class:`Profile`: measured points on one interface with their uncertainty (each point's
residual is its distance to the computed interface, signed along the interface's normal,
divided by ``sigma``).

The minimiser is ``scipy.optimize.least_squares(method="lm")`` (MINPACK's
Levenberg-Marquardt: a well-kept library rather than our own) on scaled parameters (each
divided by its starting value's size). Every residual evaluation is an equilibrium,
continued from the previous one (Newton on the same mesh from the last state and pressures;
the full coarse-to-fine solve only when that fails); the Jacobian is exact
(:func:`lisfem.solver.sensitivity.sensitivities`: one back-substitution per free parameter at each
accepted point), not finite differences.

Uncertainties: ``covariance = (J^T J)^-1`` with ``J`` the Jacobian of the weighted residuals
at the optimum (the linearised propagation of the stated ``sigma``; not rescaled by the
reduced chi-squared: the sigmas are taken as given), ``errors`` its diagonal's square roots.
A chi2 far above the degrees of freedom says the model cannot explain the data or the sigmas
are too small; :attr:`FitResult.message` says so.

The equilibrium is solved on one mesh throughout (the first solve's, ``resolution`` of the
builder): the fitted values carry that mesh's discretisation error (exact in 2D with arc
elements).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping

import numpy as np

from lisfem.solver.sensitivity import (ParameterModel, SensitivityError, builder_model,
                                       sensitivities, transplant)


class FitError(ValueError):
    """The fit cannot be made (a target out of reach, parameters the data do not determine,
    a failed solve at the start)."""


@dataclass(frozen=True)
class Profile:
    """Measured points ``(k, 2)`` on interface ``interface`` (scene coordinates), each with the
    uncertainty ``sigma`` (a number or one per point) of its distance to the interface."""

    interface: str
    points: np.ndarray
    sigma: object = 1.0

    def sigmas(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.sigma, dtype=float), (len(self.points),))


@dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`.

    params      name -> fitted value (free parameters)
    errors      name -> 1-sigma uncertainty (square roots of the covariance's diagonal)
    covariance  (P, P) array, in the order of ``names``
    names       the free parameters' names
    residuals   the weighted residuals ``(Q - value)/sigma`` at the optimum (scalars in the
                order of ``data``, then each profile's points)
    quantities  name -> the computed value at the optimum (scalar data)
    chi2, dof   chi-squared and its degrees of freedom (data points - free parameters)
    solution    the equilibrium at the optimum (a Solution)
    status      0 converged, 1 not converged, 2 out of reach (``message`` says why)
    nfev, njev  equilibria solved and Jacobians computed
    """

    params: Mapping
    errors: Mapping
    covariance: np.ndarray
    names: tuple
    residuals: np.ndarray
    quantities: Mapping
    chi2: float
    dof: int
    solution: object
    status: int
    message: str
    nfev: int
    njev: int
    fixed: Mapping = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == 0

    def asdict(self) -> dict:
        """A JSON-ready record."""
        return dict(params=dict(self.params), errors=dict(self.errors),
                    covariance=np.asarray(self.covariance).tolist(), names=list(self.names),
                    residuals=np.asarray(self.residuals).tolist(),
                    quantities=dict(self.quantities), chi2=self.chi2, dof=self.dof,
                    status=self.status, message=self.message, nfev=self.nfev,
                    njev=self.njev, fixed=dict(self.fixed))


class _Equilibria:
    """Solves the builder's scene at parameter values, each continued from the last one: Newton
    on the same mesh from the last equilibrium (the scene's declared parameters changed by
    :func:`lisfem.model.parameters.with_parameters`, or the builder's data put on the mesh), the full
    coarse-to-fine solve only when that fails."""

    def __init__(self, model: ParameterModel, names, solve_kw):
        self.model = model
        self.names = tuple(names)
        self.solve_kw = dict(solve_kw)
        self.last = None
        self.declared = False
        self.nfev = 0

    def scene(self, values):
        if self.declared:
            from lisfem.model.parameters import with_parameters
            return with_parameters(self.last.scene, **{n: values[n] for n in self.names})
        return self.model.build(dict(values))

    def solve(self, values):
        from lisfem.solver import minimize, newton
        self.nfev += 1
        if self.last is None:
            sol = minimize(self.model.build(dict(values)), **self.solve_kw)
            if sol.success:
                self.last = sol
                declared = getattr(sol.scene, "parameters", None) or {}
                self.declared = all(n in declared for n in self.names)
            return sol
        fresh = self.scene(values)
        sc = fresh if self.declared else transplant(self.last.scene, fresh)
        sol = newton(sc, pressures=dict(self.last.pressures), **self.solve_kw)
        if not sol.success:      # walk there from the last equilibrium's data
            sol = minimize(sc, start=self.last.scene, refine_levels=False, **self.solve_kw)
        if sol.success:
            self.last = sol
        return sol


def _scalar_values(sol, names):
    from lisfem.model import kinds
    from lisfem.accuracy import _measure_dict
    kind = kinds.kind_of(sol.scene)
    return _measure_dict(sol, kind.measure if kind is not None else None)


def _profile_residuals(sol, prof: Profile, d_states=None):
    """Signed distances of the profile's points to the interface (and their derivatives along
    each ``d_states[p]``, the state's derivative in parameter ``p``)."""
    from lisfem.mesh.curve_geometry import interface_path
    scene = sol.scene
    if scene.n_edge_dofs:
        raise FitError("profile data need straight edges (element='linear')")
    if prof.interface not in scene.interface_names:
        raise FitError(f"profile on interface {prof.interface!r}, which the scene does not have "
                       f"(it has {', '.join(scene.interface_names)})")
    E = scene.edges[scene.interface_edges(prof.interface)]
    V = np.asarray(scene.vertices)
    A, B = V[E[:, 0]], V[E[:, 1]]
    Q = np.asarray(prof.points, dtype=float).reshape(-1, 2)
    AB = B - A
    L2 = np.sum(AB * AB, axis=1)
    t = np.clip(((Q[:, None, :] - A[None]) * AB[None]).sum(-1) / L2[None], 0.0, 1.0)
    foot = A[None] + t[..., None] * AB[None]
    dist = np.linalg.norm(Q[:, None, :] - foot, axis=-1)
    k = np.argmin(dist, axis=1)
    i = np.arange(len(Q))
    tk, ab = t[i, k], AB[k]
    nrm = np.column_stack([-ab[:, 1], ab[:, 0]]) / np.sqrt(L2[k])[:, None]  # left normal
    off = Q - foot[i, k]
    signed = np.sum(off * nrm, axis=1)
    if d_states is None:
        return signed
    out = {}
    for p, dS in d_states.items():
        dfoot = (1 - tk)[:, None] * dS[E[k, 0]] + tk[:, None] * dS[E[k, 1]]
        out[p] = -np.sum(dfoot * nrm, axis=1)
    return signed, out


def _reach_check(model: ParameterModel, data, free, scene):
    """A measured theta_app above the vanishing-ridge angle theta_app^S (by more than 5 sigma)
    when the angles that fix it are not free: no ridge can give it (LIS droplets)."""
    if "theta_app" not in data or not isinstance(data["theta_app"], tuple):
        return
    from lisfem.model import kinds
    md = scene.metadata
    kind = kinds.kind_of(scene)
    needed = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")
    if kind is None or kind.name != "lis_droplet" or not all(k in md for k in needed) or \
            any(k in free for k in needed):
        return
    from lisfem.lis import analytic
    ts = float(np.arccos(analytic.cos_theta_app_vanishing(*(md[k] for k in needed))))
    value, sigma = data["theta_app"]
    if value - 5 * sigma > ts:
        raise FitError(
            f"the measured theta_app = {math.degrees(value):.6g} deg lies above theta_app^S = "
            f"{math.degrees(ts):.6g} deg, the vanishing-ridge angle (Eq. 2) of these angles: "
            f"every ridge lowers the apparent angle below it, so no oil volume can give the "
            f"measurement (free a Cassie-Baxter angle, or check the data)")


def fit(builder, data: Mapping, free: Mapping, fixed: Mapping | None = None, *,
        max_nfev: int = 100, xtol: float = 1e-12, ftol: float = 1e-12,
        **solve_kw) -> FitResult:
    """Fit the parameters ``free`` (name -> starting value) to ``data`` (module docstring).

    ``builder``: a function taking every parameter as a keyword and returning a scene (e.g.
    :func:`lisfem.lis_droplet`; its positional arguments, such as the model, go in ``fixed``
    by name), or a :class:`~lisfem.solver.sensitivity.ParameterModel` (``fixed`` then overrides its
    values). ``fixed``: the other parameters. ``solve_kw`` go to the solver (``tol``...).
    Raises :class:`FitError` for a target out of reach or a fit the data cannot determine.
    """
    from scipy.optimize import least_squares

    if not free:
        raise FitError("nothing to fit: free is empty")
    if not data:
        raise FitError("no data to fit to")
    fixed = dict(fixed or {})
    if isinstance(builder, ParameterModel):
        base = dict(builder.values)
        base.update(fixed)
        base.update({k: float(v) for k, v in free.items()})
        model = replace(builder, values=base)
    else:
        model = builder_model(builder, {**fixed, **{k: float(v) for k, v in free.items()}})
    names = tuple(free)
    overlap = [n for n in names if n in fixed]
    if overlap:
        raise FitError(f"{', '.join(overlap)} cannot be both free and fixed")
    scalars = {k: v for k, v in data.items() if not isinstance(v, Profile)}
    profiles = {k: v for k, v in data.items() if isinstance(v, Profile)}
    for k, v in scalars.items():
        try:
            value, sigma = (float(x) for x in v)
        except (TypeError, ValueError):
            raise FitError(f"data {k!r}: expected (value, sigma), got {v!r}") from None
        if not (math.isfinite(value) and sigma > 0 and math.isfinite(sigma)):
            raise FitError(f"data {k!r}: the value must be finite and sigma positive "
                           f"(got {value!r}, {sigma!r})")
        scalars[k] = (value, sigma)
    for k, prof in profiles.items():
        if not np.all(prof.sigmas() > 0):
            raise FitError(f"profile {k!r}: every sigma must be positive")
    n_data = len(scalars) + sum(len(p.points) for p in profiles.values())
    if n_data < len(names):
        raise FitError(f"{len(names)} free parameters but only {n_data} data: the fit is "
                       f"underdetermined")
    p0 = np.array([float(free[n]) for n in names])
    scale = np.where(p0 != 0, np.abs(p0), 1.0)
    eq = _Equilibria(model, names, solve_kw)

    def values_of(u):
        v = dict(model.values)
        v.update({n: float(x) for n, x in zip(names, u * scale)})
        return v

    neumann = [n for n in names if n in ("theta_o", "theta_w", "theta_g")]
    if neumann and not isinstance(builder, ParameterModel) and \
            getattr(builder, "__name__", "") == "lis_droplet":
        raise FitError(f"{', '.join(neumann)} cannot be fitted alone: the Neumann angles sum to "
                       f"2 pi; pass a builder that changes two of them together")
    first = eq.solve(values_of(p0 / scale))
    if not first.success:
        raise FitError(f"the equilibrium at the starting values does not converge "
                       f"({first.message})")
    _reach_check(model, scalars, names, first.scene)
    quantities_needed = [k for k in scalars]
    sig_s = np.array([scalars[k][1] for k in quantities_needed])
    val_s = np.array([scalars[k][0] for k in quantities_needed])
    cache: dict = {}
    njev = [0]
    bad = dict(count=0, last=None)

    def evaluate(u):
        key = tuple(np.asarray(u, float))
        if key in cache:
            return cache[key]
        vals = values_of(np.asarray(u))
        try:
            sol = eq.solve(vals)
        except FitError:
            raise
        except Exception as exc:   # outside the builder's domain (e.g. a negative volume);
            sol, why = None, str(exc)   # reported if the fit ends there
        else:
            why = sol.message
        if sol is None or not sol.success:
            bad["count"] += 1
            bad["last"] = f"at {vals}: {why}"
            cache[key] = None
            return None
        meas = _scalar_values(sol, quantities_needed)
        missing = [k for k in quantities_needed if k not in meas]
        if missing:
            raise FitError(f"data name {', '.join(missing)}, which the solution does not "
                           f"measure; it measures {', '.join(sorted(meas))}")
        q = np.array([meas[k] for k in quantities_needed])
        res = [(q - val_s) / sig_s]
        try:
            sens = sensitivities(sol, list(names),
                                 builder=None if eq.declared else replace(model, values=vals),
                                 quantities=quantities_needed or ["energy"])
        except SensitivityError as exc:
            raise FitError(f"no Jacobian at {vals}: {exc}") from None
        njev[0] += 1
        J = [np.array([[sens[k][n] * scale[j] for j, n in enumerate(names)]
                       for k in quantities_needed]).reshape(len(quantities_needed), len(names))
             / sig_s[:, None]]
        for prof in profiles.values():
            r, dr = _profile_residuals(sol, prof, sens.state)
            s = prof.sigmas()
            res.append(r / s)
            J.append(np.column_stack([dr[n] * scale[j] for j, n in enumerate(names)])
                     / s[:, None])
        out = (np.concatenate(res), np.vstack(J), sol, dict(zip(quantities_needed, q)))
        cache[key] = out
        return out

    good = [evaluate(p0 / scale)]

    def fun(u):
        r = evaluate(u)
        if r is None:          # outside the domain: a large residual makes LM step back
            base = good[-1][0]
            return 1e3 * (np.abs(base) + 1.0)
        good.append(r)
        return r[0]

    def jac(u):
        r = evaluate(u)
        return (r if r is not None else good[-1])[1]

    opt = least_squares(fun, p0 / scale, jac=jac, method="lm", xtol=xtol, ftol=ftol,
                        gtol=1e-15, max_nfev=max_nfev, x_scale=1.0)
    final = evaluate(opt.x)
    if final is None:
        raise FitError(f"the fit ended where no equilibrium was found ({bad['last']})")
    r, J, sol, q = final
    JtJ = J.T @ J
    try:
        cond = np.linalg.cond(JtJ)
    except np.linalg.LinAlgError:
        cond = math.inf
    if not math.isfinite(cond) or cond > 1e14:
        raise FitError(f"the data do not determine {', '.join(names)} (the Jacobian's normal "
                       f"matrix has condition {cond:.2e}): fix some of them or add data")
    cov_u = np.linalg.inv(JtJ)
    cov = cov_u * np.outer(scale, scale)
    params = {n: float(x) for n, x in zip(names, opt.x * scale)}
    errors = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(names)}
    chi2 = float(r @ r)
    dof = n_data - len(names)
    status, message = (0, "converged") if opt.status > 0 else (1, opt.message)
    if status == 0:
        message = f"converged ({opt.message})"
    if dof > 0 and chi2 > max(10.0 * dof, dof + 10 * math.sqrt(2 * dof)):
        message += (f"; chi2 = {chi2:.4g} for {dof} degrees of freedom: the model does not "
                    f"explain the data within their sigmas")
    elif dof == 0 and chi2 > 1e-6 * n_data:
        status = 2
        message = (f"the data cannot be matched exactly (chi2 = {chi2:.4g} with as many data "
                   f"as free parameters): a target is out of reach")
        md = sol.scene.metadata
        if "theta_app" in scalars and all(k in md for k in (
                "theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")):
            from lisfem.lis import analytic
            ts = float(np.arccos(analytic.cos_theta_app_vanishing(
                md["theta_o"], md["theta_w"], md["theta_g"], md["theta_ow_cb"],
                md["theta_og_cb"])))
            message += (f"; theta_app^S (vanishing ridge, Eq. 2) at the fit is "
                        f"{math.degrees(ts):.6g} deg, the measured theta_app "
                        f"{math.degrees(scalars['theta_app'][0]):.6g} deg")
    return FitResult(params=params, errors=errors, covariance=cov, names=names, residuals=r,
                     quantities=q, chi2=chi2, dof=dof, solution=sol, status=status,
                     message=message, nfev=eq.nfev, njev=njev[0], fixed=fixed)
