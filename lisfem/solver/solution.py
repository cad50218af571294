"""The results of a solve: :class:`Solution` (public) and :class:`NewtonResult` (one run of the
Newton loop on one mesh), and the one constructor that turns the second into the first."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from lisfem.model.scene import Scene
from lisfem.solver.status import CONVERGED, SolveError, status_message


@dataclass(frozen=True)
class Solution:
    """Result of :func:`minimize` / :func:`newton` (SciPy-like names).

    x            (N, 2) final vertex coordinates (``scene.vertices``)
    scene        the final mesh (a :class:`~lisfem.model.scene.Scene`)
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
    probes       states after extra full Newton steps from the converged one (``newton(probe=)``,
                 for the round-off noise of measured quantities): ``x``, ``energy``,
                 ``pressures`` each; empty unless asked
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
    probes: tuple = field(default=(), repr=False, compare=False)

    @property
    def mesh(self) -> Scene:
        return self.scene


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
