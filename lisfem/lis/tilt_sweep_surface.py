"""The 3D tilted LIS drop's levels and their error bars: the uphill and downhill apparent
angles and ridge heights against the tilt (issue 34, item 4, in 3D; the scene is
:mod:`lisfem.lis.tilted_surface`, the 2D sweep :mod:`lisfem.lis.tilt_sweep`).

**A level** (:func:`released_level`): the meridian state of that mesh (every vertex but the
apex in its meridian plane; :func:`lisfem.newton` from the previous level's meridian state
refined by its own rule, least-squares pressures), whose measures
(:func:`~lisfem.lis.tilted_surface.measure_tilted_surface`, in the mirror plane) are the
level's, with the held centroid's multiplier when the planes move with the drop
(:func:`~lisfem.lis.tilted_surface.comoving_force`: ``W`` to round-off, the same state) and
the state's true-minimum verdict by inertia
(:func:`~lisfem.lis.tilted_surface.meridian_minimum_check`); then, optionally, released
(free vertices, :func:`~lisfem.lis.tilted_surface.release_meridians`) and its two zero modes gauged
(:func:`~lisfem.lis.tilted_surface.pin_phase`): on that state the held centroid's multiplier
``f`` is the weight along the slope ``W`` exactly, and the true-minimum test
(:func:`~lisfem.lis.tilted_surface.strict_minimum_check`) and the gauge rows' reactions (at
round-off: a gauge) are recorded. The released state has no meridians to measure in, so the
measures stay the meridian state's; the release converges on the first two levels only (on the
third the contact vertices slide and a facet collapses: docs/forces.md).

**The bars** (:func:`level_bars`): Richardson in ``h^2`` over the levels
(:func:`lisfem.accuracy.surface_levels.surface_best_levels`, the accuracy loop's estimator),
each bar checked against the level sequence by the caller (docs/forces.md).
"""

from __future__ import annotations

import time


from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilted_surface import (FORCE_MEASURES, PHASE, SIDES, comoving_force,
                                       lis_droplet_tilted_surface, measure_tilted_surface,
                                       meridian_minimum_check, pin_phase, plane_reactions,
                                       release_meridians, strict_minimum_check,
                                       total_weight_along_slope_surface)

__all__ = ["SCENE", "MEASURES", "TOL", "released_level", "released_levels", "level_bars",
           "axisymmetric_level_plate"]

#: the study's scene besides the paper's Fig. 3 angles and droplet volume 1: the whole ridge's
#: volume 0.02, ``G = 1``, both densities 1 (Bond number 1)
SCENE = dict(oil_volume=0.02, gravity=1.0, droplet_density=1.0, oil_density=1.0)
#: the measures estimated per tilt
MEASURES = tuple(f"{q}_{s}" for q in ("theta_app", "h") for s in SIDES) + ("dtheta_app", "dh") \
    + FORCE_MEASURES
#: Newton's relative KKT tolerance on every level: 20 times the round-off floor the residual
#: reaches on the tilted 1,728-facet level (measured 5e-12: at the former 1e-12 that level
#: "did not converge", stalling at 5e-12 for 50 steps; the level plate's symmetric state
#: reaches 3.5e-13); a value error of that order is far below the levels' differences. (That
#: floor was the round-off of the assembled dense centroid block: bordered, ``low_rank=True``,
#: the third level reaches 1.5e-14 to 2.3e-14 and the fourth 2.8e-13 to 7.6e-12.)
TOL = 1e-10


def _solve(surface, tol, what):
    import lisfem
    sol = lisfem.newton(surface, tol=tol)
    return sol, (None if sol.success else f"{what}: {sol.message}")


