"""Fits of a scene's parameters to measurements: Levenberg-Marquardt on exact Jacobians.

``fit(builder, data, free, fixed=...)`` finds the parameters ``free`` (name -> starting value)
for which the equilibrium's quantities best match ``data``, in the least-squares sense
weighted by the measurements' uncertainties:

    chi2(p) = sum_i ((Q_i(p) + c_i - value_i) / s_i)^2

(``Q_i`` the quantity on the fit's mesh, ``c_i`` the forward model's correction and
``s_i^2 = sigma_i^2 + m_i^2`` the datum's variance plus the model's, below; without the model
check ``c_i = m_i = 0``).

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
accepted point), not finite differences. Where LM stops, Gauss-Newton steps (with backtracking)
go on until the linearised model predicts a chi2 decrease of at most :data:`STATIONARY_CHI2`;
an optimum that stays above it (a long, ill-conditioned valley) is ``status`` 1, not converged.

The forward model's own error: the fit first runs on one mesh (the builder's, ``resolution``
of the scene), then checks the model at the optimum with :func:`lisfem.solve_with_error`,
asking every scalar datum ``i`` for an absolute accuracy ``model_accuracy * sigma_i``
(default ``model_accuracy = 0.1``: the model then adds at most 1% to each datum's variance;
the resolution keeps doubling up to ``max_edges``). Its best value ``B_i`` (Richardson-
extrapolated over the levels where they are in the asymptotic range, else the finest level:
``FitResult.model["extrapolated"]`` and ``["finest"]`` list which; the extrapolated value is
used because it is the one whose error estimate is the smaller and was measured against exact
solutions, docs/accuracy.md) and its estimated error ``m_i`` replace the mesh's value: the
residual becomes ``(Q_i(p) + c_i - value_i) / s_i`` with the correction
``c_i = B_i - Q_i(p_fit)`` (held fixed while the fit re-runs on the same mesh; its change with
``p`` is of the order of ``m_i`` times the relative parameter change and is neglected in the
Jacobian) and ``s_i^2 = sigma_i^2 + m_i^2``. This repeats, the correction re-estimated at each
new optimum, until it changes by less than the target or its own estimated error (at most
``max_corrections`` times; then ``status`` is at least 1), and the fit runs once more with the
last correction.
Profiles: each point's model error is the change of its distance between the two finest
levels over 3 (second order: the finest level's Richardson error), and its correction the
finest level's distance minus the fit mesh's; they do not drive the refinement (with profiles
alone the levels end at the fit's mesh: no correction, the model error in the covariance and,
above the target, in ``message``).

Uncertainties: ``covariance = (J^T C^-1 J)^-1`` with ``J`` the Jacobian of the ``Q_i`` at
the optimum (exact derivatives, Richardson-extrapolated over the model check's levels like the
quantities, :func:`lisfem.solver.sensitivity.with_errors`; the fit mesh's when those cannot be had or
without the check, ``FitResult.model["jacobian"]`` says which; profiles always the fit
mesh's) and ``C = diag(sigma_i^2 + m_i^2)`` the
data covariance plus the model-error covariance (both taken as diagonal: the data as
independent, the model errors of different quantities bounded one by one, not correlated),
i.e. the linearised propagation of both, not rescaled by the reduced chi-squared (the sigmas
are taken as given); ``errors`` its diagonal's square roots. ``chi2`` uses the same ``s_i``.
``FitResult.model_errors`` gives each ``m_i`` (in the datum's units) and
``model_error_share`` its share of the total variance, ``m_i^2 / (sigma_i^2 + m_i^2)``. A
model error above its datum's sigma gives ``status`` 3 (the reported errors would then mostly
be the model's own, not the data's; ``message`` names the datum and why the refinement
stopped); one between the target and sigma is reported in ``message`` with status 0 (it is in
the covariance). A chi2 far above the degrees of freedom says the model cannot explain the
data or the sigmas are too small; :attr:`FitResult.message` says so. ``model_accuracy=None``
skips the model check (the fit then carries the mesh's discretisation error unestimated and
``message`` says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from lisfem.solver.sensitivity import (ParameterModel, SensitivityError, builder_model,
                                       sensitivities, transplant)


#: the fit's optimum is stationary when a Gauss-Newton step from it would lower chi2 by at most
#: this (chi2 units: 1 is one sigma; 1e-3 puts the parameters within ~0.03 sigma of the
#: linearised minimum)
STATIONARY_CHI2 = 1e-3


class FitError(ValueError):
    """The fit cannot be made (a target out of reach, parameters the data do not determine,
    a failed solve at the start)."""


@dataclass(frozen=True)
class Profile:
    """Measured points on one interface, each with the uncertainty of its distance to it.

    Parameters
    ----------
    interface : str
        The interface's name.
    points : (k, 2) array of float
        The points, in scene coordinates.
    sigma : float or (k,) array of float, default 1.0
        The uncertainty of each point's distance to the interface (one for all, or one per point).
    frame : ImageFrame, optional
        The points and sigmas are in an image's pixels: the frame maps the scene to them
        (:mod:`lisfem.studies.image_frame`; its ``scale``, ``x0``, ``y0`` are fitted when free);
        each residual is then a distance in pixels. None: the points are in scene coordinates.
    """

    interface: str
    points: np.ndarray
    sigma: object = 1.0
    frame: object = None

    def sigmas(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.sigma, dtype=float), (len(self.points),))


@dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`.

    Parameters
    ----------
    params : mapping
        Name -> fitted value (free parameters).
    errors : mapping
        Name -> 1-sigma uncertainty (square roots of the covariance's diagonal).
    covariance : (P, P) array of float
        In the order of ``names``.
    names : tuple of str
        The free parameters' names.
    residuals : array of float
        The weighted residuals ``(Q + c - value)/s`` at the optimum (scalars in the order of
        ``data``, then each profile's points; module docstring).
    quantities : mapping
        Name -> the computed value at the optimum, model-corrected (``Q + c``).
    chi2 : float
        Chi-squared at the optimum.
    dof : int
        Its degrees of freedom (data points - free parameters).
    solution : Solution
        The equilibrium at the optimum.
    status : int
        0 converged, 1 not converged, 2 out of reach, 3 the forward model's error exceeds a
        datum's sigma.
    message : str
        Says why.
    nfev, njev : int
        Equilibria solved and Jacobians computed.
    fixed : mapping, optional
        The parameters held fixed.
    model_errors : mapping, optional
        Datum -> the forward model's estimated absolute error at the optimum, in the datum's units
        (a list per point for a profile).
    model_error_share : mapping, optional
        Datum -> its share of the total variance, ``m^2 / (sigma^2 + m^2)``.
    model_corrections : mapping, optional
        Datum -> the correction added to the fit mesh's value (best - mesh).
    derived, derived_errors, derived_units : mapping, optional
        With an image frame: the apex quantities (:func:`lisfem.studies.image_frame.
        apex_quantities`: ``bond_apex``, ``apex_radius``, ``capillary_length`` in the scene's
        unit, ``*_px`` in pixels, ``*_<unit>`` with the frame's pixel size, the apex's pixel
        position), their 1-sigma errors propagated from ``covariance``, and their units.
    model : mapping, optional
        How the model was checked: ``targets`` (datum -> absolute accuracy asked),
        ``target_met``, ``reason`` (why the refinement stopped short), ``edges`` (edges per
        interface of the finest level), ``jacobian`` (where the covariance's Jacobian comes
        from), ``extrapolated`` / ``finest`` (the data whose value is Richardson-extrapolated /
        the finest level's), ``corrections`` (model checks made), ``seconds`` (their wall time),
        ``predicted_decrease`` (the chi2 decrease a Gauss-Newton step from the optimum predicts:
        at most :data:`STATIONARY_CHI2` when it is stationary).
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
    model_errors: Mapping = field(default_factory=dict)
    model_error_share: Mapping = field(default_factory=dict)
    model_corrections: Mapping = field(default_factory=dict)
    model: Mapping = field(default_factory=dict)
    derived: Mapping = field(default_factory=dict)
    derived_errors: Mapping = field(default_factory=dict)
    derived_units: Mapping = field(default_factory=dict)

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
                    njev=self.njev, fixed=dict(self.fixed),
                    model_errors=_jsonable(self.model_errors),
                    model_error_share=_jsonable(self.model_error_share),
                    model_corrections=_jsonable(self.model_corrections),
                    model=_jsonable(self.model), derived=dict(self.derived),
                    derived_errors=dict(self.derived_errors),
                    derived_units=dict(self.derived_units))

    def __repr__(self) -> str:
        """A few lines, as SciPy prints ``OptimizeResult`` (docs/outputs.md): status, each free
        parameter with its 1-sigma error, chi-squared, the forward model's check."""
        from lisfem.model import numfmt
        items = [("success", self.success), ("message", f"{self.message} (status {self.status})")]
        items += [(n, numfmt.quantity(n, self.params[n], self.errors.get(n))) for n in self.names]
        for k, v in self.derived.items():
            u = self.derived_units.get(k, "")
            items.append((k, numfmt.with_error(v, self.derived_errors.get(k))
                          + ("" if u in ("", "1") else f" {u}")))
        items.append(("chi2", f"{numfmt.plain(self.chi2, digits=3)} with {self.dof} degrees of "
                              "freedom"))
        items.append(("nfev", f"{self.nfev} equilibria, {self.njev} Jacobians"))
        m = self.model or {}
        if m:
            text = ("accuracy target met" if m.get("target_met", True)
                    else f"accuracy target missed: {m.get('reason')}")
            if m.get("edges"):
                text += f", finest {int(np.max(m['edges']))} edges per interface"
            share = [float(x) for v in self.model_error_share.values() for x in np.ravel(v)]
            if share:
                text += f", largest model-error share {numfmt.plain(max(share), digits=2)}"
            items.append(("model", text))
        n = len(self.names)
        return numfmt.record(f"FitResult: {n} free parameter{'s' if n != 1 else ''}, "
                             f"{len(self.residuals)} data", items)


