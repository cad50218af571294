"""Exact sensitivities of an equilibrium: implicit differentiation of the KKT conditions.

One concept, the derivatives of an equilibrium with respect to its parameters by implicit
differentiation (over 600 lines: the solve, the derivative records and their error estimates).

At a converged solution the KKT conditions ``F(z, p) = 0`` hold, with ``z = (x, nu)`` the
unknowns and the multipliers (level sets, equal-edge rows, active walls, volumes) and ``p`` the
scene's parameters. Differentiating,

    K dz/dp = -dF/dp,       K = [[H, A^T], [A, 0]]     (the KKT matrix at the solution)

so one factorisation of ``K`` (the solution's :class:`lisfem.solver.kkt_point.KKTPoint`, with the
solver's own bordered solve :class:`lisfem.solver.bordered.BorderedKKT`) and one back-substitution per parameter give ``dx/dp`` and ``d nu/dp``: the pressures'
derivatives directly, and every measured quantity's through its exact gradient in the state
(:mod:`lisfem.lis.differentiable` for LIS droplets). The energy's derivative is the envelope
theorem's ``dE*/dp = dL/dp`` at fixed ``(x, nu)``; the direct chain rule ``grad E . dx/dp +
dE/dp`` is computed beside it as a check (:attr:`Sensitivities.envelope_gap`).

Signs and units: derivatives are per unit of the parameter as the builder takes it (radians
for the LIS builder's angles; a datafile's PARAMETERs in the file's units, degrees for its LIS
angles). The KKT matrix is factored afresh at the converged state (the solver's last
factorisation is the previous iterate's; reusing it would carry the last step's size into
every derivative).

Parameters and ``dF/dp`` (:func:`residual_parameter_derivatives`). A scene that declares its
parameters (``Scene.parameters`` with their ``laws``, :mod:`lisfem.model.parameters`: the builders'
angles and volumes) gets the exact ``dF/dp`` of
:func:`lisfem.solver.parameter_derivatives.kkt_parameter_derivatives` (the laws differentiated by JAX,
the assembly linear in the coefficients). The energy's and the measured quantities' explicit
dependence (a pressure radius through its tension) are differences along the exact
coefficient derivative, exact where they are linear in the coefficients (the energy, every
differentiated LIS quantity); a datafile declares the PARAMETERs that enter only coefficients
(:mod:`lisfem.evolver.laws`). FALLBACK for parameters a scene does not declare (a user's builder; a
datafile PARAMETER in a constraint formula or another shape, listed with where it is used in
``scene.metadata["interim_parameters"]``): ``dF/dp`` is the central difference
in ``p`` of the KKT residual evaluated at the FIXED converged state and multipliers, on the
solution's own mesh with the physical data of the scene the builder makes at ``p +/- h``
(:func:`transplant`): no re-solve; the residual is linear in the data and the data are smooth
closed forms of ``p``, so it agrees with the exact one to ~1e-10 relative (measured in
tests/test_sensitivity.py, which compares the two).

Degenerate equilibria raise :class:`SensitivityError`, never a number: an unconverged
solution, a saddle or a fold (reduced Hessian not positive definite), a wall contact with
(near) zero force (about to release), a free vertex touching a wall it is not held on (about to
become active), a parameter the builder does not have.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from lisfem.model import kinds
from lisfem.model.scene import Scene
from lisfem.solver import kkt_point

# JAX and SciPy are imported on first use (importing this module must stay light): Problem and
# BorderedKKT come from lisfem.assembly.problem and lisfem.solver.bordered inside the functions


class SensitivityError(ValueError):
    """The derivative does not exist or cannot be trusted here.

    Parameters
    ----------
    message : str
        Says why (a :class:`ValueError`).
    """


#: the relative noise floor of a derivative's error estimate: a back-substitution carries the
#: KKT residual's round-off into dz/dp, amplified by the conditioning (measured on the 2D LIS
#: droplet at 256 edges: derivatives scatter by ~1e-9 between the levels at round-off)
DERIVATIVE_NOISE = 1e-8

#: relative step of the interim central difference of the KKT residual in a parameter
PARAMETER_STEP = 1e-5


# --- parameters: a builder and its values ------------------------------------------------------

@dataclass(frozen=True)
class ParameterModel:
    """How a scene depends on named parameters: ``build(values) -> Scene`` and the values the
    solution was made at. ``units``: name -> text, for reports."""

    build: Callable
    values: Mapping
    units: Mapping = None
    note: str = ""
    declared: bool = False      # the scene's own parameters (exact dF/dp)

    @property
    def names(self) -> tuple:
        return tuple(self.values)

    def check(self, wrt):
        missing = [p for p in wrt if p not in self.values]
        if missing:
            raise SensitivityError(
                f"the scene has no parameter {', '.join(map(repr, missing))}; its parameters are "
                f"{', '.join(self.names) or 'none'}{self.note}")


def _hooks(scene):
    """``(kind, module)``: the scene's problem kind and the module it names under
    ``modules["sensitivity"]`` (:class:`lisfem.model.kinds.ProblemKind`; the LIS kind's):
    ``parameter_model(scene) -> ParameterModel``, ``measure_gradients(solution, quantities)``
    (values, gradients in the state and in the pressures) and ``QUANTITIES``; None for either
    that is missing."""
    kind = kinds.kind_of(scene)
    if kind is None:
        return None, None
    if "sensitivity" in getattr(kind, "modules", {}):
        return kind, kind.module("sensitivity")
    return kind, None


def builder_model(builder: Callable, values: Mapping) -> ParameterModel:
    """A :class:`ParameterModel` from a builder called with keywords ``builder(**values)``."""
    return ParameterModel(build=lambda v: builder(**v), values=dict(values))


def scene_model(scene: Scene) -> ParameterModel:
    """The parameters the scene declares (``Scene.parameters``), varied on its own mesh by
    :func:`lisfem.model.parameters.with_parameters` (exact derivatives, no rebuild)."""
    from lisfem.model.parameters import with_parameters

    def build(values):
        return with_parameters(scene, **{k: v for k, v in values.items()
                                         if v != scene.parameters.get(k)})

    return ParameterModel(build=build, values=dict(scene.parameters), declared=True)


def parameter_model(scene: Scene, builder=None, params: Mapping | None = None) -> ParameterModel:
    """The scene's parameters: ``builder`` (a :class:`ParameterModel`, or a callable taking the
    parameters as keywords, with ``params`` their values), else the problem kind's hook."""
    if isinstance(builder, ParameterModel):
        return builder
    if builder is None and getattr(scene, "parameters", None):
        return scene_model(scene)
    if builder is not None:
        if params is None:
            sig = inspect.signature(builder)
            params = {k: scene.metadata[k] for k in sig.parameters if k in scene.metadata
                      and isinstance(scene.metadata[k], (int, float))}
        return builder_model(builder, params)
    _kind, hooks = _hooks(scene)
    if hooks is None:
        raise SensitivityError("the scene does not say how it depends on parameters: pass "
                               "builder= (a function of the parameters returning the scene) "
                               "and params= (their values at this solution)")
    return hooks.parameter_model(scene)


