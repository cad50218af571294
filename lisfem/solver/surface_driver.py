"""The drivers of the surface model: :func:`newton` on the mesh as given and the coarse-to-fine
:func:`minimize` (1->4 refinements, each level started from the refined converged level below).

``lisfem.newton`` and ``lisfem.minimize`` dispatch here when ``scene.model == "surface"``
(:mod:`lisfem.solver.driver`). Every converged result carries the true-minimum check
by the inertia of the bordered KKT matrix (:func:`lisfem.solver.tangential.
negative_eigenvalue_count`): a converged state with negative reduced eigenvalues is a saddle
and is reported as not converged, naming their number. Where the inertia cannot be counted the
eigenvalue nearest 0 (:func:`lisfem.solver.tangential.true_minimum_check`) decides, and a saddle
warns (:class:`~lisfem.solver.status.SaddleWarning`) as in the other models.
"""

from __future__ import annotations

import time
from dataclasses import replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from lisfem.assembly.surface_boundary import surface_problem
from lisfem.runtime.kernels import require_float64
from lisfem.solver import surface_walls, tangential
from lisfem.solver.options import SolverOptions
from lisfem.solver.solution import SurfaceSolution
from lisfem.solver.stability import saddle_message
from lisfem.solver.status import INADMISSIBLE, SolveError, status_message

#: solve-and-flip rounds per level at most (:func:`minimize` with ``equiangulate``)
EQUIANGULATION_ROUNDS = 6


def _solution(prob, out, history, levels, *, min_eig=None, warnings=(), level_solutions=(),
              message=None) -> SurfaceSolution:
    surface = prob.surface.with_vertices(out.coords)
    lin = out.lin
    pressures = {b.name: float(b.pressure) for b in surface.bodies if b.pressure is not None}
    if out.nu_b is not None:
        pressures.update(zip(prob.body_names, map(float, out.nu_b)))
    vols = {} if lin is None else dict(zip(prob.all_body_names, map(float, lin.all_volumes)))
    return SurfaceSolution(
        x=surface.vertices, scene=surface,
        energy=float(lin.energy) if lin is not None else float("nan"),
        success=out.converged, status=out.status,
        message=message or status_message(out.status, out.problems),
        nit=sum(lv["nit"] for lv in levels), history=tuple(history),
        pressures=MappingProxyType(pressures), volumes=MappingProxyType(vols),
        residual=float(out.residual), volume_error=float(out.volume_error),
        levels=tuple(levels), min_reduced_eigenvalue=min_eig, warnings=tuple(warnings),
        kkt=out.kkt, level_solutions=tuple(level_solutions))


def _level(prob, out, seconds, check_stability):
    """The level's record and its true-minimum check (converged levels only): the number of
    negative reduced eigenvalues by inertia (:func:`tangential.negative_eigenvalue_count`); a
    converged state with ``n > 0`` is a saddle and is returned as not converged (status
    INADMISSIBLE, the count in the message). Where the inertia cannot be counted, the
    eigenvalue nearest 0 decides (a saddle warning, as in the other models). Returns
    ``(out, record, min_eig, messages)``."""
    min_eig, neg, msgs = None, None, []
    hint = None if out.converged else getattr(prob, "bunching", lambda c: None)(out.coords)
    if hint:                 # sliding boundary vertices that paired up (surface_boundary)
        out = replace(out, problems=out.problems + (hint,))
    if check_stability and out.converged and out.lin is not None:
        neg = _rowless_negative_count(prob, out)
        if neg is None:
            neg = tangential.negative_eigenvalue_count(prob, out)
        min_eig = tangential.true_minimum_check(prob, out)
        if neg:
            out = replace(out, status=INADMISSIBLE, problems=out.problems + (
                f"a saddle, not a minimum: the reduced Hessian has {neg} negative "
                f"eigenvalue{'s' if neg > 1 else ''} (inertia of the bordered KKT matrix)",))
        elif neg is None:
            msgs.append("the inertia of the reduced Hessian could not be counted; the "
                        "eigenvalue nearest 0 decides")
            if min_eig is None:
                msgs.append("the true-minimum check could not be made (reduced Hessian "
                            "eigenvalue not computed)")
            else:
                text = saddle_message(min_eig, tangential.gauged(prob, out.coords, out.lin),
                                      stacklevel=4)
                if text:
                    msgs.append(text)
    record = dict(facets=prob.nf, vertices=prob.nv, nit=out.nit, residual=float(out.residual),
                  seconds=seconds, min_angle=prob.min_angle_deg(out.coords),
                  min_reduced_eigenvalue=min_eig, negative_eigenvalues=neg,
                  energy=float(out.lin.energy) if out.lin is not None else float("nan"))
    if prob.n_walls:        # the walls' active set and contact forces (surface_walls)
        mu = surface_walls.contact_forces(prob, out.nu_c)
        names = [c.name for c in prob.surface.constraints]
        record["wall_pairs"] = prob.n_walls
        record["wall_forces"] = MappingProxyType({
            (int(v), names[c]): float(mu[i]) for i, (v, c) in
            enumerate(zip(prob.wall_vertex, prob.wall_constraint))
            if (int(v), int(c)) in prob.active_walls})
    return out, record, min_eig, msgs