def _jsonable(x):
    if isinstance(x, Mapping):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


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
        from lisfem.solver.continuation import same_fixed_vertices
        from lisfem.solver.driver import minimize, newton
        self.nfev += 1
        if self.last is None:
            sol = minimize(self.model.build(dict(values)), **self.solve_kw)
            if sol.success:
                self.last = sol
                declared = getattr(sol.scene, "parameters", None) or {}
                self.declared = all(n in declared for n in self.names)
            return sol
        fresh = self.scene(values)
        if not self.declared and not same_fixed_vertices(self.last.scene, fresh):
            # a PARAMETER moved fixed vertices (data): the last shape keeps its own, so it is
            # no start; solve the rebuilt scene as the first point was solved
            sol = minimize(fresh, **self.solve_kw)
            if sol.success:
                self.last = sol
            return sol
        sc = fresh if self.declared else transplant(self.last.scene, fresh)
        sol = newton(sc, pressures=dict(self.last.pressures), **self.solve_kw)
        if not sol.success:      # walk there from the last equilibrium's data
            sol = minimize(sc, start=self.last.scene, refine_levels=False, **self.solve_kw)
        if sol.success:
            self.last = sol
        return sol


def _scalar_values(sol, names):
    from lisfem.model import kinds
    from lisfem.accuracy.noise import measured_values
    kind = kinds.kind_of(sol.scene)
    return measured_values(sol, kind.measure if kind is not None else None)


