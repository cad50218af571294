"""The drivers: :func:`newton` on the mesh as given, and the default coarse-to-fine
:func:`minimize`.

``minimize(scene)`` first resamples every chain (see :mod:`lisfem.mesh`) to a few edges, solves
there from the scene's initial guess, then refines (new vertices on the local circles) and
re-solves, level by level, up to the scene's own resolution: full Newton from a crude guess at a
fine resolution folds the curves, coarse to fine converges in 2-3 steps per level. Its retries
(a finer coarse level, the guess's own volumes, no equal-edge rows) and the parameter
continuation from a ``start`` scene are described in its docstring.
"""

from __future__ import annotations

import logging
import time
from typing import Mapping

import numpy as np

from lisfem.runtime.kernels import require_float64
from lisfem.assembly.problem import Problem
from lisfem.mesh.resampling import chain_edge_counts, level_counts, refine, resample
from lisfem.model.scene import Scene
from lisfem.solver import iteration
from lisfem.solver.options import SolverOptions
from lisfem.solver.solution import NewtonResult, Solution, make_solution
from lisfem.solver.stability import reduced_min_eigenvalue, saddle_message
from lisfem.solver.status import SolveError

log = logging.getLogger("lisfem.solver")


def _finish(prob, out: NewtonResult, history, levels, check_stability, throw,
            level_solutions=(), attempts=(), message=None) -> Solution:
    """The reported Solution; the saddle check is made on its own (finest) level."""
    min_eig, msgs = None, []
    if check_stability and out.converged and out.lin is not None:
        min_eig = reduced_min_eigenvalue(out.lin)
        text = saddle_message(min_eig, out.lin, stacklevel=3)
        if text:
            msgs.append(text)
    sol = make_solution(prob, out, history, levels, nit=sum(lv["nit"] for lv in levels),
                        message=message, min_reduced_eigenvalue=min_eig, warnings=msgs,
                        level_solutions=level_solutions, attempts=attempts)
    if throw and not sol.success:
        raise SolveError(f"{sol.message} (level {len(levels)}, residual {sol.residual:.3e}, "
                         f"volume error {sol.volume_error:.3e})")
    return sol


def newton(scene: Scene, *, options: SolverOptions | None = None,
           pressures: Mapping | None = None, throw: bool = False, probe: int = 0,
           tol: float | None = None, vol_rtol: float | None = None, max_iter: int | None = None,
           check_stability: bool | None = None, spacing: bool | None = None) -> Solution:
    """Newton/KKT iterations on the scene's mesh as given (no refinement).

    ``max_iter=1`` is one Newton step (Surface Evolver's ``hessian``). ``spacing=False`` drops the
    equal-edge constraints (see :class:`~lisfem.solver.equal_edges.EqualEdges`): every coordinate
    is then free, which is the discrete problem Surface Evolver solves with ``hessian_normal off``.

    Parameters
    ----------
    scene : Scene or Surface
        The problem and its mesh (a :class:`~lisfem.model.surface.Surface` goes to
        :func:`lisfem.solver.surface_driver.newton`).
    options : SolverOptions, optional
        Tolerances, iteration limit, spacing, stability check
        (:class:`~lisfem.solver.options.SolverOptions`).
    pressures : mapping, optional
        Body name -> starting volume multiplier; otherwise they start from a least-squares fit.
    throw : bool, default False
        Raise :class:`SolveError` instead of returning a failed Solution.
    probe : int, default 0
        After convergence, this many more full Newton steps; the states they reach are in
        ``Solution.probes`` (the result is the converged state; see
        :func:`lisfem.solver.iteration.roundoff_probe`).
    tol, vol_rtol, max_iter, check_stability, spacing : optional
        For compatibility, the fields of :class:`~lisfem.solver.options.SolverOptions` as
        keywords: each one given (not None) overrides ``options``.

    Returns
    -------
    Solution

    Raises
    ------
    SolveError
        With ``throw=True``, when the iterations do not converge.
    """
    if getattr(scene, "model", None) == "surface":     # a Surface: the surface model's driver
        from lisfem.solver import surface_driver
        if probe:
            raise NotImplementedError("newton(probe=) is not implemented for surfaces")
        return surface_driver.newton(scene, options=options, pressures=pressures, throw=throw,
                                     tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                     check_stability=check_stability)
    require_float64()
    opts = SolverOptions.resolve(options, tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                 check_stability=check_stability, spacing=spacing)
    prob = Problem(scene)
    nu_b = None if pressures is None else np.array([pressures[b] for b in prob.body_names])
    history: list = []
    t0 = time.perf_counter()
    out = iteration.run(prob, scene.state, nu_b, None, options=opts, level=0, history=history,
                        probe=probe)
    levels = [dict(edges=chain_edge_counts(scene), vertices=scene.n_vertices, nit=out.nit,
                   residual=out.residual, seconds=time.perf_counter() - t0)]
    return _finish(prob, out, history, levels, opts.check_stability, throw)