#: descents from a saddle per solve at most (:func:`escape_saddles`)
SADDLE_ESCAPES = 8
#: the displacement along the negative eigenvector, in units of the mean edge length
SADDLE_STEP = 0.1
#: the dense eigensolver is used up to this many unknowns (sparse Lanczos above)
SADDLE_DENSE_LIMIT = 3000


def _zero_bound(H) -> float:
    """The eigensolver's backward error ``n eps |H|_1`` (Weyl's bound): an eigenvalue of
    ``H`` whose magnitude is below it cannot be told from 0."""
    return H.shape[0] * np.finfo(float).eps * float(abs(H).sum(axis=0).max())


def _rowless_negative_count(prob, out):
    """For a surface without rows or gauge pins and at most :data:`SADDLE_DENSE_LIMIT`
    unknowns: the number of the Hessian's eigenvalues below ``-n eps |H|_1`` (LAPACK), else
    None. The inertia of SuperLU's pivots counts an exactly zero eigenvalue (a vertex inside a
    planar patch moving in its plane, cat.fe's quads) by the sign of its round-off, so it
    would call such a degenerate minimum a saddle; the eigenvalues tell them apart."""
    if len(prob.targets) or prob.m or out.lin is None:
        return None
    H = out.lin.hess
    if H.shape[0] > SADDLE_DENSE_LIMIT or len(prob.gauge_pins(out.coords)):
        return None
    w = np.linalg.eigvalsh(H.toarray())
    return int(np.count_nonzero(w < -_zero_bound(H)))


#: eigenvalues within this fraction of the smallest one's magnitude count as one eigenspace (far
#: above the round-off splitting of a symmetric mesh's degenerate pairs, far below real gaps)
SADDLE_CLUSTER = 1e-6


def _most_negative_mode(H):
    """``(lam, v)``: the smallest eigenvalue of the symmetric matrix ``H`` and a unit vector
    of its eigenspace (LAPACK up to :data:`SADDLE_DENSE_LIMIT` unknowns, ARPACK's Lanczos
    above; ``(nan, None)`` where Lanczos does not converge).

    A symmetric mesh (cat.fe's six-fold rings) has degenerate eigenvalues, whose eigenvectors
    LAPACK returns in a basis that round-off chooses; so the vector is a fixed one (seeded
    pseudo-random numbers) projected onto the eigenvalues within :data:`SADDLE_CLUSTER` of the
    smallest, and its sign makes its largest entry positive: the same direction whatever the
    last digits (for the dense solver)."""
    n = H.shape[0]
    if n <= SADDLE_DENSE_LIMIT:
        w, V = np.linalg.eigh(H.toarray())
        near = w <= w[0] + SADDLE_CLUSTER * abs(w[0])
        B = V[:, near]
        u = np.random.default_rng(20261224).standard_normal(n)
        v = B @ (B.T @ u)
        v /= np.linalg.norm(v)
        if v[np.argmax(np.abs(v))] < 0:
            v = -v
        return float(w[0]), v
    from scipy.sparse.linalg import ArpackError, eigsh
    try:
        w, V = eigsh(H.tocsc(), k=1, which="SA")
    except ArpackError:              # no eigenvalue: no descent (the inertia test decides)
        return float("nan"), None
    return float(w[0]), V[:, 0]