# --- the physical data of one scene on another's mesh -------------------------------------------

def transplant(target: Scene, source: Scene) -> Scene:
    """``target``'s mesh and state with ``source``'s physical data: tensions (per interface,
    or per edge on the same mesh), bodies' targets, densities and prescribed pressures (by
    name), point terms' weights and functions (by name), constraint formulas, gravity, and the
    metadata (the problem kind's parameters). Raises :class:`SensitivityError` where the data
    cannot be mapped."""
    if source.model != target.model:
        raise SensitivityError(f"the builder makes a {source.model} scene, the solution is "
                               f"{target.model}")
    if hasattr(target, "with_physics") and not (source.n_edges == target.n_edges
                                                 and np.array_equal(source.edges, target.edges)):
        try:
            return target.with_physics(source.physics()).with_state(target.state)
        except (ValueError, KeyError) as exc:
            raise SensitivityError(f"the builder's scene cannot be put on the solution's mesh: "
                                   f"{exc}") from None
    if source.n_edges == target.n_edges and np.array_equal(source.edges, target.edges):
        tensions = np.array(source.tensions)
    else:
        tensions = np.array(target.tensions, dtype=float)
        for k, name in enumerate(target.interface_names):
            if name not in source.interface_names:
                raise SensitivityError(f"the builder's scene has no interface {name!r}")
            src = source.tensions[source.interface_edges(name)]
            if len(src) and np.ptp(src) > 1e-14 * np.max(np.abs(src)):
                raise SensitivityError(f"interface {name!r} has several tensions in the "
                                       f"builder's scene: no map to the solution's mesh")
            tensions[target.edge_interface == k] = src[0] if len(src) else 0.0
    sb = {b.name: b for b in source.bodies}
    bodies = []
    for b in target.bodies:
        if b.name not in sb:
            raise SensitivityError(f"the builder's scene has no body {b.name!r}")
        s = sb[b.name]
        bodies.append(replace(b, target=s.target, density=s.density, pressure=s.pressure))
    src_names = [p.name for p in source.point_terms]
    if src_names == [p.name for p in target.point_terms]:
        pairs = list(zip(target.point_terms, source.point_terms))     # in order
    elif len(set(src_names)) == len(src_names):
        sp_ = {p.name: p for p in source.point_terms}
        pairs = [(p, sp_.get(p.name)) for p in target.point_terms]
    else:
        raise SensitivityError("the builder's scene has other point terms (with repeated "
                               "names): no map to the solution's")
    points = []
    for p, s in pairs:
        if s is None or len(s.weights) != len(p.weights):
            raise SensitivityError(f"point term {p.name!r} has no counterpart in the builder's "
                                   f"scene")
        points.append(replace(p, weights=tuple(s.weights), func=s.func))
    if len(source.constraints) != len(target.constraints) or any(
            a.name != b.name or a.side != b.side
            for a, b in zip(source.constraints, target.constraints)):
        raise SensitivityError("the builder's scene declares other constraints")
    meta = dict(target.metadata)
    meta.update({k: v for k, v in source.metadata.items()
                 if k not in ("resolution", "element", "source")})
    out = replace(target, tensions=tensions, bodies=tuple(bodies), point_terms=tuple(points),
                  constraints=tuple(source.constraints), gravity=source.gravity, metadata=meta)
    return out.with_state(target.state)