def _continue_parameters(start: Scene, scene: Scene, pressures, opts):
    """Solve ``start`` (same topology as ``scene``, the data its coordinates were made for),
    then walk its parameters to ``scene``'s (:mod:`lisfem.solver.continuation`). Returns
    ``(scene with the walked coordinates or None, pressures, record)``."""
    from lisfem.solver.continuation import scene_path, walk
    try:
        path = scene_path(start, scene)
    except ValueError as exc:
        log.info("no parameter continuation: %s", exc)
        return None, pressures, dict(t=0.0, reason=str(exc))

    quiet = opts.replace(check_stability=False)

    def solve(sc, prev):
        return newton(sc, pressures=None if prev is None else dict(prev.pressures),
                      options=quiet)

    first = newton(start, pressures=pressures, options=quiet)
    if not first.success:
        log.info("no parameter continuation: the start scene does not converge (%s)",
                 first.message)
        return None, pressures, dict(t=0.0, nit=first.nit, reason=first.message)
    res = walk(path, solve, first)
    record = dict(t=res.t, nit=first.nit + res.nit, steps=len(res.steps))
    log.info("parameter continuation reached t = %g in %d steps (%d Newton iterations)",
             res.t, len(res.steps), record["nit"])
    if not res.success:
        return None, pressures, record
    return scene.with_vertices(res.solution.x), dict(res.solution.pressures), record


def _coarse_to_fine(scene, coarse, counts, pressures, opts, start=None, relax_volumes=False):
    """One pass of the schedule; returns (prob, last NewtonResult, history, levels,
    level_solutions, continuation record)."""
    schedule = (level_counts(chain_edge_counts(scene) if counts is None else list(counts), coarse)
                if coarse is not None else [None])
    direct = schedule[0] is None or (len(schedule) == 1 and counts is None)
    current = scene if direct else resample(scene, schedule[0])
    record = None
    if start is not None or relax_volumes:
        try:
            first = current if start is None else start if direct else resample(start, schedule[0])
        except (ValueError, IndexError) as exc:
            first = None
            record = dict(t=0.0, reason=f"the start scene's chains differ ({exc})")
        if first is not None and relax_volumes:
            # the guess holds its own volumes: relax the shape at those, then walk the volumes
            _, vols, _ = Problem(first).values(first.state, all_bodies=True)
            first = first.with_targets({b.name: float(v) for b, v in zip(first.bodies, vols)
                                        if b.pressure is None and v != 0})
        if first is not None:
            walked, pressures, record = _continue_parameters(first, current, pressures, opts)
            current = walked if walked is not None else current
    history: list = []
    levels: list = []
    level_sols: list = []
    nu_b = None
    prob = out = None
    for k, counts_k in enumerate(schedule):
        if k > 0:
            current = refine(prob.scene.with_state(out.coords), counts_k)
        prob = Problem(current)
        if k == 0 and pressures is not None:
            nu_b = np.array([pressures[b] for b in prob.body_names], dtype=float)
        start, t0 = len(history), time.perf_counter()
        out = iteration.run(prob, current.state, nu_b, None, history=history,
                            level=k, options=opts)
        levels.append(dict(edges=chain_edge_counts(current), vertices=current.n_vertices,
                           nit=out.nit, residual=out.residual, seconds=time.perf_counter() - t0))
        level_sols.append(make_solution(prob, out, history[start:], (levels[-1],),
                                        keep_kkt=False))
        if not out.converged:
            break
        nu_b = out.nu_b
    return prob, out, history, levels, level_sols, record