def released_level(meridian_solution, *, tol: float = TOL, release: bool = True) -> dict:
    """One level's record from its converged meridian state (module docstring): ``facets``,
    ``measures`` (the meridian state's, radians and scene lengths), ``energy``, ``pressures``,
    ``f_meridians``, ``weight``, ``nit_meridians``, ``f_comoving`` and ``comoving``
    (:func:`comoving_force`), ``check_meridians`` (:func:`meridian_minimum_check`); with
    ``release``, the released state's ``released``
    (converged), ``message`` (why not), ``f``, ``residual``, ``energy_released``, ``nit_released``,
    ``check`` (:func:`strict_minimum_check`) and ``reactions`` (the phase gauge's two rows'). With
    ``release=False`` the meridian state's record only."""
    held = meridian_solution
    W = total_weight_along_slope_surface(held.scene)
    rec = dict(facets=int(held.scene.n_facets), weight=float(W), nit_meridians=int(held.nit),
               f_meridians=float(held.pressures["hold"]), residual_meridians=float(
                   held.residual), energy=float(held.energy),
               pressures={k: float(v) for k, v in held.pressures.items()},
               measures={k: float(v) for k, v in measure_tilted_surface(held).items()},
               comoving=comoving_force(held), check_meridians=meridian_minimum_check(held),
               released=False, message="not released (release=False)")
    rec["f_comoving"] = rec["comoving"]["f"]
    if not release:
        return rec
    # released and phase-pinned in one solve: the released state alone has the mesh's turning
    # along the drop's shape as an exact zero mode, so its true-minimum test would be decided
    # by round-off (measured: 0 or 1 negative eigenvalue at 432 facets as the factorisation's
    # round-off changed); the pinned vertices are the meridian state's uphill and downhill
    # triple vertices, in the symmetry plane y = 0, where the released state has them too
    free, why = _solve(pin_phase(release_meridians(held.scene)), tol,
                       "the phase-pinned release")
    rec["message"] = why
    if why is None:
        rec.update(released=True, f=float(free.pressures["hold"]), residual=float(free.residual),
                   nit_released=int(free.nit),
                   energy_released=float(free.energy), check=strict_minimum_check(free),
                   reactions=[float(v) for v in plane_reactions(free, PHASE)])
    return rec


def released_levels(alpha: float, levels: int = 3, *, tol: float = TOL, on_level=None,
                    release: bool = True, low_rank: bool = True, **scene) -> list:
    """The records (:func:`released_level`) of ``levels`` levels at the tilt ``alpha``
    (radians), coarse to fine from the builder's start (:data:`SCENE` and the paper's angles
    unless ``scene`` overrides them; 12 azimuths, 108 facets at the coarsest, each level 4
    times the facets; a refined level that does not converge from least-squares pressures is
    solved from the coarser level's, rescued as :func:`lisfem.solver.surface_driver.minimize`
    rescues one). ``on_level(record)`` is called after each level (a long run keeps what
    it has); ``release=False``: the meridian states only (with ``release``, the levels
    finer than the first whose release fails are not released: measured, the third level's
    fails at 10, 20 and 30 deg, docs/forces.md); ``low_rank`` (default): the held
    centroid's dense Hessian block kept apart and bordered (metadata ``low_rank_centroids``,
    :mod:`lisfem.solver.low_rank`: the same steps and inertia, a sparse factorisation; False:
    assembled dense, session 14's path). Ends early, with the failed level's record (``meridians`` False), where a meridian
    state does not converge."""
    import lisfem
    from lisfem.solver.surface_driver import refine_level

    kw = dict(PAPER, **SCENE)
    kw.update(scene)
    surface = lis_droplet_tilted_surface(alpha=float(alpha), **kw)
    if low_rank:
        from dataclasses import replace
        surface = replace(surface, metadata=dict(surface.metadata, low_rank_centroids=True))
    from lisfem.solver.options import SolverOptions
    from lisfem.solver.surface_driver import rescue_refined_level

    out, held, skip = [], None, False
    for _ in range(int(levels)):
        t = time.perf_counter()
        if held is None:
            held = lisfem.newton(surface, tol=tol)
        else:
            fine = refine_level(held.scene)
            prev = dict(held.pressures)
            held = lisfem.newton(fine, tol=tol)
            if not held.success:       # from the coarser level's pressures, then as minimize
                held = rescue_refined_level(fine, pressures=prev,
                                            options=SolverOptions.resolve(None, tol=tol))
        if not held.success:
            rec = dict(facets=int(held.scene.n_facets), meridians=False, released=False,
                       message=f"the meridian state: {held.message}")
        else:
            rec = dict(released_level(held, tol=tol, release=release and not skip),
                       meridians=True)
            if release and skip:
                rec["message"] = "not released: a coarser level's release did not converge"
            skip = skip or (release and not rec["released"])   # from the third on: minutes
        rec["seconds"] = time.perf_counter() - t
        out.append(rec)
        if on_level is not None:
            on_level(rec)
        if not held.success:
            break
    return out