def with_fixed_vertices_moved(target: Scene, before: Scene, after: Scene) -> Scene:
    """``target`` with each FIXED vertex moved as the builder's scene moves it from ``before``
    to ``after`` (one mesh: the builder at two parameter values): a PARAMETER in a fixed
    vertex's coordinates is data the energy depends on, and ``transplant`` keeps ``target``'s
    state. ``target``'s fixed vertices are matched to ``before``'s by their place (they never
    move in a solve; to 1e-12 of the scene's size). Raises :class:`SensitivityError` where a
    moved fixed vertex has no match, or a fixed vertex on a BOUNDARY moves (not supported)."""
    fb, fa = np.flatnonzero(before.fixed), np.flatnonzero(after.fixed)
    if not len(fb) and not len(fa):
        return target
    if before.n_vertices != after.n_vertices or not np.array_equal(fb, fa):
        raise SensitivityError("the builder's fixed vertices differ between the two parameter "
                               "values: no derivative with the fixed vertices moved")
    P0, P1 = np.asarray(before.vertices, float)[fb], np.asarray(after.vertices, float)[fb]
    pb, pa = (np.zeros(len(fb)) if sc.vertex_parameter is None
              else np.asarray(sc.vertex_parameter)[fb] for sc in (before, after))
    if not np.array_equal(pb, pa):
        raise SensitivityError("a PARAMETER moves a fixed vertex on a BOUNDARY: its derivative "
                               "is not supported")
    if np.array_equal(P0, P1):
        return target
    V = np.array(target.vertices, dtype=float)
    scale = max(float(np.max(np.abs(V))), 1.0)
    for i in np.flatnonzero(target.fixed):
        d = np.max(np.abs(P0 - V[i]), axis=1)
        j = int(np.argmin(d))
        if d[j] > 1e-12 * scale:
            raise SensitivityError(f"fixed vertex {i} of the solution's mesh is not a fixed "
                                   f"vertex of the rebuilt scene: it cannot be moved with it")
        V[i] = P1[j]
    S = np.array(target.state, dtype=float)
    S[:target.n_vertices] = V
    return target.with_state(S)


def _data_gap(a: Scene, b: Scene) -> float:
    """The largest relative difference between two scenes' physical data (same mesh)."""
    gaps = [0.0]

    def rel(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        if not x.size:
            return 0.0
        return float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), np.max(np.abs(y)), 1e-300))

    gaps.append(rel(a.tensions, b.tensions))
    gaps += [rel([p.target, p.density, p.pressure or 0.0], [q.target, q.density, q.pressure or 0.0])
             for p, q in zip(a.bodies, b.bodies)]
    gaps += [rel(p.weights, q.weights) for p, q in zip(a.point_terms, b.point_terms)]
    gaps.append(rel([a.gravity], [b.gravity]))
    return max(gaps)


# --- the KKT system at a converged solution -----------------------------------------------------

