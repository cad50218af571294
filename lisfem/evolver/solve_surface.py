"""Solving a SOAPFILM file (or a Surface Evolver dump): what ``lisfem run`` does with a surface.

:func:`run_surface_file` takes the :class:`~lisfem.evolver.soapfilm.SurfaceFile` the reader
built and solves its :class:`~lisfem.model.surface.Surface` with the surface drivers
(:mod:`lisfem.solver.surface_driver`), the file's mesh being the coarsest level:

* ``refine`` 0 (the default for a dump, whose mesh Surface Evolver already refined): Newton on
  the file's mesh exactly (:func:`~lisfem.solver.surface_driver.newton`: no refinement, no
  edge flip), so the energy is that mesh's true discrete minimum;
* ``refine`` 1 (no estimate: one refinement gives two levels, fewer than Richardson with an
  observed order needs): :func:`~lisfem.solver.surface_driver.minimize`, coarse to fine with
  equiangulation;
* ``refine`` K >= 2 (the default for a datafile: :data:`DEFAULT_REFINEMENTS`), or an
  ``accuracy`` target: :func:`lisfem.accuracy.loop.solve_with_error` (levels by 1->4
  refinement, Richardson in ``h^2``; with a target, refined on until it is met or a limit
  stops it), so the energy and every pressure carry an estimated error.

With levels (``refine`` >= 1), a datafile whose own mesh does not give a minimum (its first
level fails: a saddle, or no convergence) is solved again from its mesh refined once, and the
run's notes say so (sphere.fe: the 8-facet start's only equilibrium is a saddle); if that
fails too, from its mesh equiangulated and refined once, then twice
(:func:`_equiangulated_start_levels`: catbody.fe). Levels that
still stop at a level that does not converge (the first pass, or a finer level of the accuracy
loop) start again from the file's mesh with its edges on constraints halved
(:func:`_constraint_edges_refined`: mound.fe's ``re``), also said in the notes. If they still
fail and ``--set`` changed a PARAMETER, the levels start from the file's mesh solved at its own
values and walked to the requested ones (:mod:`lisfem.evolver.parameter_walk`), said in the
notes and in :attr:`SurfaceRun.walked`.

The READ section of a SOAPFILM file may hold only what does not change the problem: the
display toggles a dump writes (:data:`NO_EFFECT_TOGGLES`) and ``gravity on|off`` (``off`` sets
the gravity constant to 0, in the constraints' integrands' ``G`` too, as Surface Evolver's
toggle does). Any other top-level command is
refused with its line. ``--commands`` runs a script on a
:class:`~lisfem.evolver.surface_engine.SurfaceEngine` instead of the default solve (the exit
rule: its final state must be a converged solve, nothing changed after it).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

from lisfem.evolver import commands as C
from lisfem.evolver.errors import FeError

log = logging.getLogger("lisfem.cli")

__all__ = ["SurfaceRun", "run_surface_file", "prepare_surface", "default_refinements",
           "DEFAULT_REFINEMENTS", "NO_EFFECT_TOGGLES"]

#: 1->4 refinements of a datafile's mesh by default: three levels, the fewest that give a
#: Richardson estimate with an observed order (a 24-facet cube ends at 384 facets)
DEFAULT_REFINEMENTS = 2

#: READ-section toggles of a dump that change nothing lisfem computes (display, recalculation)
NO_EFFECT_TOGGLES = frozenset({"autorecalc", "gv_binary", "metric_conversion", "autodisplay",
                               "autopop", "autochop", "quiet", "brightness",
                               "conj_grad",      # Surface Evolver's gradient method (sphere.fe's dump)
                               # a dump of a file with named quantities (qmound.fe's): Surface
                               # Evolver's own energies computed as quantities, the same values
                               "convert_to_quantities"})


@dataclass(frozen=True)
class SurfaceRun:
    """Result of :func:`run_surface_file`.

    file         the :class:`~lisfem.evolver.soapfilm.SurfaceFile` read
    start        the Surface solved from (after the READ section's toggles)
    solution     the finest :class:`~lisfem.solver.solution.SurfaceSolution`
    estimate     the :class:`~lisfem.accuracy.loop.ErrorEstimate` (None without: ``refine`` 0
                 or 1 and no accuracy target)
    mode         ``"newton"`` (the file's mesh only), ``"levels"`` (coarse to fine, no
                 estimate) or ``"estimate"`` (:func:`lisfem.accuracy.loop.solve_with_error`)
    refinements  the 1->4 refinements asked for
    notes        what the READ section held without effect (and a script's toggles)
    verdict      after ``--commands``: why the final state is not a converged equilibrium
                 (None if it is: :meth:`~lisfem.evolver.surface_engine.SurfaceEngine.judge_final_state`)
    final        after ``--commands``: the engine's final Surface (else None)
    walked       how the reported levels' start was walked from the file's own PARAMETER
                 values to the ``--set`` ones (:mod:`lisfem.evolver.parameter_walk`), or ""
    nit          after ``--commands``: the script's Newton iterations, all solves (else None:
                 ``solution.nit``)
    """

    file: object
    start: object
    solution: object
    estimate: object
    mode: str
    refinements: int
    notes: tuple = ()
    verdict: str | None = None
    final: object = None
    nit: int | None = None
    walked: str = ""

    @property
    def success(self) -> bool:
        return self.solution is not None and bool(self.solution.success) and not self.verdict


def default_refinements(model) -> int:
    """0 for a dump (its mesh is already refined: solved as it is), else
    :data:`DEFAULT_REFINEMENTS`."""
    return 0 if model.dump else DEFAULT_REFINEMENTS


def prepare_surface(model, commands=None):
    """The Surface to solve, and the notes: the READ section applied (module docstring).

    Raises FeError (with the command's line) for a READ-section command that would change the
    problem (``commands`` is not looked at: kept for the callers' signature)."""
    path = model.source
    surface, notes = model.surface, []
    for cmd in model.read_commands:
        name = getattr(cmd, "name", "")
        if isinstance(cmd, C.Toggle) and name == "gravity":
            if not cmd.state and surface.gravity:       # G in the integrands too
                from lisfem.evolver.soapfilm import surface_with
                from lisfem.evolver.surface_engine import fresh_quantities
                from lisfem.evolver.surface_laws import without_gravity
                again = surface_with(model.source, model.parameters, 0.0)
                surface = replace(surface, gravity=0.0, constraints=again.constraints,
                                  terms=fresh_quantities(surface.terms, again.terms),
                                  laws=without_gravity(surface.laws or {}))
            notes.append(f"line {cmd.line}: gravity {'on' if cmd.state else 'off'}")
            continue
        if name in NO_EFFECT_TOGGLES and isinstance(cmd, (C.Toggle, C.Unsupported)):
            notes.append(f"line {cmd.line}: {name} (no effect on the solve)")
            continue
        raise FeError(f"the READ section's command {name or type(cmd).__name__!r} is not run "
                      "by lisfem on a SOAPFILM file (only display toggles and gravity on|off "
                      "are accepted there): the problem it would set up cannot be solved as "
                      "written", path, getattr(cmd, "line", 0), getattr(cmd, "col", 0))
    return surface, tuple(notes)


def run_surface_file(model, *, commands=None, refine: int | None = None, accuracy=None,
                     resolution=None, max_edges: int | None = None,
                     max_seconds: float | None = None, options=None, out=None) -> SurfaceRun:
    """Solve a SOAPFILM file's surface coarse to fine (module docstring).

    Parameters
    ----------
    model : SurfaceFile
        The file read (:func:`lisfem.evolver.datafile.load_datafile`).
    commands : str, optional
        Surface Evolver commands run instead of the default solve, on a
        :class:`~lisfem.evolver.surface_engine.SurfaceEngine` (output of ``print`` and the like
        to ``out``); ``refine`` and ``accuracy`` do not apply then.
    refine : int, optional
        1->4 refinements after the file's mesh (default :func:`default_refinements`).
    accuracy : float, optional
        A relative target for the energy and every pressure (refines on beyond ``refine``).
    resolution : int, optional
        Refused (FeError): edges per curve mean nothing for a triangulated surface.
    max_edges, max_seconds : optional
        Limits of an accuracy target.
    options : SolverOptions, optional
        The Newton options.

    Returns
    -------
    SurfaceRun

    Raises
    ------
    FeError
        ``--commands``, ``--resolution``, a negative ``refine``, a READ-section command that
        changes the problem, or what the surface assembly does not implement yet (CONTENT
        integrals on a wall: :class:`~lisfem.assembly.surface_problem.SurfaceProblem`), each
        naming the file.
    """
    from lisfem.solver import surface_driver

    if resolution is not None:
        raise FeError("--resolution (edges per curve) applies to string-model files; refine a "
                      "SOAPFILM file's mesh with --refine K (K 1->4 refinements)",
                      model.source, *model.model_at)
    k = default_refinements(model) if refine is None else int(refine)
    if k < 0:
        raise FeError(f"--refine must be >= 0, not {k}", model.source, *model.model_at)
    surface, notes = prepare_surface(model, commands)
    from lisfem.assembly.surface_boundary import surface_problem
    try:                       # what the assembly cannot do yet: refused before any solve
        surface_problem(surface)
    except (NotImplementedError, ValueError) as exc:
        raise FeError(f"the surface cannot be solved by lisfem yet: {exc}", model.source,
                      *model.model_at) from None
    if commands:
        import sys
        from lisfem.evolver.interpreter import execute
        from lisfem.evolver.surface_engine import SurfaceEngine
        engine = SurfaceEngine(model, surface, options=options)
        log.info("running the commands %r on the surface", commands)
        execute(model, commands, engine, out if out is not None else sys.stdout)
        why = engine.judge_final_state()
        return SurfaceRun(model, surface, engine.solution, None, "commands", 0,
                          notes + tuple(engine.notes), verdict=why, final=engine.surface,
                          nit=engine.nit)
    if accuracy is not None or k >= 2:
        start = replace(surface, metadata={**surface.metadata, "refinements": k})
        log.info("surface solve: %d refinements%s", k,
                 f", then on until the estimated errors are below {accuracy:g} relative"
                 if accuracy is not None else "")
        kw = {} if accuracy is None else {k_: v for k_, v in
                                           (("max_edges", max_edges),
                                            ("max_seconds", max_seconds)) if v is not None}
        est, more = _levels_with_rescues(model, surface, start, accuracy, options, kw)
        notes += more
        walk = ""
        if _levels_failed(model, est):
            from lisfem.evolver.parameter_walk import walked_start
            walked, how = walked_start(model, k, prepare_surface, options)
            if walked is not None:
                again, more = _levels_with_rescues(model, walked, walked, accuracy, options, kw)
                use = again.success and (again.target_met or not est.success)
                notes += (_walk_note(est, how, again, use),) + (more if use else ())
                log.info("%s", notes[-1])
                if use:
                    est, walk = again, how
        return SurfaceRun(model, surface, est.solution, est, "estimate", k, notes, walked=walk)
    if k == 0:
        log.info("surface solve: Newton on the file's mesh (%d facets)", surface.n_facets)
        sol = surface_driver.newton(surface, options=options)
        return SurfaceRun(model, surface, sol, None, "newton", 0, notes)
    log.info("surface solve: %d refinement(s), no error estimate", k)
    sol = surface_driver.minimize(surface, options=options, refinements=k)
    if _first_level_failed(model, sol):
        from lisfem.mesh.triangles import refine
        notes += (_refined_start_note(surface, sol),)
        sol = surface_driver.minimize(refine(surface), options=options, refinements=k)
    return SurfaceRun(model, surface, sol, None, "levels", k, notes)


def _levels_with_rescues(model, surface, start, accuracy, options, kw):
    """:func:`lisfem.accuracy.loop.solve_with_error` from ``start``, then its two rescues (the
    start refined once when its first level fails, then equiangulated and refined once or
    twice (:func:`_equiangulated_start_levels`); the edges on constraints halved when the
    levels stop at a failed one): ``(estimate, notes)``."""
    from lisfem.accuracy.loop import solve_with_error
    notes = ()
    est = solve_with_error(start, accuracy=accuracy, solver=options, **kw)
    if _first_level_failed(model, est.solution):
        notes += (_refined_start_note(surface, est.solution),)
        log.info("%s", notes[-1])
        from lisfem.mesh.triangles import refine
        est = solve_with_error(refine(start), accuracy=accuracy, solver=options, **kw)
    if _first_level_failed(model, est.solution):
        again, note = _equiangulated_start_levels(surface, start, est, accuracy, options, kw)
        notes += (note,)
        log.info("%s", note)
        est = again if again is not None else est
    if _levels_failed(model, est):
        re_start = _constraint_edges_refined(start)
        if re_start is not None:
            again = solve_with_error(re_start, accuracy=accuracy, solver=options, **kw)
            use = again.success and (again.target_met or not est.success)
            notes += (_re_start_note(surface, re_start, est, again, use),)
            log.info("%s", notes[-1])
            est = again if use else est
    return est, notes


#: at most this many 1->4 refinements of the file's mesh equiangulated, as the levels' start
#: when the file's mesh and its plain refinement give no minimum (:func:`_equiangulated_start_levels`)
EQUIANGULATED_START_REFINEMENTS = 2

#: Newton's iteration limit at least, on the levels from such a start (catbody.fe: 83 iterations
#: from its prism refined twice, the residual rising between iterations 50 and 72 while the
#: neck forms; the default limit of 50 stops it)
EQUIANGULATED_START_MAX_ITER = 200


def _equiangulated_start_levels(surface, start, est, accuracy, options, kw):
    """The levels again from the file's mesh equiangulated (Surface Evolver's ``u``, which its
    scripts run first) and refined once, then twice (at most
    :data:`EQUIANGULATED_START_REFINEMENTS`), with Newton's iteration limit raised to
    :data:`EQUIANGULATED_START_MAX_ITER`: the first such start whose own level converges gives
    the levels (``(estimate, note)``), else ``(None, note)``. A refinement once of a mesh that
    flips no edge is the plain refinement already tried, and is skipped.

    Why (catbody.fe, a prism of 6 quads between two fixed rings, read volume 3.456, target
    1.1): its 24 facets have no minimum at the target (before ``u`` the fixed vertical edges
    keep the neck from forming; after it Newton on the six free vertices stalls at volume
    2.358, where the volume's gradient vanishes in the six-fold symmetric state); at 96 facets there is none either: Newton ends at energy 6.76 (residual 0.96), and
    Surface Evolver's own ``u; r; g 300`` descends to 6.7502 with its step scale falling to
    4e-8 (a collapsing mesh); its ``gogo`` passes that level after 5 ``g`` steps. From the
    equiangulated prism refined twice (384 facets) Newton converges in 83 iterations to a true
    minimum (energy 6.9635546, smallest angle 22.8 degrees)."""
    from lisfem.accuracy.loop import solve_with_error
    from lisfem.mesh.triangles import equiangulate, refine
    from lisfem.solver.options import SolverOptions
    opts = SolverOptions.resolve(options)
    opts = opts.replace(max_iter=max(opts.max_iter, EQUIANGULATED_START_MAX_ITER))
    current, flips = equiangulate(start)
    tried = []
    for times in range(1, EQUIANGULATED_START_REFINEMENTS + 1):
        current = refine(current)
        if times == 1 and not flips:
            continue
        again = solve_with_error(current, accuracy=accuracy, solver=opts, **kw)
        if not _converged_first(again):
            tried.append(f"{current.n_facets} facets: {again.solution.message}")
            continue
        return again, (f"the file's mesh ({surface.n_facets} facets) and its refinement did "
                       f"not give a minimum ({est.solution.message}); the levels start from "
                       f"the file's mesh equiangulated ({flips} edges flipped, Surface "
                       f"Evolver's 'u') and refined {times} time{'s' if times > 1 else ''} "
                       f"({current.n_facets} facets), Newton's iteration limit "
                       f"{opts.max_iter}")
    return None, (f"the file's mesh ({surface.n_facets} facets) and its refinement did not give "
                  f"a minimum ({est.solution.message}); nor did the file's mesh equiangulated "
                  f"({flips} edges flipped) and refined ({'; '.join(tried) or 'nothing tried'})")


def _converged_first(est) -> bool:
    """Did the levels' first level converge (a true minimum)?"""
    levels = est.solution.levels
    return bool(levels) and (len(levels) > 1 or est.solution.success)


def _walk_note(est, how, again, used) -> str:
    why = est.reason if est.success else est.solution.message
    head = f"the levels from the file's start stopped at a level that did not converge ({why}); {how}"
    if used:
        return head + ": that run is reported"
    return head + (f": that run did not do better ({again.reason or again.solution.message});"
                   " the first run is reported")


def _first_level_failed(model, sol) -> bool:
    """Did a datafile's coarse-to-fine solve fail on the file's own mesh (its first level)?
    Then the levels start again from that mesh refined once (:func:`run_surface_file`): a
    datafile's crude start can hold no minimum (sphere.fe's 8 facets: the only equilibrium
    found is a saddle with 3 negative reduced eigenvalues, confirmed by dense eigenvalues),
    which Surface Evolver's own scripts pass by refining (``g 5; r; ...``). A dump is solved
    on its own mesh, never refined first."""
    return (not model.dump and sol is not None and not sol.success
            and len(sol.levels) == 1)


def _levels_failed(model, est) -> bool:
    """Did a datafile's levels end at a level that did not converge (the first pass failed,
    or the accuracy loop stopped at a failed finer level)? A dump is never restarted."""
    from lisfem.accuracy.surface_levels import stopped_at_a_failed_level
    return not model.dump and (not est.success or stopped_at_a_failed_level(est.reason))


def _constraint_edges_refined(start):
    """The file's mesh with every edge on a constraint halved (Surface Evolver's ``refine
    edges where on_constraint 1``: the ``re`` that each of mound.fe's scripts runs first), or
    None when no edge is on a constraint.

    Why: from mound.fe's own cube (no ``re``) the contact row's free vertices have no minimum
    to settle into at the fourth level (1,284 facets at 90 degrees): Newton lowers the energy
    monotonically while a free vertex next to the contact line runs onto a contact vertex
    (smallest facet angle 0), from the refined start, its averaged or equiangulated versions
    and Surface Evolver's own state at that level alike; merging the collapsed vertex (``t``)
    lets the next one collapse. From the ``re`` start every level converges (table 6)."""
    import numpy as np
    from lisfem.mesh.triangles import refine
    mask = np.array([bool(c) for c in start.edge_constraints], dtype=bool) \
        & ~np.asarray(start.edge_no_refine, dtype=bool)
    if not mask.any():
        return None
    return refine(start, edges=mask)


def _re_start_note(surface, re_start, est, again, used) -> str:
    why = est.reason if est.success else est.solution.message
    head = (f"the levels from the file's mesh ({surface.n_facets} facets) stopped at a level "
            f"that did not converge ({why}); the levels started again from the file's mesh "
            f"with its edges on constraints halved ({re_start.n_facets} facets, Surface "
            "Evolver's 'refine edges where on_constraint')")
    if used:
        return head + ": that run is reported"
    return head + (f": that run did not do better ({again.reason or again.solution.message});"
                   " the first run is reported")


def _refined_start_note(surface, sol) -> str:
    return (f"the file's mesh ({surface.n_facets} facets) did not give a minimum "
            f"({sol.message}); the levels start from it refined once "
            f"({4 * surface.n_facets} facets)")