def _profile_residuals(sol, prof: Profile, d_states=None, frame_values=None):
    """Signed distances of the profile's points to the interface (and their derivatives along
    each ``d_states[p]``, the state's derivative in parameter ``p``). With the profile's image
    frame (its values replaced by ``frame_values``' ``scale``/``x0``/``y0``): distances in
    pixels, and the derivatives include the frame's parameters
    (:mod:`lisfem.studies.image_frame`)."""
    scene = sol.scene
    frame = None
    if prof.frame is not None:
        frame = prof.frame.with_values(frame_values or {})
        q, mirror = frame.to_scene(prof.points, mirror=scene.model == "axisymmetric")
        signed, unit, dist = _scene_distances(sol, replace(prof, points=q, frame=None),
                                              d_states or {}, _unit=True)
        out = None if d_states is None else {p: frame.scale * v for p, v in dist.items()}
        if out is None:
            return frame.scale * signed
        out.update(frame.distance_derivatives(q, mirror, signed, unit))
        return frame.scale * signed, out
    return _scene_distances(sol, prof, d_states)


def _scene_distances(sol, prof, d_states=None, _unit=False):
    """:func:`_profile_residuals` for points in scene coordinates (``_unit``: also the unit
    vector of each distance's gradient in the point, and the derivatives as a dict)."""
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
    # the distance signed by the side of the nearest edge's left normal; its gradient in the
    # point is the unit vector from the foot (the normal itself where the foot is inside the
    # edge; towards the point where the foot is a vertex: a point beyond a corner or an end,
    # where the normal component alone would jump between the two edges of the corner)
    side = np.where(np.sum(off * nrm, axis=1) < 0, -1.0, 1.0)
    length = np.linalg.norm(off, axis=1)
    inside = (tk > 0) & (tk < 1)
    unit = np.where((inside | (length == 0))[:, None], nrm,
                    side[:, None] * off / np.where(length > 0, length, 1.0)[:, None])
    signed = np.sum(off * unit, axis=1)
    nrm = unit
    if d_states is None:
        return signed
    out = {}
    for p, dS in d_states.items():
        dS = np.asarray(dS)
        dfoot = (1 - tk)[:, None] * dS[E[k, 0]] + tk[:, None] * dS[E[k, 1]]
        out[p] = -np.sum(dfoot * nrm, axis=1)
    if _unit:
        return signed, unit, out
    return signed, out