class KKTPoint(kkt_point.KKTPoint):
    """The KKT point of a converged solution (:class:`lisfem.solver.kkt_point.KKTPoint`: its
    problem, state, least-squares multipliers, the walls holding its contacts, the factorised
    KKT matrix), refused with :class:`SensitivityError` where implicit differentiation does
    not apply (module docstring)."""

    def __init__(self, solution, *, spacing: bool | None = None):
        from lisfem.solver.bordered import SingularKKT

        if not solution.success:
            raise SensitivityError(f"the solution did not converge ({solution.message}): no "
                                   f"derivative of an equilibrium that was not found")
        prob, eq, walls, (self.L, self.F) = kkt_point.solution_constraints(solution, spacing)
        super().__init__(prob, solution.scene.state, equal_edges=eq, walls=walls)
        self.solution = solution
        self._check_walls()
        self._check_minimum()
        try:
            self.kkt
        except SingularKKT as exc:
            raise SensitivityError(f"the KKT matrix at the solution is singular ({exc}): the "
                                   f"equilibrium is not isolated (a fold, or a free motion)")

    def _check_walls(self):
        prob, walls = self.prob, self.walls
        if not prob.n_walls:
            return
        vals = prob.wall_values(self.state, derivatives=False)[0]
        loose = walls.movable & ~walls.active & (vals <= 1e-9 * self.L)
        if loose.any():
            v = int(prob.wall_vertex[np.flatnonzero(loose)[0]])
            raise SensitivityError(
                f"vertex {v} touches a wall it is not held on (distance "
                f"{vals[loose][0]:.2e}): the wall is about to become active and the derivative "
                f"is one-sided")
        weak = np.abs(self.mu) <= 1e-8 * self.F
        if weak.any():
            v = int(prob.wall_vertex[np.flatnonzero(walls.active)[np.flatnonzero(weak)[0]]])
            raise SensitivityError(
                f"vertex {v} is held on a wall by a force of {self.mu[weak][0]:.2e} (about "
                f"zero): the contact is about to release and the derivative is one-sided")

    def _check_minimum(self):
        lin = self.lin
        eig = self.min_eigenvalue
        hscale = float(abs(lin.hess.tocsr()).max()) if lin.hess.nnz else 1.0
        if eig is None:
            raise SensitivityError("the reduced Hessian at the solution could not be computed "
                                   "(dependent constraints): no derivative")
        if eig <= 1e-9 * hscale:
            what = "a saddle" if eig < -1e-9 * hscale else "a fold (a zero eigenvalue)"
            raise SensitivityError(
                f"the equilibrium is {what}: the smallest reduced-Hessian eigenvalue is "
                f"{eig:.3e}; implicit differentiation needs a strict minimum")


# --- dF/dp --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterDerivatives:
    """Partial derivatives at a FIXED state and multipliers, one column per parameter.

    residual    (rows, P) dF/dp of the KKT residual (:meth:`KKTPoint.residual`'s order)
    lagrangian  (P,) dL/dp (the energy's total derivative, by the envelope theorem)
    energy      (P,) dE/dp at fixed coordinates
    scenes      parameter -> (scene at p - h, scene at p + h, 2 h) on the solution's mesh (for
                the explicit parameter dependence of measured quantities), or None; each pair
                is built when first asked for (:class:`_LazyScenes`)
    method      how they were computed
    rates       parameter -> {coefficient address: exact d coefficient / dp} (declared
                parameters), or None
    """

    residual: np.ndarray
    lagrangian: np.ndarray
    energy: np.ndarray
    scenes: Mapping | None
    method: str
    methods: Mapping = None     # parameter -> "exact" or "interim: <why>"
    rates: Mapping = None


class _LazyScenes(Mapping):
    """parameter -> ``(scene at p - h, scene at p + h, 2 h)``, each built by its function on
    first access and kept: building a scene (validation, terms) costs about a millisecond, and
    most callers need none of them (only prescribed pressures and kinds without their own
    explicit derivatives read them)."""

    def __init__(self, makers: Mapping):
        self._makers = dict(makers)
        self._made = {}

    def __getitem__(self, p):
        if p not in self._made:
            self._made[p] = self._makers[p]()
        return self._made[p]

    def __iter__(self):
        return iter(self._makers)

    def __len__(self):
        return len(self._makers)