def escape_saddles(prob, out, opts, history, level=0, **run_kw):
    """Descend from a saddle: a converged state of a surface **without rows** (no volume, no
    level set, no gauge pin: cat.fe's zero-pressure catenoid) whose Hessian has a negative
    eigenvalue (its smallest, computed by :func:`_most_negative_mode`, not only counted) is
    displaced along that eigenvalue's eigenvector (an eigenvalue within the eigensolver's
    backward error ``n eps |H|_1`` of 0 is a zero, not a descent), by :data:`SADDLE_STEP`
    times the mean edge length at the vertex that moves most (the sign that lowers the energy
    by more than 1e-10 relative, else the vector's own: a mirror-symmetric saddle), and solved
    again; at most :data:`SADDLE_ESCAPES` times. A symmetric start (the file's rings and quads)
    converges to a symmetric stationary state, which on these meshes can be a saddle (the
    triangulation twists to lower energy, as Surface Evolver's cat.fe says of its ``gogo2``).
    A saddle that remains (the descents used up, or a descent that ends no lower) is returned
    as not converged (status INADMISSIBLE, the eigenvalue named); a descent whose solve fails is
    returned as that failure. Surfaces with rows are returned unchanged (their saddles are
    reported by the inertia test as before)."""
    if len(prob.targets) or prob.m or not out.converged or out.lin is None:
        return out
    if len(prob.gauge_pins(out.coords)):
        return out
    for k in range(SADDLE_ESCAPES + 1):
        H = out.lin.hess
        lam, v = _most_negative_mode(H)
        # the eigensolver's backward error: |lam| below n eps |H|_1 is a zero eigenvalue (a
        # vertex inside a planar patch moves in its plane at no cost), not a descent
        if not lam < -_zero_bound(H):
            return out
        if k == SADDLE_ESCAPES:
            break
        h = prob.mean_edge_length(out.coords)
        big = float(prob.step_lengths(v, out.coords).max())
        X0 = prob.pack(out.coords)
        trials = [prob.unpack(X0 + sg * SADDLE_STEP * h / big * v, out.coords) for sg in (1, -1)]
        e_plus, e_minus = (prob.values(c)[0] for c in trials)
        # the lower side; a difference within round-off of the energy (a mirror-symmetric
        # saddle) keeps the vector's own sign, so the last digits do not choose
        start = trials[1] if e_minus < e_plus - 1e-10 * abs(e_plus) else trials[0]
        nxt = tangential.run(prob, start, None, options=opts, history=history, level=level,
                             **run_kw)
        nxt = replace(nxt, nit=out.nit + nxt.nit)
        if not nxt.converged:
            return nxt
        if not nxt.lin.energy < out.lin.energy:
            break
        out = nxt
    return replace(out, status=INADMISSIBLE, problems=out.problems + (
        f"a saddle, not a minimum: the Hessian's smallest eigenvalue is {lam:.3e} (after "
        f"{k} descent{'s' if k != 1 else ''} from saddles)",))


def stage_surface(surface, spec):
    """The surface of one continuation stage: ``spec`` is a sequence of constraints (they
    replace ``surface.constraints``) or a mapping of :class:`~lisfem.model.surface.Surface`
    fields to replace (e.g. ``{"constraints": (...), "gravity": 0.25}``: a drop's angle and
    gravity). Raises ValueError naming a field the surface does not have."""
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - set(surface.__dataclass_fields__))
        if unknown:
            raise ValueError(f"a continuation stage names {', '.join(map(repr, unknown))}, "
                             f"which {'is' if len(unknown) == 1 else 'are'} not a field of "
                             "Surface")
        return replace(surface, **dict(spec))
    return replace(surface, constraints=tuple(spec))


def _raise_if(throw, sol):
    if throw and not sol.success:
        raise SolveError(f"{sol.message} (level {len(sol.levels)}, {sol.scene.n_facets} facets, "
                         f"residual {sol.residual:.3e}, volume error {sol.volume_error:.3e})")
    return sol