def level_bars(records, names=MEASURES + ("energy",), *, order: float = 2.0,
               noise: float = 1e-10) -> tuple:
    """``(best, error, asymptotic)`` of ``names`` over the records' levels
    (:func:`lisfem.accuracy.surface_levels.surface_best_levels`, ``h`` halving per level), on
    the longest run of finest levels of one kind (all released, or all meridian); empty with
    fewer than two."""
    from lisfem.accuracy.surface_levels import surface_best_levels

    run = [r for r in records if r.get("meridians", True) and "measures" in r]
    if len(run) < 2:
        return {}, {}, {}
    lm = [dict({n: r["measures"][n] for n in names if n in r["measures"]},
               **({"energy": r["energy"]} if "energy" in names else {})) for r in run]
    return surface_best_levels(lm, [2 ** k for k in range(len(lm))], order=order, noise=noise)


def axisymmetric_level_plate(*, accuracy: float = 1e-9, resolution: int = 16, **scene) -> tuple:
    """``(best, error, asymptotic)`` of the axisymmetric droplet that the tilted drop is on the
    level plate (:func:`lisfem.lis.lis_droplet` ``("axisymmetric")`` with :data:`SCENE`'s
    gravity and densities and the paper's angles unless ``scene`` overrides them), by
    :func:`lisfem.solve_with_error` to ``accuracy``: ``theta_app`` (radians) as
    :func:`~lisfem.lis.tilted_surface.measure_tilted_surface` measures it (the tangent at the
    triple point of the quadratic through it and the next two cap vertices, second order; the
    axisymmetric scene's own ``theta_app`` is a circle fitted to the whole cap, which gravity
    bends, so not this quantity), ``h``, ``r``, ``a``, ``b`` and ``energy``. The reference of
    the 3D levels at ``alpha = 0``, the 3D force-balance angle included (both converge to the
    cap's angle at the triple line)."""
    from dataclasses import replace

    import numpy as np

    import lisfem
    from lisfem.exact.measure import angle_through_drop, end_tangent
    from lisfem.lis.measure import measure_lis
    from lisfem.mesh.curve_geometry import interface_path

    kw = dict(PAPER, **SCENE)
    kw.update(scene)
    dens = {"droplet": kw.pop("droplet_density"), "oil": kw.pop("oil_density")}
    G = kw.pop("gravity")
    s = lisfem.lis_droplet("axisymmetric", resolution=resolution, **kw)
    s = replace(s, gravity=float(G), bodies=tuple(replace(b, density=float(dens[b.name]))
                                                  for b in s.bodies))

    def measure(sol):
        sc = sol.scene
        V = np.asarray(sc.vertices, float)
        p = interface_path(sc, "wg", sc.landmarks["triple"])
        m = measure_lis(sol)
        return dict(theta_app=float(angle_through_drop(end_tangent(V[p[0]], V[p[1]], V[p[2]]))),
                    h=m.h, r=m.r, a=m.a, b=m.b)

    est = lisfem.solve_with_error(s, accuracy=accuracy, measure=measure)
    if not est.solution.success:
        raise RuntimeError(f"axisymmetric_level_plate: the axisymmetric droplet did not "
                           f"converge: {est.solution.message}")
    names = ("theta_app", "h", "r", "a", "b", "energy")
    return ({n: float(est.best(n)) for n in names}, {n: float(est.error(n)) for n in names},
            {n: bool(est.asymptotic.get(n)) for n in names})