def residual_parameter_derivatives(scene_or_builder, solution, wrt, *, point=None,
                                   step: float = PARAMETER_STEP,
                                   method: str = "auto") -> ParameterDerivatives:
    """``dF/dp`` of the KKT residual at the solution's fixed state and multipliers.

    ``scene_or_builder``: a :class:`ParameterModel` (or anything :func:`parameter_model`
    takes as ``builder``; None: the scene's declared parameters, else its problem kind's).
    ``method``: ``"exact"`` (the scene's declared parameters,
    :func:`lisfem.solver.parameter_derivatives.kkt_parameter_derivatives`), ``"interim"`` (central
    differences with the scene rebuilt at ``p +/- h`` by its builder, ``h = step * max(|p|,
    1e-12)``, its data put on the solution's mesh at the converged state; no re-solve), or
    ``"auto"``: exact where the parameters are declared; with a model flagged ``declared``
    (a datafile's, :func:`lisfem.cli.fit.datafile_model`) exact for the scene's declared
    parameters and interim for the others, column by column (``methods`` says which).
    """
    if method not in ("auto", "exact", "interim"):
        raise ValueError(f"method must be 'auto', 'exact' or 'interim', got {method!r}")
    declared = getattr(solution.scene, "parameters", None) or {}
    wrt = list(wrt)
    if method == "exact" or (method == "auto" and (
            scene_or_builder is None or getattr(scene_or_builder, "declared", False))
            and declared and all(p in declared for p in wrt)):
        missing = [p for p in wrt if p not in declared]
        if missing:
            interim = solution.scene.metadata.get("interim_parameters") or {}
            why = "; ".join(f"{p} is used in {interim[p]}" for p in missing if p in interim)
            raise SensitivityError(
                f"no exact derivative in {', '.join(map(repr, missing))}: the scene's exact "
                f"parameters are {', '.join(declared) or 'none'}" + (f" ({why})" if why else ""))
        pt = point if point is not None else KKTPoint(solution)
        out = _exact_derivatives(solution, wrt, pt)
        return replace(out, methods={p: "exact" for p in wrt})
    if (method == "auto" and getattr(scene_or_builder, "declared", False) and declared
            and any(p in declared for p in wrt)):
        # some exact (declared laws), the others by the interim difference: column by column
        pt = point if point is not None else KKTPoint(solution)
        ex = [p for p in wrt if p in declared]
        rest = [p for p in wrt if p not in declared]
        a = residual_parameter_derivatives(None, solution, ex, point=pt, method="exact")
        b = residual_parameter_derivatives(scene_or_builder, solution, rest, point=pt,
                                           step=step, method="interim")
        cols = {p: ("a", j) for j, p in enumerate(ex)}
        cols.update({p: ("b", j) for j, p in enumerate(rest)})
        src = {"a": a, "b": b}

        def pick(attr):
            return [getattr(src[w], attr)[..., j] if attr == "residual"
                    else getattr(src[w], attr)[j] for w, j in (cols[p] for p in wrt)]
        return ParameterDerivatives(
            residual=np.column_stack(pick("residual")), lagrangian=np.array(pick("lagrangian")),
            energy=np.array(pick("energy")),
            scenes=_LazyScenes({p: (lambda m=m, p=p: m[p]) for m in (a.scenes, b.scenes)
                                for p in m}),
            method=f"exact for {', '.join(ex)}; {b.method} for {', '.join(rest)}",
            methods={**a.methods, **b.methods}, rates=a.rates)
    from lisfem.assembly.problem import Problem
    why = solution.scene.metadata.get("interim_parameters") or {}
    model = (scene_or_builder if isinstance(scene_or_builder, ParameterModel)
             else parameter_model(solution.scene, scene_or_builder))
    wrt = list(wrt)
    model.check(wrt)
    pt = point if point is not None else KKTPoint(solution)
    base = model.values
    built = model.build(dict(base))
    here = transplant(solution.scene, built)
    gap = _data_gap(here, solution.scene)
    if gap > 1e-10:
        raise SensitivityError(
            f"the builder at the solution's parameters does not give the solution's scene (its "
            f"data differ by {gap:.2e} relative): wrong parameter values?")
    cols_F, cols_L, cols_E, scenes = [], [], [], {}
    for p in wrt:
        h = step * max(abs(float(base[p])), 1e-12)
        out = []
        for s in (-1, 1):
            vals = dict(base)
            vals[p] = float(base[p]) + s * h
            try:
                moved = model.build(vals)
                sc = with_fixed_vertices_moved(transplant(solution.scene, moved), built, moved)
            except SensitivityError:
                raise
            except Exception as exc:
                raise SensitivityError(f"the builder fails at {p} = {vals[p]!r} ({exc}): no "
                                       f"derivative at this boundary of its range") from None
            moved_state = (sc.state if not np.array_equal(sc.state, solution.scene.state)
                           else None)     # a PARAMETER in a fixed vertex's coordinates
            out.append((sc, pt.residual(Problem(sc), state=moved_state)))
        (sm, (Fm, Lm, Em)), (sp_, (Fp, Lp, Ep)) = out
        cols_F.append((Fp - Fm) / (2 * h))
        cols_L.append((Lp - Lm) / (2 * h))
        cols_E.append((Ep - Em) / (2 * h))
        scenes[p] = (sm, sp_, 2 * h)
    return ParameterDerivatives(
        residual=np.column_stack(cols_F) if cols_F else np.zeros((0, 0)),
        lagrangian=np.array(cols_L), energy=np.array(cols_E), scenes=scenes,
        method=f"interim: central difference (h = {step:g} |p|) of the KKT residual at the "
               f"fixed converged state, the scene rebuilt by its builder",
        methods={p: "interim" + (f" (used in {why[p]})" if p in why else "") for p in wrt})