def newton(surface, *, options: SolverOptions | None = None, pressures: Mapping | None = None,
           throw: bool = False, tangential_shift: bool = True, mu0: float = 1.0,
           tol: float | None = None, vol_rtol: float | None = None, max_iter: int | None = None,
           check_stability: bool | None = None) -> SurfaceSolution:
    """Newton/KKT on the surface's mesh as given (no refinement).

    Parameters
    ----------
    surface : Surface
        The problem and its mesh.
    options : SolverOptions, optional
        ``tol``, ``vol_rtol``, ``max_iter``, ``check_stability`` (``spacing`` has no meaning for
        surfaces and is ignored).
    pressures : mapping, optional
        Body name -> starting pressure; otherwise least squares.
    throw : bool, default False
        Raise :class:`SolveError` instead of returning a failed result.
    tangential_shift : bool, default True
        The vanishing tangential shift ``mu_k T`` (:mod:`lisfem.solver.tangential`).
    mu0 : float, default 1.0
        Its size at a residual of 1, in units of the facet tension.
    tol, vol_rtol, max_iter, check_stability : optional
        Override the fields of ``options``.

    Returns
    -------
    SurfaceSolution

    Raises
    ------
    SolveError
        With ``throw=True``, when the iterations do not converge.
    NotImplementedError
        The surface uses constraints (not yet implemented for surfaces).
    """
    require_float64()
    opts = SolverOptions.resolve(options, tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                 check_stability=check_stability)
    prob = surface_problem(surface)
    nu = None if pressures is None else np.array([pressures[b] for b in prob.body_names])
    history: list = []
    t0 = time.perf_counter()
    prob, out = surface_walls.run(surface, surface.vertices, nu, options=opts, history=history,
                                  tangential_shift=tangential_shift, mu0=mu0)
    if opts.check_stability:
        out = escape_saddles(prob, out, opts, history, tangential_shift=tangential_shift,
                             mu0=mu0)
    out, record, min_eig, msgs = _level(prob, out, time.perf_counter() - t0, opts.check_stability)
    return _raise_if(throw, _solution(prob, out, history, [record], min_eig=min_eig,
                                      warnings=msgs))


def refine_level(surface):
    """The next level's mesh: ``surface.metadata["refine"](surface)`` where a builder set it
    (e.g. :func:`lisfem.lis.droplet_surface.refine_meridians`, which updates a constraint with
    the mesh), else :func:`lisfem.mesh.triangles.refine` (1->4)."""
    from lisfem.mesh.triangles import refine
    return (surface.metadata.get("refine") or refine)(surface)


def _flipped_start_retry(start, nu, opts, history, level, **run_kw):
    """A refined level whose solve failed, solved again from its start mesh equiangulated first
    (:func:`lisfem.mesh.triangles.equiangulate` on the refined mesh, before any Newton step), or
    None when that mesh flips no edge. Returns ``(problem, result, flips)``.

    Why: a 1->4 refinement of an equilibrium need not be Delaunay, and the thin facets it holds
    can collapse during the Newton solve, which then stalls (Surface Evolver's mound.fe at a
    75 degree contact angle: at the second refinement a free vertex next to a corner of the
    file's square contact line ran onto a contact-line vertex, smallest facet angle 4e-13
    degrees, residual stuck at 1.4e-2; the refined mesh flips 16 edges, and from there Newton
    converges in 18 iterations). Flipping the failed state does not help: its collapsed facets
    are already Delaunay-compatible. Only failing levels are retried, so a level that converges
    stays the plain refinement of the one below."""
    from lisfem.mesh.triangles import equiangulate as flip
    flipped, count = flip(start)
    if not count:
        return None
    prob, out = surface_walls.run(flipped, flipped.vertices, nu, options=opts, history=history,
                                  level=level, **run_kw)
    return prob, out, count


def _equiangulation_rounds(prob, out, nu, opts, history, level, **run_kw):
    """Edge flips towards Delaunay (:func:`lisfem.mesh.triangles.equiangulate`) of the solved
    state, then a new solve, until none flips (at most :data:`EQUIANGULATION_ROUNDS` rounds;
    also after a failed solve: the flips repair thin facets, docs/surface-model.md table 1c).
    A round whose solve fails where the mesh before it had converged is undone: the converged
    mesh and state are kept and the rounds end (the pinned drop at 20 deg, 6,144 facets:
    converged in 9 iterations, then 8 flips next to the pinned line and a solve that collapsed
    a facet; docs/forces.md). Returns ``(problem, result, iterations, flips)``, the iterations
    including an undone round's."""
    from lisfem.mesh.triangles import equiangulate as flip
    nit = flips = 0
    for _ in range(EQUIANGULATION_ROUNDS):
        flipped, count = flip(prob.surface.with_vertices(out.coords))
        if not count:
            break
        kept = (prob, out) if out.converged else None
        prob, out = surface_walls.run(flipped, flipped.vertices,
                                      out.nu_b if out.converged else nu, options=opts,
                                      history=history, level=level, **run_kw)
        nit += out.nit
        if kept is not None and not out.converged:
            prob, out = kept
            break
        flips += count
    return prob, out, nit, flips


