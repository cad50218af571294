"""The results of a solve: :class:`Solution` (public) and :class:`NewtonResult` (one run of the
Newton loop on one mesh), and the one constructor that turns the second into the first."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from lisfem.solver.status import CONVERGED, SolveError, status_message


@dataclass(frozen=True)
class _SolvedFields:
    """The fields both solutions share (each documents them for its model): the end state,
    its energy, status, iterations, multipliers, residuals, levels and stability."""

    x: np.ndarray
    scene: object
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

    @property
    def mesh(self):
        """The final mesh (``scene``)."""
        return self.scene


@dataclass(frozen=True)
class Solution(_SolvedFields):
    """Result of :func:`minimize` / :func:`newton` (SciPy-like names).

    Parameters
    ----------
    x : (N, 2) array of float
        Final vertex coordinates (``scene.vertices``).
    scene : Scene
        The final mesh.
    energy : float
        Total energy E of the declared terms.
    success : bool
        Whether the solve converged.
    status : int
        0 converged; the other codes are in :mod:`lisfem.solver.status`.
    message : str
        What happened, in words.
    nit : int
        Newton iterations, all levels.
    history : tuple
        One record per iteration: level, iteration, energy, residual, volume_error, step, shift.
    pressures : mapping
        Body name -> Lagrange multiplier ``P = dE*/dV``.
    volumes : mapping
        Body name -> volume at the end.
    residual : float
        Final scaled KKT residual (dimensionless).
    volume_error : float
        Final largest relative volume error.
    levels : tuple, default ()
        Per coarse-to-fine level: edges per chain, vertices, iterations, residual.
    min_reduced_eigenvalue : float, optional
        Smallest eigenvalue of the reduced Hessian (None if not computed).
    warnings : tuple of str, default ()
        Texts of warnings raised (for example a saddle).
    kkt : object, optional
        Factorisation of the last KKT matrix (reusable for new right-hand sides).
    level_solutions : tuple, default ()
        One Solution per coarse-to-fine level, coarse to fine (minimize only).
    attempts : tuple, default ()
        One record per try of the schedule: coarse, success, message, levels.
    contacts : tuple, default ()
        The active set of the walls at the end: one record per vertex held on a wall (vertex,
        constraint name, force = its multiplier, >= 0).
    probes : tuple, default ()
        States after extra full Newton steps from the converged one (``newton(probe=)``, for the
        round-off noise of measured quantities): ``x``, ``energy``, ``pressures`` each.
    """

    attempts: tuple = ()
    contacts: tuple = ()
    probes: tuple = field(default=(), repr=False, compare=False)

    def __repr__(self) -> str:
        """A few lines, as SciPy prints ``OptimizeResult`` (docs/outputs.md): status, energy,
        pressures, volumes, iterations, residual, stability; never the whole Scene."""
        sc = self.scene
        names = tuple(sc.interface_names)
        title = (f"Solution: {sc.model} model, {len(names) or 1} interface"
                 f"{'s' if len(names) > 1 else ''}{' (' + ', '.join(names) + ')' if names else ''}"
                 f", {sc.n_edges} edges, {sc.element} elements")

        nit = str(self.nit)
        if self.levels:
            edges = ", ".join(str(max(lv["edges"])) for lv in self.levels if lv.get("edges"))
            nit += f" over {len(self.levels)} levels ({edges} edges on the largest interface)"
        contacts = f"{len(self.contacts)} vertices on walls" if self.contacts else None
        return _result_record(title, self, nit, contacts)


@dataclass(frozen=True)
class NewtonResult:
    """One run of the Newton loop on one mesh (:func:`lisfem.solver.iteration.run`).

    coords      (N, 2) final coordinates; ``lin`` the linearisation there, ``kkt`` the last
                factorisation
    nu_b        volume multipliers (pressures); ``nu_c`` level-set then equal-edge multipliers
    status      a code of :mod:`lisfem.solver.status`; ``problems`` what makes a stationary
                state inadmissible (empty otherwise)
    nit         iterations; ``residual``, ``volume_error`` at the end
    contacts    the walls' active set (vertex, constraint, force)
    probes      states after extra full Newton steps from the converged one (``probe=``):
                ``coords``, ``nu_b``, ``energy`` each; empty unless asked
    """

    coords: np.ndarray
    nu_b: np.ndarray | None
    nu_c: np.ndarray | None
    status: int
    nit: int
    lin: object
    kkt: object
    residual: float
    volume_error: float
    contacts: tuple = ()
    problems: tuple = ()
    probes: tuple = ()

    @property
    def converged(self) -> bool:
        return self.status == CONVERGED

    @property
    def message(self) -> str:
        return status_message(self.status, self.problems)


def pressures_of(prob, nu_b) -> Mapping:
    """Body name -> pressure: the multipliers, and the prescribed pressures."""
    out = {b.name: float(b.pressure) for b in prob.scene.bodies if b.pressure is not None}
    if nu_b is not None:
        out.update(zip(prob.body_names, map(float, nu_b)))
    return MappingProxyType({name: out[name] for name in prob.all_body_names if name in out})


def volumes_of(prob, lin) -> Mapping:
    if lin is None:
        return MappingProxyType({})
    return MappingProxyType(dict(zip(prob.all_body_names, map(float, lin.all_volumes))))


def make_solution(prob, result: NewtonResult, history, levels, *, nit=None, message=None,
                  min_reduced_eigenvalue=None, warnings=(), level_solutions=(), attempts=(),
                  keep_kkt=True) -> Solution:
    """The one constructor of :class:`Solution`: from the Problem and the last Newton run.
    Raises :class:`SolveError` when a failed run ended outside the domain (an axisymmetric
    vertex at a negative radius): there is no scene to report."""
    try:
        scene = prob.scene.with_state(result.coords)
    except ValueError as exc:
        if result.converged:
            raise
        raise SolveError(f"{result.message}, and its last iterate is not a valid shape: "
                         f"{exc}") from None
    lin = result.lin
    return Solution(
        x=scene.vertices, scene=scene,
        energy=float(lin.energy) if lin is not None else float("nan"),
        success=result.converged, status=result.status,
        message=message or result.message,
        nit=result.nit if nit is None else nit, history=tuple(history),
        pressures=pressures_of(prob, result.nu_b), volumes=volumes_of(prob, lin),
        residual=float(result.residual), volume_error=float(result.volume_error),
        levels=tuple(levels), min_reduced_eigenvalue=min_reduced_eigenvalue,
        warnings=tuple(warnings), kkt=result.kkt if keep_kkt else None,
        level_solutions=tuple(level_solutions), attempts=tuple(attempts),
        contacts=result.contacts,
        probes=tuple(dict(x=p["coords"], energy=p["energy"], pressures=pressures_of(prob, p["nu_b"]))
                     for p in result.probes))


@dataclass(frozen=True)
class SurfaceSolution(_SolvedFields):
    """Result of :func:`minimize` / :func:`newton` on a :class:`~lisfem.model.surface.Surface`
    (the surface model): the field names of :class:`Solution`, for a mesh of triangles.

    Parameters
    ----------
    x : (N, 3) array of float
        Final vertex coordinates (``scene.vertices``).
    scene : Surface
        The final mesh.
    energy : float
        Total energy E (facet tensions x areas, gravity, ``-P V`` of prescribed pressures).
    success : bool
        Converged: the full KKT residual over every free coordinate below ``tol``, every
        volume at its target, no folded facets.
    status : int
        0 converged; the other codes are in :mod:`lisfem.solver.status`.
    message : str
        What happened, in words.
    nit : int
        Newton iterations, all levels.
    history : tuple
        One record per iteration: level, iteration, energy, residual, volume_error, step, shift.
    pressures : mapping
        Body name -> pressure ``P = dE*/dV`` (least-squares multiplier at the end state).
    volumes : mapping
        Body name -> volume at the end.
    residual : float
        Final relative full KKT residual ``|g - J^T P| / |g|``.
    volume_error : float
        Final largest relative volume error.
    levels : tuple, default ()
        Per level (1->4 refinements): facets, vertices, nit, residual, seconds, min_angle
        (degrees), min_reduced_eigenvalue, energy.
    min_reduced_eigenvalue : float, optional
        Smallest eigenvalue of the reduced Hessian (volume rows' tangent space, rigid motions
        removed) of the finest level: positive at a strict minimum.
    warnings : tuple of str, default ()
        Texts of warnings raised (a saddle, a check that could not be made).
    kkt : object, optional
        Factorisation of the last KKT matrix.
    level_solutions : tuple, default ()
        One SurfaceSolution per level, coarse to fine (minimize only).
    """


    def __repr__(self) -> str:
        """A few lines (as :class:`Solution`): status, energy, pressures, volumes, iterations,
        residual, stability."""
        sc = self.scene
        nit = str(self.nit)
        if self.levels:
            nit += f" over {len(self.levels)} levels (" + ", ".join(
                str(lv["facets"]) for lv in self.levels) + " facets)"
        return _result_record(
            f"SurfaceSolution: surface model, {sc.n_facets} facets, {sc.n_vertices} vertices",
            self, nit, None)


def _result_record(title: str, sol, nit: str, contacts) -> str:
    """The few lines both solutions print (:meth:`Solution.__repr__`,
    :meth:`SurfaceSolution.__repr__`): status, energy, pressures and volumes by body,
    iterations, residual, stability, wall contacts, warnings."""
    from lisfem.model import numfmt

    def per_body(values):
        return ", ".join(f"{k} {numfmt.plain(v)}" for k, v in values.items()) or None

    stab = None if sol.min_reduced_eigenvalue is None else \
        f"smallest reduced-Hessian eigenvalue {numfmt.plain(sol.min_reduced_eigenvalue)}"
    return numfmt.record(title, [
        ("success", sol.success), ("message", sol.message),
        ("energy", numfmt.plain(sol.energy)),
        ("pressures", per_body(sol.pressures)), ("volumes", per_body(sol.volumes)),
        ("nit", nit),
        ("residual", f"{numfmt.plain(sol.residual, digits=2)} (volume error "
                     f"{numfmt.plain(sol.volume_error, digits=2)})"),
        ("stability", stab), ("contacts", contacts),
        ("warnings", "\n".join(sol.warnings) or None),
        ("x", f"{np.shape(sol.x)} vertex coordinates; the mesh is .scene")])