def _exact_derivatives(solution, wrt, pt) -> ParameterDerivatives:
    """The exact ``dF/dp`` of a scene with declared parameters, in :class:`KKTPoint`'s order;
    the energy's explicit derivative from the same assembly with the coefficients' derivatives
    in place of the coefficients (the energy is linear in them;
    :func:`lisfem.solver.parameter_derivatives.coefficient_derivative`)."""
    from lisfem.solver.parameter_derivatives import kkt_parameter_derivatives
    from lisfem.model.parameters import apply_coefficients, coefficient_jacobian, coefficients

    scene, prob = solution.scene, pt.prob
    jac = coefficient_jacobian(scene, wrt)
    pd = kkt_parameter_derivatives(scene, wrt, pressures=dict(zip(prob.body_names, pt.nu_b)),
                                   problem=prob, jacobian=jac)
    if tuple(pd.constraint_names) != tuple(prob.body_names):
        raise RuntimeError("kkt_parameter_derivatives orders the constraints differently")
    n, mc, k = pt.n, len(pt.nu_c), len(wrt)
    F = np.zeros((n + mc + len(pt.nu_b), k))
    F[:n] = pd.d_gradient
    F[n:n + prob.m] = pd.d_levelsets
    F[n + mc:] = pd.d_constraints
    c0 = {a: np.asarray(v, dtype=float) for a, v in coefficients(scene).items()}
    size = max((float(np.max(np.abs(v))) for v in c0.values() if v.size), default=1.0) or 1.0
    dE, dL, scenes, rates = [], [], {}, {}

    def step(dc, t):     # the data a step along the exact coefficient derivative away
        sm, sp_ = (apply_coefficients(scene, {a: c0[a] + s * t * dc[a] for a in c0})
                   for s in (-1, 1))
        return sm, sp_, 2 * t

    for j, p in enumerate(wrt):
        dc = {a: np.asarray(v[..., j], dtype=float) for a, v in jac.items()}
        rates[p] = dc
        dsize = max((float(np.max(np.abs(v))) for v in dc.values() if v.size), default=0.0)
        if dsize == 0:
            scenes[p] = lambda: (scene, scene, 1.0)
        else:
            scenes[p] = (lambda dc=dc, t=1e-3 * size / dsize: step(dc, t))
        dE.append(0.0 if dsize == 0 else float(pd.d_energy[j]))
        dL.append(dE[-1] - float(pt.nu_b @ pd.d_constraints[:, j]))
    return ParameterDerivatives(
        residual=F, lagrangian=np.array(dL), energy=np.array(dE), scenes=_LazyScenes(scenes),
        method="exact: kkt_parameter_derivatives (laws differentiated by JAX)", rates=rates)


# --- the result ---------------------------------------------------------------------------------

class Sensitivities(Mapping):
    """``{quantity: {parameter: derivative}}`` with the names :func:`solve_with_error` uses.

    The quantities: ``energy``, ``pressure_<body>``, the problem kind's quantities such as
    ``theta_app``.

    Parameters
    ----------
    values : mapping
        Quantity -> {parameter: derivative}.
    parameters : mapping
        Parameter -> its value at the solution.
    state : mapping
        Parameter -> d(state)/dp, the shape of ``solution.scene.state``.
    envelope_gap : mapping
        Parameter -> ``|dE*/dp (envelope) - dE*/dp (chain rule)|``, relative.
    min_eigenvalue : float
        The reduced Hessian's smallest eigenvalue at the solution.
    method : str
        How dF/dp was computed.
    errors : mapping, optional
        Quantity -> {parameter: estimated error} (from :func:`with_errors`; else empty).
    methods : mapping, optional
        Parameter -> ``"exact"`` (declared laws) or ``"interim (used in ...)"``.
    """

    def __init__(self, values, parameters, state, envelope_gap, min_eigenvalue, method,
                 errors=None, methods=None):
        self.methods = dict(methods or {})
        self._values = {q: dict(d) for q, d in values.items()}
        self.parameters = dict(parameters)
        self.state = state
        self.envelope_gap = dict(envelope_gap)
        self.min_eigenvalue = min_eigenvalue
        self.method = method
        self.errors = {q: dict(d) for q, d in (errors or {}).items()}

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def error(self, quantity, parameter) -> float:
        """The estimated error of one derivative (nan without level estimates)."""
        return self.errors.get(quantity, {}).get(parameter, math.nan)

    def asdict(self, with_errors: bool = True) -> dict:
        """``{quantity: {parameter: value, <parameter>_error: error}}`` (the JSON form)."""
        out = {}
        for q, d in self._values.items():
            row = {}
            for p, v in d.items():
                row[p] = v
                if with_errors and q in self.errors:
                    row[f"{p}_error"] = self.errors[q].get(p, math.nan)
            out[q] = row
        return out

    #: quantities (rows) a repr shows; ``asdict()`` has them all
    REPR_ROWS = 8

    def __repr__(self) -> str:
        """A few lines (docs/outputs.md): the parameters' values, a table of derivatives with
        their estimated errors (the first :attr:`REPR_ROWS` quantities), how they were computed."""
        from lisfem.model import numfmt
        params = list(self.parameters)
        quantities = list(self._values)
        rows = [["quantity", *(f"d/d {p}" for p in params)]]
        for q in quantities[:self.REPR_ROWS]:
            err = self.errors.get(q, {})
            rows.append([q, *(numfmt.with_error(self._values[q].get(p), err.get(p))
                              for p in params)])
        more = quantities[self.REPR_ROWS:]
        return numfmt.record(f"Sensitivities: {len(quantities)} quantities, d(quantity)/d(parameter)", [
            ("at", ", ".join(f"{p} {numfmt.plain(v)}" for p, v in self.parameters.items())),
            ("derivatives", numfmt.table(rows)),
            ("more", f"{numfmt.names_list(more, 4)}: s[q][p], "
             "s.error(q, p)" if more else None),
            ("errors", None if self.errors else "none (solve_with_error(..., sensitivities=) "
             "estimates them from the levels)"),
            ("method", self.method),
            ("min_eigenvalue", None if self.min_eigenvalue is None
             else numfmt.plain(self.min_eigenvalue))])