def _retry_flipped_start(prob, out, start, nu, opts, history, level, **run_kw):
    """A failed refined level ``(prob, out)`` replaced by :func:`_flipped_start_retry` from its
    start mesh ``start`` where that converges (else kept). Returns ``(problem, result,
    iterations of the retry, flips of the start: 0 when not replaced)``."""
    again = _flipped_start_retry(start, nu, opts, history, level, **run_kw)
    if again is None:
        return prob, out, 0, 0
    if again[1].converged:
        return again[0], again[1], again[1].nit, again[2]
    return prob, out, again[1].nit, 0


def rescue_refined_level(surface, *, pressures: Mapping | None = None,
                         options: SolverOptions | None = None) -> SurfaceSolution:
    """Newton on a refined level's mesh ``surface`` as :func:`newton`, and where that fails,
    what :func:`minimize` does to rescue a failing refined level: the failed state
    equiangulated and solved again (:func:`_equiangulation_rounds`), then the start mesh
    equiangulated and solved (:func:`_flipped_start_retry`). A level that converges at once
    stays the plain mesh (no flip), as the accuracy loop's finer levels need
    (:mod:`lisfem.accuracy.surface_levels`). ``levels[0]["flips"]`` counts the edges flipped
    (``flipped_start`` those of a start that converged); ``levels[0]["rescued"]`` is True when
    the first solve failed."""
    require_float64()
    opts = SolverOptions.resolve(options)
    prob = surface_problem(surface)
    nu = None if pressures is None else np.array([pressures[b] for b in prob.body_names])
    history: list = []
    t0 = time.perf_counter()
    prob, out = surface_walls.run(surface, surface.vertices, nu, options=opts, history=history)
    nit, flips, retried, failed = out.nit, 0, 0, not out.converged
    if failed:
        prob, out, more, flips = _equiangulation_rounds(prob, out, nu, opts, history, 0)
        nit += more
    if not out.converged:
        prob, out, more, retried = _retry_flipped_start(prob, out, surface, nu, opts,
                                                        history, 0)
        nit, flips = nit + more, flips + retried
    if opts.check_stability:
        before = out.nit
        out = escape_saddles(prob, out, opts, history)
        nit += out.nit - before
    out = replace(out, nit=nit)
    out, record, min_eig, msgs = _level(prob, out, time.perf_counter() - t0, opts.check_stability)
    record.update(flips=flips, rescued=failed)
    if retried:
        record["flipped_start"] = retried
    return _solution(prob, out, history, [record], min_eig=min_eig, warnings=msgs)