def minimize(scene: Scene, *, options: SolverOptions | None = None, coarse: int = 8,
             refine_levels: bool = True, retry: bool = True, counts=None,
             pressures: Mapping | None = None, throw: bool = False, start: Scene | None = None,
             tol: float | None = None, vol_rtol: float | None = None,
             max_iter: int | None = None, check_stability: bool | None = None,
             spacing: bool | None = None) -> Solution:
    """Minimise the scene's energy at its target volumes, coarse to fine (the default).

    Every chain is first resampled to at most ``coarse`` edges (halving), solved, then refined
    level by level up to ``counts`` edges per chain (default: the scene's own mesh), each level
    starting from the previous equilibrium and pressures (``pressures`` seeds the first level).
    If a level fails and ``retry`` is set, the whole schedule restarts with the coarse level
    doubled (up to a direct solve): a too-coarse first level can misrepresent a near-spreading
    oil. If the first try fails, the second starts from the volumes the guess holds (the shape
    relaxed at those, then the volumes walked to the targets, :mod:`lisfem.solver.continuation`),
    the usual remedy for a guess made for other parameters; if every try fails, a last one solves
    without the equal-edge rows (``spacing``; see
    :class:`~lisfem.solver.equal_edges.EqualEdges` and :func:`newton`).

    Accuracy on request: ``minimize`` stops at the given resolution and reports no error.
    ``lisfem.solve_with_error(scene, accuracy=1e-8)`` runs this same schedule, then keeps
    doubling the resolution from the finest equilibrium until the estimated error of the energy,
    every pressure and the problem kind's quantities is at most 1e-8 relative (or a cap
    ``max_edges``/``max_seconds`` is hit).

    Parameters
    ----------
    scene : Scene or Surface
        The problem, with its initial mesh. A :class:`~lisfem.model.surface.Surface` goes to
        :func:`lisfem.solver.surface_driver.minimize` (its coarsest mesh refined 1->4
        ``metadata["refinements"]`` times; ``refine_levels=False``: the given mesh only).
    options : SolverOptions, optional
        The options of every Newton run (:class:`~lisfem.solver.options.SolverOptions`).
    coarse : int, default 8
        Edges per chain of the first level.
    refine_levels : bool, default True
        False solves on the given mesh only.
    retry : bool, default True
        Restart the schedule with a finer coarse level when a level fails.
    counts : sequence of int, optional
        Edges per chain of the finest level (default: the scene's own).
    pressures : mapping, optional
        Body name -> starting pressure of the first level.
    throw : bool, default False
        Raise :class:`SolveError` instead of returning a failed Solution.
    start : Scene, optional
        A scene with the same chains whose physical data the initial coordinates were made for
        (a datafile at its own PARAMETER values, when the caller changed some). The first level
        then solves ``start``, walks its data to this scene's (:mod:`lisfem.solver.continuation`)
        on the coarse mesh, and only then refines; if that walk fails, the first level starts
        from the coordinates as given.
    tol, vol_rtol, max_iter, check_stability, spacing : optional
        The old keywords, as in :func:`minimize`.

    Returns
    -------
    Solution
        The finest level's solution; it keeps every level (``level_solutions``, for error
        estimates) and every try (``attempts``, each saying how far it got). A failure is
        reported in it (``success``, ``status``, ``message``, which then also names any
        condition that rules out an equilibrium, see :func:`lisfem.diagnose`).

    Raises
    ------
    SolveError
        With ``throw=True``, when the solve does not converge.
    TypeError, ValueError
        An unknown or out-of-range option.
    """
    if getattr(scene, "model", None) == "surface":     # a Surface: the surface model's driver
        from lisfem.solver import surface_driver
        if start is not None or counts is not None:
            raise NotImplementedError("minimize(start=, counts=) is not implemented for surfaces")
        return surface_driver.minimize(scene, options=options, pressures=pressures, throw=throw,
                                       refinements=None if refine_levels else 0, tol=tol,
                                       vol_rtol=vol_rtol, max_iter=max_iter,
                                       check_stability=check_stability)
    require_float64()
    opts = SolverOptions.resolve(options, tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                 check_stability=check_stability, spacing=spacing)
    check_stability = opts.check_stability
    top = max(chain_edge_counts(scene) if counts is None else counts, default=1)
    c = max(1, int(coarse)) if refine_levels else None
    attempts = []
    c0 = c
    relax = False
    while True:
        prob, out, history, levels, level_sols, record = _coarse_to_fine(
            scene, c, counts if refine_levels else None, pressures, opts, start, relax)
        ok = out.converged
        attempts.append(dict(coarse=c, spacing=opts.spacing, success=ok,
                             message=out.message, levels=len(levels),
                             volumes_from_guess=relax,
                             **({"continuation": record} if record else {})))
        if ok or not retry:
            break
        if not relax and len(attempts) == 1:
            # a start far from any minimum (a guess made for other parameters): relax the shape
            # at the volumes the guess holds, then walk the volumes to the targets
            log.info("first try failed (%s); retrying from the guess's own volumes",
                     out.message)
            relax = True
            continue
        if c is None or c >= top:
            if not opts.spacing:
                break
            # last resort: the equal-edge rows are a conditioning aid, not physics, and on a
            # few edges far from equilibrium they can make the constraints dependent (Surface
            # Evolver's slidestr.fe, 3 edges); solve with every coordinate free
            log.info("every coarse level failed with equal-edge rows; retrying without them")
            opts = opts.replace(spacing=False)
            c = c0
            continue
        log.info("coarse level %d failed at level %d (%s); retrying with %d", c, len(levels),
                 out.message, 2 * c)
        c *= 2
    message = None
    if not ok:
        from lisfem.model.diagnosis import diagnose

        message = out.message
        if len(attempts) > 1:
            message += " (tried coarse levels " + ", ".join(
                str(a["coarse"]) + ("" if a["spacing"] else " without equal edges")
                + (" from the guess's volumes" if a["volumes_from_guess"] else "")
                for a in attempts) + ")"
        why = diagnose(scene)
        if why:
            message += "; " + "; ".join(why)
    return _finish(prob, out, history, levels, check_stability, throw,
                   level_solutions=tuple(level_sols), attempts=tuple(attempts), message=message)