def quantity_names(solution) -> tuple:
    """The quantities :func:`sensitivities` can differentiate for this solution (the kind's
    hook module's ``quantities(solution)`` where it has one, else its ``QUANTITIES``)."""
    _kind, hooks = _hooks(solution.scene)
    extra = () if hooks is None else tuple(hooks.quantities(solution)) \
        if hasattr(hooks, "quantities") else tuple(hooks.QUANTITIES)
    return ("energy", *(f"pressure_{b}" for b in solution.pressures), *extra)


def sensitivities(solution, wrt: Sequence[str], *, builder=None, params: Mapping | None = None,
                  quantities: Sequence[str] | None = None) -> Sensitivities:
    """The derivatives of the solution's quantities with respect to the parameters ``wrt``.

    Parameters
    ----------
    solution : Solution
        A converged equilibrium.
    wrt : sequence of str, or str
        The parameters (a string: comma-separated names).
    builder : callable, optional
        How the scene depends on its parameters, with ``params`` (:func:`parameter_model`; LIS
        droplets from :func:`lisfem.lis_droplet` know it).
    params : mapping, optional
        The parameters' values for ``builder``.
    quantities : sequence of str, optional
        Default every one :func:`quantity_names` lists (the energy, each body's pressure, and the
        problem kind's measured quantities, for LIS droplets theta_app, h, r, a, b, the radii, the
        pressure ratio).

    Returns
    -------
    Sensitivities
        ``{quantity: {parameter: derivative}}``.

    Raises
    ------
    SensitivityError
        No parameter given, an unknown parameter, or a degenerate equilibrium (module docstring).
    """
    if isinstance(wrt, str):
        wrt = [w.strip() for w in wrt.split(",") if w.strip()]
    wrt = list(dict.fromkeys(wrt))
    if not wrt:
        raise SensitivityError("no parameter to differentiate with respect to (wrt is empty)")
    if getattr(solution.scene, "model", None) == "surface":
        raise SensitivityError("a surface solution: lisfem.sensitivities "
                               "(lisfem.solver.surface_sensitivity.sensitivities) differentiates "
                               "it")
    scene = solution.scene
    model = parameter_model(scene, builder, params)
    model.check(wrt)
    pt = KKTPoint(solution)
    dfdp = residual_parameter_derivatives(model, solution, wrt, point=pt)
    prob = pt.prob
    names = quantity_names(solution)
    want = list(names if quantities is None else quantities)
    unknown = [q for q in want if q not in names]
    if unknown:
        raise SensitivityError(f"no derivative of {', '.join(unknown)}; the quantities here are "
                               f"{', '.join(names)}")
    zero_state = np.zeros_like(pt.state)
    values = {q: {} for q in want}
    states, gaps = {}, {}
    d_nu_b = {}
    for j, p in enumerate(wrt):
        dX, _dnc, dnb = pt.solve(dfdp.residual[:, j])
        states[p] = prob.unpack(dX, zero_state)
        d_nu_b[p] = dict(zip(prob.body_names, map(float, dnb)))
        env = float(dfdp.lagrangian[j])
        direct = float(pt.lin.grad @ dX + dfdp.energy[j])
        gaps[p] = abs(env - direct) / max(abs(env), abs(direct), 1e-300)
        if "energy" in values:
            values["energy"][p] = env
    prescribed = {b.name: b for b in scene.bodies if b.pressure is not None}
    for name in solution.pressures:
        q = f"pressure_{name}"
        if q not in values:
            continue
        for p in wrt:
            if name in d_nu_b[p]:
                values[q][p] = d_nu_b[p][name]
            elif name in prescribed:
                sm, sp_, dh = dfdp.scenes[p]
                values[q][p] = (sp_.body(name).pressure - sm.body(name).pressure) / dh
    kind, hooks = _hooks(scene)
    body_q = {f"pressure_{b}" for b in solution.pressures}
    measured = [q for q in want if q != "energy" and q not in body_q]
    if measured:
        # the explicit dependence (e.g. a pressure radius through its tension), at fixed state
        # and pressures: from the kind's own derivatives where it gives them, else the kind's
        # measure of the two scenes of each parameter's step
        explicit = None
        if hasattr(hooks, "measure_derivatives"):
            vals, d_state, d_press, explicit = hooks.measure_derivatives(
                solution, tuple(measured), dfdp.scenes, rates=dfdp.rates)
        else:
            vals, d_state, d_press = hooks.measure_gradients(solution, tuple(measured))
        for p in wrt:
            if explicit is None:
                sm, sp_, dh = dfdp.scenes[p]
                qm, qp = (_measure_at(solution, sc, kind) for sc in (sm, sp_))
            for q in measured:
                chain = float(np.sum(d_state[q] * states[p]))
                chain += sum(d_press[q][b] * d_nu_b[p].get(b, 0.0) for b in d_press[q])
                values[q][p] = chain + (explicit[q][p] if explicit is not None
                                        else (qp[q] - qm[q]) / dh)
    return Sensitivities(values, {p: float(model.values[p]) for p in wrt}, states, gaps,
                         pt.min_eigenvalue, dfdp.method, methods=dfdp.methods)