def minimize(surface, *, options: SolverOptions | None = None, refinements: int | None = None,
             pressures: Mapping | None = None, throw: bool = False,
             equiangulate: bool | None = None,
             tangential_shift: bool = True, mu0: float = 1.0, tol: float | None = None,
             vol_rtol: float | None = None, max_iter: int | None = None,
             check_stability: bool | None = None, continuation=None) -> SurfaceSolution:
    """Coarse to fine on a surface: solve the given mesh, refine it 1->4
    (:func:`refine_level`: :func:`lisfem.mesh.triangles.refine` unless the surface's metadata
    names its own), solve again from the refined equilibrium (and its
    pressures), ``refinements`` times; after each solve, equiangulation and a new solve until
    no edge flips. A level that fails ends the schedule (reported, with the
    levels that converged in ``level_solutions``).

    Parameters
    ----------
    surface : Surface
        The problem and its coarsest mesh (a crude start shape: coarse to fine is what makes it
        converge, docs/surface-model.md table 1).
    options : SolverOptions, optional
        As in :func:`newton`.
    refinements : int, optional
        1->4 refinements after the first solve; default ``surface.metadata["refinements"]``
        (set by the builders, e.g. ``free_bubble("surface")``), else 0.
    equiangulate : bool, optional
        Default ``surface.metadata.get("equiangulate", True)`` (a builder whose meshes must keep
        their refined topology sets False: the 3D LIS droplet with its contact lines held,
        docs/surface-model.md "Free vertices on four levels"). After each level's solve (converged or not), flip edges towards Delaunay
        (:func:`lisfem.mesh.triangles.equiangulate`, Surface Evolver's ``u``) and solve again,
        until no edge flips (at most :data:`EQUIANGULATION_ROUNDS` rounds); the flips are
        recorded per level (``levels[k]["flips"]``: a level that flipped is no longer the
        refined mesh of the one before). A refined level whose solve fails is solved once more
        from its start mesh equiangulated (:func:`_flipped_start_retry`; the flips in
        ``levels[k]["flipped_start"]``).
    pressures, throw, tangential_shift, mu0, tol, vol_rtol, max_iter, check_stability
        As in :func:`newton`.
    continuation : sequence of (label, constraints or mapping), optional
        Stages solved on the coarsest mesh before the surface's own problem, each from the
        previous stage's equilibrium, with ``surface.constraints`` replaced by ``constraints``,
        or the fields a mapping names replaced (:func:`stage_surface`; e.g. ``gravity``)
        (e.g. a drop's contact angle from 90 degrees towards its own, in steps: a coarse start
        far from the answer can end at another stationary point, docs/surface-model.md
        Table 6 item 7); default ``surface.metadata["continuation"]`` (set by
        ``sessile_drop("surface")``), else none. A stage that does not converge ends the
        solve (reported, naming the stage). ``levels[0]["continuation"]`` lists the stages'
        labels and iterations.

    Returns
    -------
    SurfaceSolution
        The finest level reached; ``levels`` and ``level_solutions`` hold every level. The
        true-minimum check is made on each converged level.

    Raises
    ------
    SolveError
        With ``throw=True``, when a level does not converge.
    ValueError
        A negative ``refinements``.
    """
    require_float64()
    opts = SolverOptions.resolve(options, tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                 check_stability=check_stability)
    k = int(surface.metadata.get("refinements", 0) if refinements is None else refinements)
    if equiangulate is None:
        equiangulate = bool(surface.metadata.get("equiangulate", True))
    if k < 0:
        raise ValueError(f"refinements must be >= 0, not {k}")
    history: list = []
    levels: list = []
    sols: list = []
    current = surface
    nu = None
    out = None
    prob = surface_problem(current)
    if pressures is not None:
        nu = np.array([pressures[b] for b in prob.body_names], dtype=float)
    stages = tuple(surface.metadata.get("continuation", ()) if continuation is None
                   else continuation)
    for lv in range(k + 1):
        if lv:
            current = refine_level(prob.surface.with_vertices(out.coords))
            prob = surface_problem(current)
        start, t0 = len(history), time.perf_counter()
        x0, done, pre, stage_failed = current.vertices, [], 0, False
        for label, cons in (stages if lv == 0 else ()):
            _, sout = surface_walls.run(stage_surface(current, cons), x0, nu,
                                        options=opts, history=history, level=lv,
                                        tangential_shift=tangential_shift, mu0=mu0)
            done.append((str(label), sout.nit))
            pre += sout.nit
            if not sout.converged:
                out = replace(sout, problems=sout.problems + (
                    f"at the continuation stage {label!s} on the coarsest mesh",))
                stage_failed = True
                break
            x0, nu = sout.coords, sout.nu_b
        else:
            prob, out = surface_walls.run(current, x0, nu, options=opts, history=history,
                                          level=lv, tangential_shift=tangential_shift, mu0=mu0)
        nit, flips, retried = out.nit + pre, 0, 0
        if equiangulate and not stage_failed:
            prob, out, more, flips = _equiangulation_rounds(
                prob, out, nu, opts, history, lv, tangential_shift=tangential_shift, mu0=mu0)
            nit += more
        if lv and equiangulate and not stage_failed and not out.converged:
            prob, out, more, retried = _retry_flipped_start(
                prob, out, current, nu, opts, history, lv,
                tangential_shift=tangential_shift, mu0=mu0)
            nit, flips = nit + more, flips + retried
        if opts.check_stability and not stage_failed:
            before = out.nit
            out = escape_saddles(prob, out, opts, history, level=lv,
                                 tangential_shift=tangential_shift, mu0=mu0)
            nit += out.nit - before
        out = replace(out, nit=nit)
        out, record, min_eig, msgs = _level(prob, out, time.perf_counter() - t0,
                                            opts.check_stability)
        record["flips"] = flips
        if retried:
            record["flipped_start"] = retried
        if done:
            record["continuation"] = tuple(done)
        levels.append(record)
        sols.append(_solution(prob, out, history[start:], [record], min_eig=min_eig,
                              warnings=msgs))
        if not out.converged:
            break
        nu = out.nu_b
    last = sols[-1]
    message = last.message
    if not last.success and len(levels) > 1:
        message += f" (level {len(levels) - 1} of {k}, {prob.nf} facets)"
    return _raise_if(throw, _solution(prob, out, history, levels,
                                      min_eig=last.min_reduced_eigenvalue,
                                      warnings=last.warnings, level_solutions=sols,
                                      message=message))


__all__ = ["newton", "minimize", "escape_saddles", "stage_surface", "refine_level",
           "rescue_refined_level"]