def _kind_check(builder, data, free, scene):
    """The scene's problem kind's reason the fit cannot succeed (its ``check_fit`` hook,
    :mod:`lisfem.model.kinds`: for an LIS droplet a Neumann angle free alone, or a measured
    apparent angle beyond the vanishing-ridge bound), raised as a :class:`FitError`."""
    from lisfem.model import kinds
    kind = kinds.kind_of(scene)
    why = kind.check_fit(scene, data, free, builder) if kind and kind.check_fit else None
    if why:
        raise FitError(why)


def _kind_note(scene, data) -> str:
    """``"; "`` and the scene's problem kind's note on data out of reach (its ``fit_note``
    hook), or ``""``."""
    from lisfem.model import kinds
    kind = kinds.kind_of(scene)
    note = kind.fit_note(scene, data) if kind and kind.fit_note else None
    return f"; {note}" if note else ""


def fit(builder, data: Mapping, free: Mapping, fixed: Mapping | None = None, *,
        max_nfev: int = 100, xtol: float = 1e-12, ftol: float = 1e-12,
        model_accuracy: float | None = 0.1, max_edges: int | None = None,
        max_seconds: float | None = None, max_corrections: int = 4,
        **solve_kw) -> FitResult:
    """Fit the parameters ``free`` to ``data`` (module docstring).

    Parameters
    ----------
    builder : callable or ParameterModel
        A function taking every parameter as a keyword and returning a scene (e.g.
        :func:`lisfem.lis_droplet`; its positional arguments, such as the model, go in ``fixed``
        by name), or a :class:`~lisfem.solver.sensitivity.ParameterModel` (``fixed`` then
        overrides its values).
    data : mapping
        Datum name -> ``(value, sigma)`` of a measured quantity, or a :class:`Profile`.
    free : mapping
        Name -> starting value of each parameter fitted.
    fixed : mapping, optional
        The other parameters.
    max_nfev : int, default 100
        The largest number of equilibria solved.
    xtol, ftol : float, default 1e-12
        The least-squares solver's tolerances on the parameters and on chi-squared.
    model_accuracy : float or None, default 0.1
        The forward model's accuracy target, a fraction of each datum's sigma (None skips the
        model check).
    max_edges : int, optional
        Caps the model check's refinement (default
        :data:`lisfem.accuracy.options.DEFAULT_MAX_EDGES`).
    max_seconds : float, optional
        Caps the model check's wall time.
    max_corrections : int, default 4
        The model checks made.
    **solve_kw
        Go to the solver (``tol``, ...).

    Returns
    -------
    FitResult
        ``status`` 0 converged, 1 not converged, 2 out of reach, 3 the forward model's error
        exceeds a datum's sigma.

    Raises
    ------
    FitError
        A target out of reach or a fit the data cannot determine.
    """
    from scipy.optimize import least_squares

    if not free:
        raise FitError("nothing to fit: free is empty")
    if not data:
        raise FitError("no data to fit to")
    if model_accuracy is not None and not (isinstance(model_accuracy, (int, float))
                                           and math.isfinite(model_accuracy)
                                           and model_accuracy > 0):
        raise FitError(f"model_accuracy must be a positive fraction of the sigmas or None, "
                       f"got {model_accuracy!r}")
    if max_corrections < 1:
        raise FitError(f"max_corrections must be at least 1, got {max_corrections!r}")
    fixed = dict(fixed or {})
    # the image frame's parameters (lisfem.studies.image_frame): free ones join the fit, the
    # builder never sees them
    frames = [v.frame for v in data.values() if isinstance(v, Profile) and v.frame is not None]
    frame_free = _frame_names(builder, free, fixed, frames)
    bfree = {k: float(v) for k, v in free.items() if k not in frame_free}
    if isinstance(builder, ParameterModel):
        base = dict(builder.values)
        base.update(fixed)
        base.update(bfree)
        model = replace(builder, values=base)
    else:
        model = builder_model(builder, {**fixed, **bfree})
    names = tuple(free)
    bnames = tuple(n for n in names if n not in frame_free)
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
        pts = np.asarray(prof.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            bad = np.argwhere(~np.isfinite(pts)) if pts.ndim == 2 else None
            raise FitError(f"profile {k!r}: the points must be a (k, 2) array of finite "
                           f"numbers" + (f" (point {int(bad[0][0])} is {pts[bad[0][0]].tolist()})"
                                         if bad is not None and len(bad) else ""))
    n_data = len(scalars) + sum(len(p.points) for p in profiles.values())
    if n_data < len(names):
        raise FitError(f"{len(names)} free parameters but only {n_data} data: the fit is "
                       f"underdetermined")
    p0 = np.array([float(free[n]) for n in names])
    scale = np.where(p0 != 0, np.abs(p0), 1.0)
    eq = _Equilibria(model, bnames, solve_kw)

    def values_of(u):
        v = dict(model.values)
        v.update({n: float(x) for n, x in zip(names, u * scale)})
        return v

    def builder_values(v):
        return {k: x for k, x in v.items() if k not in frame_free}

    def frame_values(v):
        return {k: v[k] for k in frame_free}

    first = eq.solve(builder_values(values_of(p0 / scale)))
    if not first.success:
        raise FitError(f"the equilibrium at the starting values does not converge "
                       f"({first.message})")
    _kind_check(builder, scalars, bnames, first.scene)
    quantities_needed = [k for k in scalars]
    sig_s = np.array([scalars[k][1] for k in quantities_needed])
    val_s = np.array([scalars[k][0] for k in quantities_needed])
    cache: dict = {}
    njev = [0]
    bad = dict(count=0, last=None)
    # the model's correction and error (module docstring): zero until the first model check
    corr = dict(s=np.zeros(len(quantities_needed)), m=np.zeros(len(quantities_needed)),
                p={k: np.zeros(len(p.points)) for k, p in profiles.items()},
                pm={k: np.zeros(len(p.points)) for k, p in profiles.items()})

    def evaluate(u):
        """The mesh model at ``u``: (q, dq/du, solution, profile distances and derivatives),
        or None outside the domain."""
        key = tuple(np.asarray(u, float))
        if key in cache:
            return cache[key]
        vals = values_of(np.asarray(u))
        try:
            sol = eq.solve(builder_values(vals))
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
        sens = None
        if bnames:
            try:
                sens = sensitivities(sol, list(bnames),
                                     builder=None if eq.declared else
                                     replace(model, values=builder_values(vals)),
                                     quantities=quantities_needed or ["energy"])
            except SensitivityError as exc:
                raise FitError(f"no Jacobian at {vals}: {exc}") from None
        njev[0] += 1
        dq = np.array([[sens[k][n] * scale[j] if n in bnames else 0.0
                        for j, n in enumerate(names)]
                       for k in quantities_needed]).reshape(len(quantities_needed), len(names))
        prof = {}
        for k, pr in profiles.items():
            r, dr = _profile_residuals(sol, pr, sens.state if sens is not None else {},
                                       frame_values=frame_values(vals))
            zero = np.zeros(len(r))
            prof[k] = (r, np.column_stack([dr.get(n, zero) * scale[j]
                                           for j, n in enumerate(names)]))
        out = (q, dq, sol, prof)
        cache[key] = out
        return out

    def weighted(raw):
        """Residuals and Jacobian of ``raw`` with the current correction and total sigmas."""
        q, dq, _, prof = raw
        tot = np.sqrt(sig_s ** 2 + corr["m"] ** 2)
        res, J = [(q + corr["s"] - val_s) / tot], [dq / tot[:, None]]
        for k, pr in profiles.items():
            r, dr = prof[k]
            s = np.sqrt(pr.sigmas() ** 2 + corr["pm"][k] ** 2)
            res.append((r + corr["p"][k]) / s)
            J.append(dr / s[:, None])
        return np.concatenate(res), np.vstack(J)

    good = [evaluate(p0 / scale)]

    def fun(u):
        r = evaluate(u)
        if r is None:          # outside the domain: a large residual makes LM step back
            base = weighted(good[-1])[0]
            return 1e3 * (np.abs(base) + 1.0)
        good.append(r)
        return weighted(r)[0]

    def jac(u):
        r = evaluate(u)
        return weighted(r if r is not None else good[-1])[1]

    def run_lm(x0):
        opt = least_squares(fun, x0, jac=jac, method="lm", xtol=xtol, ftol=ftol,
                            gtol=1e-15, max_nfev=max_nfev, x_scale=1.0)
        final = evaluate(opt.x)
        if final is None:
            raise FitError(f"the fit ended where no equilibrium was found ({bad['last']})")
        return polish(opt, final)

    def polish(opt, final):
        """Gauss-Newton steps from where LM stopped, until the chi2 decrease the linearised
        model predicts is at most :data:`STATIONARY_CHI2` (LM's relative tolerances can stop
        it early in a long, ill-conditioned valley). Its last prediction is ``opt.predicted``."""
        x = np.asarray(opt.x, dtype=float)
        for _ in range(20):
            r, J = weighted(final)
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            predicted = float(r @ r - np.sum((r + J @ step) ** 2))
            opt.predicted = predicted
            if not predicted > STATIONARY_CHI2:
                break
            t, moved = 1.0, False
            for _ in range(8):            # backtracking on chi2
                trial = evaluate(x + t * step)
                if trial is not None:
                    rt = weighted(trial)[0]
                    if rt @ rt < r @ r:
                        x, final, moved = x + t * step, trial, True
                        break
                t *= 0.5
            if not moved:
                break
        opt.x = x
        return opt, final

    opt, final = run_lm(p0 / scale)
    info: dict = {}
    settled = True
    check_seconds = 0.0
    if model_accuracy is not None:
        settled = False
        targets = {k: float(model_accuracy) * s for k, s in zip(quantities_needed, sig_s)}
        for n_check in range(1, max_corrections + 1):
            est = _model_check(model, values_of(opt.x), final, quantities_needed, targets,
                               profiles, max_edges, max_seconds, solve_kw,
                               params=(names, scale, eq.declared, bnames, builder_values,
                                       frame_values))
            # settled: the correction moved by no more than the target or its own error
            change = np.abs(est["s"] - corr["s"])
            small = all(change[i] <= max(targets[k], est["m"][i])
                        for i, k in enumerate(quantities_needed)) and \
                all(np.all(np.abs(est["p"][k] - corr["p"][k]) <=
                           np.maximum(model_accuracy * pr.sigmas(), est["pm"][k]))
                    for k, pr in profiles.items())
            corr.update(s=est["s"], m=est["m"], p=est["p"], pm=est["pm"], dq=est["dq"])
            check_seconds += est["info"]["seconds"]
            info = dict(est["info"], corrections=n_check, seconds=check_seconds)
            opt, final = run_lm(opt.x)      # (a few Newton steps once it has settled)
            info["predicted_decrease"] = float(getattr(opt, "predicted", 0.0))
            if small:     # the fit already used (about) this correction: settled
                settled = True
                break
    q_mesh, dq_mesh, sol, prof_final = final
    if corr.get("dq") is not None:
        # the covariance from the model check's Jacobian (extrapolated over its levels, like the
        # quantities), not the fit mesh's
        r, J = weighted((q_mesh, corr["dq"], sol, prof_final))
    else:
        r, J = weighted(final)
    q = q_mesh + corr["s"]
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
    if getattr(opt, "predicted", 0.0) > STATIONARY_CHI2:
        status = max(status, 1)
        message = (f"not converged: the linearised model still predicts a chi2 decrease of "
                   f"{opt.predicted:.3g} (> {STATIONARY_CHI2:g}) where the minimiser stopped "
                   f"({opt.message}); the parameters are ill-determined along some direction "
                   f"(see the correlations): fix one or add data")
    if dof > 0 and chi2 > max(10.0 * dof, dof + 10 * math.sqrt(2 * dof)):
        message += (f"; chi2 = {chi2:.4g} for {dof} degrees of freedom: the model does not "
                    f"explain the data within their sigmas")
    elif dof == 0 and chi2 > 1e-6 * n_data:
        status = 2
        message = (f"the data cannot be matched exactly (chi2 = {chi2:.4g} with as many data "
                   f"as free parameters): a target is out of reach")
        message += _kind_note(sol.scene, scalars)
    model_errors, share, corrections = {}, {}, {}
    if model_accuracy is None:
        message += ("; the forward model's error was not estimated (model_accuracy=None): the "
                    "errors are the data's alone")
    else:
        for i, k in enumerate(quantities_needed):
            m, sg = float(corr["m"][i]), float(sig_s[i])
            model_errors[k] = m
            share[k] = m * m / (sg * sg + m * m)
            corrections[k] = float(corr["s"][i])
        for k, pr in profiles.items():
            m, sg = corr["pm"][k], pr.sigmas()
            model_errors[k] = [float(x) for x in m]
            share[k] = [float(x) for x in m * m / (sg * sg + m * m)]
            corrections[k] = [float(x) for x in corr["p"][k]]
        over = [k for k in quantities_needed if model_errors[k] > scalars[k][1]] + \
            [k for k, pr in profiles.items() if np.any(corr["pm"][k] > pr.sigmas())]
        above = [k for i, k in enumerate(quantities_needed)
                 if model_errors[k] > model_accuracy * sig_s[i]] + \
            [k for k, pr in profiles.items()
             if np.any(corr["pm"][k] > model_accuracy * pr.sigmas())]
        why = info.get("reason") or "the estimate did not meet it"
        if not info.get("reason") and all(k in profiles for k in over + above):
            why = ("profiles do not drive the refinement: the levels end at the fit's mesh, "
                   "whose resolution sets it")
        if over:
            status = 3
            message = ("the forward model's error exceeds the data's sigma for "
                       + ", ".join(f"{k} ({_fmt(model_errors[k])} > sigma "
                                   f"{_fmt(_sig(data[k]))})" for k in over)
                       + f": the errors would be the model's, not the data's ({why}; "
                       + "; ".join(([] if not any(k in scalars for k in over) else
                                    ["raise max_edges or use element='arc' in 2D"])
                                   + ([] if not any(k in profiles for k in over) else
                                      ["raise the resolution of the fit's mesh for the "
                                       "profiles"]))
                       + f"); the fit itself: {message}")
        elif above:
            message += ("; the model-error target (" + ", ".join(
                f"{k} {_fmt(model_errors[k])} > {model_accuracy:g} sigma" for k in above)
                + f") was missed ({why}); it is in the covariance (share "
                + ", ".join(f"{k} {_fmt(share[k])}" for k in above) + ")")
        if not settled:
            status = max(status, 1)
            message += (f"; the model correction did not settle in {max_corrections} checks "
                        f"(it still moved by more than the target)")
    derived, derived_errors, derived_units = {}, {}, {}
    if frames:
        fvals = values_of(opt.x)
        try:
            derived, derived_errors, derived_units = _apex(
                sol, model, bnames, builder_values(fvals), frames[0].with_values(frame_values(fvals)), cov,
                names, eq.declared)
        except (ValueError, SensitivityError) as exc:
            message += f"; the apex quantities were not computed: {exc}"
    return FitResult(params=params, errors=errors, covariance=cov, names=names, residuals=r,
                     quantities=dict(zip(quantities_needed, (float(x) for x in q))),
                     chi2=chi2, dof=dof, solution=sol, status=status,
                     message=message, nfev=eq.nfev, njev=njev[0], fixed=fixed,
                     model_errors=model_errors, model_error_share=share,
                     model_corrections=corrections, model=info, derived=derived,
                     derived_errors=derived_errors, derived_units=derived_units)


def _apex(sol, model, bnames, bvals, frame, cov, names, declared):
    """The apex quantities at the optimum (:func:`lisfem.studies.image_frame.apex_quantities`),
    the pressure's and the state's derivatives by :func:`sensitivities` (exact)."""
    from lisfem.studies.image_frame import apex_quantities
    sens = None
    if bnames:
        body = sol.scene.bodies[0].name if sol.scene.bodies else ""
        sens = sensitivities(sol, list(bnames),
                             builder=None if declared else replace(model, values=dict(bvals)),
                             quantities=[f"pressure_{body}"])
    return apex_quantities(sol, builder_names=bnames, sensitivities=sens,
                           rebuild=lambda v: model.build(dict(v)), values=bvals, frame=frame,
                           covariance=cov, names=list(names))


def _frame_names(builder, free, fixed, frames) -> tuple:
    """The free parameters that are the image frame's (:data:`~lisfem.studies.image_frame.
    FRAME_PARAMETERS`, with a framed profile); FitError when one is also the builder's, or
    when the profiles' frames differ in what is not fitted."""
    from lisfem.studies.image_frame import FRAME_PARAMETERS, ImageFrame
    if not frames:
        return ()
    for f in frames:
        if not isinstance(f, ImageFrame):
            raise FitError(f"a profile's frame must be an ImageFrame, got {type(f).__name__}")
    if len({(f.y_down, f.pixel_size, f.unit) + tuple(f.values().values()) for f in frames}) > 1:
        raise FitError("the profiles' image frames differ: give every profile of one image "
                       "the same ImageFrame")
    own = set(builder.values) if isinstance(builder, ParameterModel) else _keywords(builder)
    clash = sorted(n for n in FRAME_PARAMETERS if n in own and (n in free or n in fixed))
    if clash:
        raise FitError(f"{', '.join(clash)} is both the builder's parameter and the image "
                       f"frame's: rename the builder's")
    held = [n for n in FRAME_PARAMETERS if n in fixed]
    if held:
        raise FitError(f"{', '.join(held)}: a frame parameter held fixed is set in the "
                       f"ImageFrame, not in fixed")
    return tuple(n for n in free if n in FRAME_PARAMETERS)


def _keywords(builder) -> set:
    """The keyword parameters of a builder function (empty when it has no signature)."""
    import inspect
    try:
        return set(inspect.signature(builder).parameters)
    except (TypeError, ValueError):
        return set()


def _sig(d):
    return d.sigmas().max() if isinstance(d, Profile) else d[1]


def _fmt(x):
    """A number, or a profile's largest value, to 3 digits."""
    return f"{max(x):.3g}" if isinstance(x, list) else f"{x:.3g}"


def _model_check(model, vals, final, names, targets, profiles, max_edges, max_seconds,
                 solve_kw, params) -> dict:
    """The forward model at ``vals`` checked by :func:`lisfem.solve_with_error` with the
    absolute ``targets``: the corrections (best - the fit mesh's value ``final``) and the
    estimated errors of the scalar data and the profiles' distances (module docstring)."""
    import time
    from lisfem.accuracy.loop import solve_with_error
    from lisfem.accuracy.options import DEFAULT_MAX_EDGES
    t0 = time.perf_counter()
    q_mesh, _, sol_mesh, prof_mesh = final
    pnames, scale, declared, bnames, builder_values, frame_values = params
    try:
        est = solve_with_error(model.build(builder_values(vals)),
                               accuracy=dict(targets) or None,
                               max_edges=DEFAULT_MAX_EDGES if max_edges is None else max_edges,
                               max_seconds=max_seconds, **solve_kw)
    except ValueError as exc:
        raise FitError(f"the forward model's error cannot be estimated at the fit: {exc}") \
            from None
    if not est.success:
        raise FitError(f"the forward model's error cannot be estimated at the fit: its "
                       f"coarse-to-fine solve failed ({est.solution.message})")
    s = np.array([est.best(k) - q for k, q in zip(names, q_mesh)])
    m = np.array([est.error(k) for k in names])
    bad = [k for k, e in zip(names, m) if not math.isfinite(e)]
    if bad:
        raise FitError(f"the forward model's error of {', '.join(bad)} cannot be estimated "
                       f"(fewer than two converged levels)")
    p, pm = {}, {}
    lvls = [x for x in est.solution.level_solutions if x.success]
    for k, pr in profiles.items():
        fine = _profile_residuals(lvls[-1], pr, frame_values=frame_values(vals))
        prev = (_profile_residuals(lvls[-2], pr, frame_values=frame_values(vals))
                if len(lvls) >= 2 else None)
        if prev is None:
            raise FitError(f"profile {k!r}: the model error needs two converged levels")
        p[k] = fine - prof_mesh[k][0]
        pm[k] = np.abs(fine - prev) / 3.0
    # the Jacobian of the scalar data on the check's levels, extrapolated like the quantities
    # (lisfem.solver.sensitivity.with_errors); the fit mesh's when the levels cannot give it
    dq, jac_from = None, "fit mesh"
    if names and bnames:
        from lisfem.accuracy.extrapolation import best_levels
        from lisfem.solver.sensitivity import with_errors
        try:
            sens = with_errors(est, list(bnames), estimator=best_levels, quantities=list(names),
                               builder=None if declared else
                               replace(model, values=builder_values(vals)))
            dq = np.array([[sens[k][n] * scale[j] if n in bnames else 0.0
                            for j, n in enumerate(pnames)]
                           for k in names]).reshape(len(names), len(pnames))
            jac_from = "model check (extrapolated where asymptotic)"
        except SensitivityError:
            dq = None
    from lisfem.mesh.resampling import chain_edge_counts
    info = dict(targets=dict(targets), target_met=bool(est.target_met), reason=est.reason,
                jacobian=jac_from,
                edges=int(max(chain_edge_counts(est.solution.scene))),
                extrapolated=[k for k in names if est.asymptotic.get(k)],
                finest=[k for k in names if not est.asymptotic.get(k)],
                seconds=time.perf_counter() - t0)
    return dict(s=s, m=m, p=p, pm=pm, dq=dq, info=info)