def _measure_at(solution, scene, kind) -> dict:
    """The kind's measured quantities of ``solution``'s state and pressures with ``scene``'s
    data."""
    sol = replace(solution, scene=scene, x=scene.vertices)
    m = kind.measure(sol)
    return m.asdict() if hasattr(m, "asdict") else dict(m)


# --- error estimates from the coarse-to-fine levels ----------------------------------------------

def level_sensitivities(level_solutions, wrt, *, builder=None, params=None, quantities=None):
    """:func:`sensitivities` at each converged level (coarse to fine); a level where they cannot
    be computed is None."""
    out = []
    for s in level_solutions:
        try:
            out.append(sensitivities(s, wrt, builder=builder, params=params,
                                     quantities=quantities))
        except SensitivityError:
            out.append(None)
    return out


def with_errors(estimate, wrt, *, estimator, builder=None, params=None, quantities=None,
                levels: int = 4):
    """The finest level's :class:`Sensitivities` of an :class:`~lisfem.accuracy.
    ErrorEstimate`, with an error estimate per derivative from the last ``levels`` levels
    (:func:`lisfem.accuracy.best_levels`, as :func:`lisfem.solve_with_error` does for the
    quantities themselves: the Richardson extrapolant where the levels are in the asymptotic
    range, else the finest value, with its estimated error). The finest level must give them
    (its errors raise); a coarser level that cannot is left out. ``estimator`` is
    :func:`lisfem.accuracy.best_levels` (passed in: lisfem.accuracy calls this function,
    so this module does not import it)."""
    from lisfem.mesh.resampling import chain_edge_counts

    sol = estimate.solution
    finest = sensitivities(sol, wrt, builder=builder, params=params, quantities=quantities)
    good = [s for s in sol.level_solutions if s.success][-levels:]
    if good and good[-1].scene.n_vertices == sol.scene.n_vertices:
        good = good[:-1]
    lv = level_sensitivities(good, wrt, builder=builder, params=params,
                             quantities=list(finest))
    pairs = [(s, r) for s, r in zip(good, lv) if r is not None]
    ms = [{f"{q}|{p}": r[q][p] for q in r for p in r[q]} for _, r in pairs]
    ms.append({f"{q}|{p}": finest[q][p] for q in finest for p in finest[q]})
    ed = [max(chain_edge_counts(s.scene)) for s, _ in pairs] + [max(chain_edge_counts(sol.scene))]
    errors = {q: {} for q in finest}
    if len(ms) >= 2:
        best, err, _ = estimator(ms, ed, noise=DERIVATIVE_NOISE)
        for key, e in err.items():
            q, p = key.split("|")
            finest._values[q][p] = float(best[key])
            errors[q][p] = float(e)
    else:
        errors = {q: {p: math.nan for p in finest[q]} for q in finest}
    finest.errors = errors
    return finest
