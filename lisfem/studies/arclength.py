"""Pseudo-arclength continuation in (state, parameter), and folds located on the branch.

A natural-parameter sweep solves at each value of the parameter; at a fold (a largest volume, a
pendant drop about to detach) the branch turns back and no equilibrium exists beyond it. Here
the unknowns are the state ``y = (X, nu)`` (free coordinates and every multiplier: volumes, level
sets, the equal-edge rows of :class:`lisfem.solver.equal_edges.EqualEdges`) *and* the parameter
``lam``. The equations are the KKT conditions ``G(y, lam) = 0``

    grad E - J_V^T nu_V - J_c^T nu_c = 0,    V(X) - V_target(lam) = 0,    c(X) = 0

plus one arclength condition ``<t, (y, lam) - (y_p, lam_p)>_w = 0`` on the hyperplane through
the predictor ``(y_p, lam_p) = (y, lam) + ds t`` normal to the unit tangent ``t`` (Keller's
pseudo-arclength; the inner product ``w`` weighs the coordinates by ``1/n`` and the parameter by
``1/scale^2``, multipliers not at all). The bordered Jacobian ``[[G_y, G_lam], [t^T w, ...]]`` is
regular at a fold, where ``G_y`` is singular, so the branch is followed through it. ``G_lam``
is exact when only body targets change (``-dV_target/dlam``) and a central difference of
freshly built scenes otherwise (a tension, a contact angle, the Bond number).

Steps adapt: a corrector that needs more than 4 Newton iterations or fails halves ``ds``, one
that needs at most 2 grows it by 1.5. Each point records the smallest eigenvalue of the reduced
Hessian (:func:`lisfem.solver.stability.reduced_min_eigenvalue`, at fixed volume). A fold (the
parameter turning back, where that eigenvalue changes sign) is located by the secant method on
the eigenvalue as a function of arclength (each iterate a corrected branch point): "Newton on
the zero eigenvalue". :func:`fold_levels` repeats the location on coarser meshes (``N/4, N/2,
N``) and reports the fold's value with its Richardson error estimate
(:func:`lisfem.accuracy.best_estimate`). Scenes with walls (one-sided constraints) are
followed with the walls inactive (a vertex a wall held at the start is not held along the
branch; none is for a pendant drop), and every branch point is checked for admissibility: one
through a wall is a failed row with the reason, never a success.

The KKT conditions at each branch point are a :class:`lisfem.solver.kkt_point.KKTPoint` (its
linearisation, Lagrangian gradient, least-squares multipliers at the start, reduced-Hessian
eigenvalue); the continuation's own matrix (the KKT Jacobian bordered by ``G_lam`` and the
arclength row) is factored by scipy's sparse LU (``splu``): small meshes, a few dozen unknowns
per interface; no hand-written solver.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from lisfem.solver.kkt_point import KKTPoint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Fold:
    """A fold of the branch: the parameter's turning value, with its error estimate.

    value      the parameter at the fold (best estimate, coarse to fine)
    error      estimated error of ``value``
    levels     the fold's value at each mesh level, coarse to fine (edges per interface in
               ``edges``)
    energy, pressures   at the fold on the finest level
    """

    parameter: str
    value: float
    error: float
    levels: tuple = ()
    edges: tuple = ()
    energy: float = math.nan
    pressures: dict = field(default_factory=dict)


class BranchNorms:
    """The arclength's norms, shared by the chain's and the surface's branch systems (each with
    ``n`` unknowns, ``nb`` bodies, ``m`` level-set rows and ``lam_scale``): :meth:`weights` of
    ``(y, lam)`` in the arclength (the coordinates averaged, the parameter over its range;
    multipliers not counted) and the residual's :meth:`scale` (the largest gradient entry)."""

    def weights(self):
        w = np.zeros(self.n + self.nb + self.m + 1)
        w[:self.n] = 1.0 / max(self.n, 1)
        w[-1] = 1.0 / self.lam_scale ** 2
        return w

    def scale(self, lin):
        g = np.abs(lin.grad).max() if lin.grad.size else 1.0
        return max(g, 1e-300)


class _Branch(BranchNorms):
    """The KKT system of one mesh (topology fixed) as a function of ``(y, lam)``."""

    def __init__(self, first_solution, scene_at, lam0, lam_scale, targets_only):
        from lisfem.assembly.problem import Problem
        from lisfem.solver.equal_edges import EqualEdges
        self.scene0 = first_solution.scene
        self.scene_at = scene_at
        self.targets_only = targets_only
        self.lam_scale = lam_scale
        self._probs = {}
        self.prob = Problem(self.scene0)
        self.eq = EqualEdges(self.prob)
        self.n = self.prob.n
        self.nb = len(self.prob.targets)
        self.m = self.prob.m + self.eq.k
        if self.prob.n_walls:
            log.info("arclength: walls are treated as inactive unless they hold a vertex")

    def problem(self, lam):
        from lisfem.assembly.problem import Problem
        if self.targets_only:
            return self.prob
        key = float(lam)
        if key not in self._probs:
            if len(self._probs) > 8:
                self._probs.clear()
            self._probs[key] = Problem(self.scene_at(lam).with_state(self.scene0.state))
        return self._probs[key]

    def targets(self, lam):
        return np.array([b.target for b in self.scene_at(lam).bodies if b.pressure is None])

    def point(self, y, lam):
        """The :class:`lisfem.solver.kkt_point.KKTPoint` of the branch unknowns ``y = (X, nu_b,
        nu_c)`` at ``lam``."""
        n, nb = self.n, self.nb
        prob = self.problem(lam)
        C = prob.unpack(y[:n], base=self.scene0.state)
        return KKTPoint(prob, C, equal_edges=self.eq, nu_b=y[n:n + nb], nu_c=y[n + nb:])

    def residual(self, y, lam):
        """``(G, point)``: the KKT residual ``[grad L; V - V_target(lam); c]`` at ``(y, lam)``
        and its :class:`~lisfem.solver.kkt_point.KKTPoint`."""
        pt = self.point(y, lam)
        lin = pt.lin
        r2 = lin.volumes - self.targets(lam)
        return np.concatenate([pt.lagrangian_gradient(), r2, lin.cons]), pt

    def jac_y(self, lin):
        A = sp.vstack([sp.csr_matrix(lin.volume_jac), lin.cons_jac.tocsr()])
        k = A.shape[0]
        return sp.bmat([[lin.hess.tocsr(), -A.T], [A, sp.csr_matrix((k, k))]], format="csc")

    def g_lam(self, y, lam):
        if self.targets_only:
            h = 1e-6 * self.lam_scale
            dt = (self.targets(lam + h) - self.targets(lam - h)) / (2 * h)
            out = np.zeros(self.n + self.nb + self.m)
            out[self.n:self.n + self.nb] = -dt
            return out
        h = 1e-5 * self.lam_scale
        rp, _ = self.residual(y, lam + h)
        rm, _ = self.residual(y, lam - h)
        return (rp - rm) / (2 * h)



@dataclass
class BranchPoint:
    """One point of a followed branch: the state ``y``, the parameter ``lam``, the unit tangent
    ``t`` in ``(y, lam)``, the linearisation ``lin``, the smallest reduced eigenvalue and the
    corrector's Newton iterations (the chain's and the surface's branches alike)."""
    y: np.ndarray
    lam: float
    t: np.ndarray          # unit tangent (y, lam)
    lin: object
    min_eig: float | None
    nit: int = 0


def _bordered(br, lin, y, lam, t, w):
    J = br.jac_y(lin)
    gl = br.g_lam(y, lam)
    row = (t * w)
    return sp.bmat([[J, sp.csc_matrix(gl[:, None])],
                    [sp.csr_matrix(row[None, :-1]), sp.csr_matrix([[row[-1]]])]], format="csc")


def _tangent(br, lin, y, lam, t_prev, w):
    K = _bordered(br, lin, y, lam, t_prev, w)
    rhs = np.zeros(K.shape[0])
    rhs[-1] = 1.0
    t = spla.splu(K).solve(rhs)
    t /= math.sqrt(float(np.sum(w * t * t)))
    if np.sum(w * t * t_prev) < 0:
        t = -t
    return t


def _correct(br, y, lam, t, w, tol, max_iter=8):
    """Newton on ``G = 0`` with ``(y, lam)`` kept on the hyperplane through the given
    predictor normal to ``t``. Returns ``(y, lam, point, nit)`` (``point``: the
    :class:`~lisfem.solver.kkt_point.KKTPoint` there) or None."""
    y0, lam0 = y.copy(), lam
    for it in range(1, max_iter + 1):
        r, pt = br.residual(y, lam)
        K = _bordered(br, pt.lin, y, lam, t, w)
        z = np.concatenate([y - y0, [lam - lam0]])
        rhs = -np.concatenate([r, [np.sum(w * t * z)]])
        try:
            d = spla.splu(K).solve(rhs)
        except RuntimeError:        # singular
            return None
        if not np.all(np.isfinite(d)):
            return None
        y, lam = y + d[:-1], lam + d[-1]
        step = math.sqrt(float(np.sum(w * d * d)))
        if step < tol:
            r, pt = br.residual(y, lam)
            lin = pt.lin
            if np.abs(r[:br.n]).max() <= 1e-8 * br.scale(lin) and (
                    not br.nb or np.abs(r[br.n:br.n + br.nb]).max()
                    <= 1e-10 * max(1.0, np.abs(lin.volumes).max())):
                return y, lam, pt, it
        if step > 1e3:
            return None
    return None


def _start_point(br, sol, lam, direction):
    """The branch point of a converged Solution, with multipliers by least squares and the
    tangent pointing towards increasing ``lam`` times ``direction``."""
    prob = br.prob
    X = prob.pack(sol.scene.state)
    ls = KKTPoint(prob, sol.scene.state, equal_edges=br.eq)     # least-squares multipliers
    y = np.concatenate([X, ls.nu_b, ls.nu_c])
    _, pt = br.residual(y, lam)
    lin = pt.lin
    w = br.weights()
    # the initial tangent: G_y dy = -G_lam with dlam = 1
    J = br.jac_y(lin)
    dy = spla.splu(J).solve(-br.g_lam(y, lam))
    t = np.concatenate([dy, [1.0]]) * direction
    t /= math.sqrt(float(np.sum(w * t * t)))
    return BranchPoint(y, lam, t, lin, pt.min_eigenvalue)


def follow(first_solution, scene_at, start, stop, *, targets_only=False, ds=None,
           max_steps=200, tol=1e-11, ds_min=None, ds_max=None, on_point=None, branch=None):
    """Follow the branch from ``first_solution`` (converged at ``start``) towards ``stop``.

    ``scene_at(lam)``: the scene at parameter ``lam`` (data only; the mesh is taken from the
    first solution). Returns ``(points, folds, br)``: the branch points (objects with ``y``,
    ``lam``, ``t``, ``lin``, ``min_eig``), the located folds (``(lam, point)``, by
    :func:`locate_fold`), and the branch's system. The walk stops when the parameter leaves
    the interval between ``start`` and ``stop``, after ``max_steps`` steps, or when a step
    cannot be made (``ds`` below ``ds_min``). ``on_point(point, br)`` is called with every
    branch point as soon as it is found. ``branch``: another model's system with the same
    interface and a ``start_point(solution, lam, direction)`` (the surface model's,
    :class:`lisfem.studies.surface_arclength.SurfaceBranch`), used instead of the chain's.
    """
    scale = abs(stop - start) or 1.0
    br = branch if branch is not None else _Branch(first_solution, scene_at, start, scale,
                                                   targets_only)
    w = br.weights()
    direction = 1.0 if stop >= start else -1.0
    p = (br.start_point(first_solution, start, direction) if branch is not None
         else _start_point(br, first_solution, start, direction))
    ds = 0.05 if ds is None else ds
    ds_min = 1e-6 if ds_min is None else ds_min
    ds_max = 0.25 if ds_max is None else ds_max
    pts, folds = [p], []
    lo, hi = min(start, stop), max(start, stop)
    if on_point:
        on_point(p, br)
    for _ in range(max_steps):
        got = _correct(br, p.y + ds * p.t[:-1], p.lam + ds * p.t[-1], p.t, w, tol)
        if got is None:
            ds /= 2
            if ds < ds_min:
                log.warning("arclength: step below %g at %g; stopping", ds_min, p.lam)
                break
            continue
        y, lam, pt, nit = got
        t = _tangent(br, pt.lin, y, lam, p.t, w)
        q = BranchPoint(y, lam, t, pt.lin, pt.min_eigenvalue, nit)
        if p.t[-1] * t[-1] < 0 or (p.min_eig is not None and q.min_eig is not None
                                   and p.min_eig * q.min_eig < 0):
            f = locate_fold(br, p, q, w, tol)
            if f is not None:
                folds.append(f)
        pts.append(q)
        if on_point:
            on_point(q, br)
        p = q
        if nit <= 2:
            ds = min(1.5 * ds, ds_max)
        elif nit > 4:
            ds /= 2
        if not lo - 1e-12 * scale <= lam <= hi + 1e-12 * scale:
            break
    return pts, folds, br


def locate_fold(br, p, q, w, tol, max_iter=30):
    """The fold between branch points ``p`` and ``q`` (where the reduced Hessian's smallest
    eigenvalue changes sign): the secant method on that eigenvalue as a function of the
    arclength from ``p`` (each iterate corrected onto the branch from ``p`` along ``p.t``).
    Returns ``(lam, point)`` or None."""
    if p.min_eig is None or q.min_eig is None or p.min_eig * q.min_eig > 0:
        return None
    z = np.concatenate([q.y - p.y, [q.lam - p.lam]])
    s1 = float(np.sum(w * p.t * z))
    a, fa, b, fb = 0.0, p.min_eig, s1, q.min_eig
    best = q
    for _ in range(max_iter):
        # regula falsi with the Illinois modification (keeps the bracket)
        s = b - fb * (b - a) / (fb - fa)
        got = _correct(br, p.y + s * p.t[:-1], p.lam + s * p.t[-1], p.t, w, tol)
        if got is None:
            return None
        y, lam, pt, _ = got
        e = pt.min_eigenvalue
        if e is None:
            return None
        best = BranchPoint(y, lam, p.t, pt.lin, e)
        if e * fb < 0:
            a, fa = b, fb
        else:
            fa /= 2
        b, fb = s, e
        if abs(b - a) < 1e-10 * max(abs(s1), 1e-300):
            break
    return best.lam, best


def _level_runs(builder, parameter, start, stop, fixed, levels, max_steps, ds, continue_from,
                _targets_only, on_finest=None):
    """One :func:`follow` per mesh level (coarse to fine, halving the builder's resolution);
    ``on_finest(br, point, edges)`` is called with each branch point of the finest level as
    soon as it is found."""
    from lisfem.mesh.resampling import chain_edge_counts, resample
    from lisfem.model.validation import InputError
    from lisfem.solver.continuation import same_fixed_vertices
    from lisfem.solver.driver import minimize
    fresh0 = builder(**fixed, **{parameter: start})
    counts = chain_edge_counts(fresh0)
    other = builder(**fixed, **{parameter: stop})
    targets_only = _targets_only(fresh0, other)
    runs = []
    for k in range(levels - 1, -1, -1):
        c = [max(2, n // 2 ** k) for n in counts]
        scene = resample(fresh0, c) if k else fresh0
        sol = minimize(scene, refine_levels=True)
        if not sol.success:
            raise RuntimeError(f"arclength: the first point {parameter} = {start!r} did not "
                               f"converge on {c} edges: {sol.message}")

        def scene_at(lam, _mesh=sol.scene):
            fresh = builder(**fixed, **{parameter: lam})
            out = continue_from(_mesh, fresh)
            if out is None and _mesh.model == fresh.model and not same_fixed_vertices(
                    _mesh, fresh):
                raise InputError(f"arclength: {parameter} moves fixed vertices (a PARAMETER in "
                                 f"their coordinates): a branch needs one mesh and shape "
                                 f"continued in the parameter; sweep it without --arclength")
            if out is None:
                raise ValueError(f"the scene at {parameter} = {lam!r} is not the same kind of "
                                 f"problem as at {start!r}: it cannot be continued")
            return out

        finest = on_finest is not None and k == 0
        pts, folds, br = follow(
            sol, scene_at, start, stop, targets_only=targets_only, max_steps=max_steps, ds=ds,
            on_point=(lambda pt, br, _c=c: on_finest(br, pt, _c)) if finest else None)
        runs.append((c, pts, folds, br))
    return runs


def _point_row(parameter, br, pt, edges):
    """One branch point's row. The branch is followed with the walls inactive (a vertex a wall
    held at the start is not held along the branch), so every point is checked for
    admissibility: a point with a vertex through a wall, crossing edges or a negative radius is
    a failed row with the reason, never a success."""
    from lisfem.solver.admissibility import admissibility
    from lisfem.solver.solution import pressures_of
    n, nb = br.n, br.nb
    state = br.prob.unpack(pt.y[:n], base=br.scene0.state)
    problems = admissibility(br.scene0.with_state(state))
    row = {parameter: float(pt.lam), "success": not problems,
           "message": "arclength point" if not problems else
           "arclength point, inadmissible: " + "; ".join(problems),
           "start": "arclength", "edges": int(max(edges)), "nit": int(pt.nit),
           "energy": float(pt.lin.energy)}
    for name, p in dict(pressures_of(br.prob, pt.y[n:n + nb])).items():
        row[f"pressure_{name}"] = float(p)
    row["min_eigenvalue"] = pt.min_eig
    row["dparameter_ds"] = float(pt.t[-1])
    return row


def sweep_arclength(builder, parameter, values, *, continue_from, targets_only, result,
                    fixed=None, levels=3, max_steps=200, ds=None, csv=None, settings=None):
    """``lisfem.sweep(..., method="arclength")``: the branch from ``values[0]`` towards
    ``values[-1]`` by pseudo-arclength continuation (see the module docstring), one row per
    branch point on the builder's mesh, and the folds with their value and error (the fold
    located on ``levels`` meshes, ``N/2^(levels-1)`` to ``N``, then
    :func:`lisfem.accuracy.best_estimate`). Returns a :class:`lisfem.studies.line_sweep.SweepResult`
    with ``folds`` (a tuple of :class:`Fold`). ``continue_from``, ``targets_only`` and
    ``result`` (the SweepResult class) are :mod:`lisfem.studies.line_sweep`' (passed in: no import cycle).

    ``csv=path``: the finest level's rows are written as they are found (each flushed and
    synced, so an interrupted branch keeps its points), under the settings block of
    :mod:`lisfem.studies.sweep_csv` (``settings``: more entries for it). A branch is not resumed: a
    rerun walks it again and writes the file anew (a CSV not written by a lisfem sweep is
    never overwritten)."""
    from lisfem.accuracy.extrapolation import best_estimate
    SweepResult = result
    fixed = dict(fixed or {})
    values = [float(v) for v in values]
    if len(values) < 2:
        raise ValueError("arclength continuation needs a first and a last value")
    meta = dict(method="arclength", parameter=parameter, fixed={k: v for k, v in fixed.items()})
    if settings:
        meta["settings"] = dict(settings)
    if csv is None:
        runs = _level_runs(builder, parameter, values[0], values[-1], fixed, levels, max_steps,
                           ds, continue_from, targets_only)
    else:
        from lisfem.studies.sweep_csv import CSVLock, append_row, rows_to_resume, write_rows
        written = []

        def write(br, pt, edges):
            written.append(_point_row(parameter, br, pt, edges))
            append_row(csv, written[-1], written, meta)

        with CSVLock(csv):
            rows_to_resume(csv, meta, parameter, resume=False, force=True)   # refuses a foreign CSV
            if os.path.exists(os.fspath(csv)):
                os.remove(os.fspath(csv))
            runs = _level_runs(builder, parameter, values[0], values[-1], fixed, levels,
                               max_steps, ds, continue_from, targets_only, on_finest=write)
            write_rows(csv, written, meta)
    c, pts, folds, br = runs[-1]
    rows = tuple(_point_row(parameter, br, p, c) for p in pts)
    out = []
    for i, (lam, pt) in enumerate(folds):
        vals = []
        for cc, _, ff, _ in runs:
            if len(ff) > i:
                vals.append(ff[i][0])
        if len(vals) >= 2:
            ratios = [runs[j + 1][0][0] / runs[j][0][0] for j in range(len(vals) - 1)]
            best, err, _ = best_estimate(vals, ratios)
        else:
            best, err = lam, math.nan
        row = _point_row(parameter, br, pt, c)
        out.append(Fold(parameter, float(best), float(err), tuple(vals),
                        tuple(int(max(r[0])) for r in runs[:len(vals)]), row["energy"],
                        {k[len("pressure_"):]: v for k, v in row.items()
                         if k.startswith("pressure_")}))
    return SweepResult(parameter=parameter, rows=rows, settings=meta, folds=tuple(out))


def fold_between(solution, scene_at, start, stop, *, targets_only=False, max_steps=40):
    """The fold's parameter value if the branch through ``solution`` (at ``start``) turns back
    before reaching ``stop`` (None if it reaches ``stop`` or the walk fails): what a
    natural-parameter sweep asks when a step fails, so that it stops with "no equilibrium
    beyond ..." instead of jumping to another branch."""
    try:
        pts, folds, _ = follow(solution, scene_at, start, stop, targets_only=targets_only,
                               max_steps=max_steps, ds=0.1)
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        log.info("fold check from %g failed: %s", start, exc)
        return None
    if folds:
        return float(folds[0][0])
    turned = [p.lam for p, q in zip(pts, pts[1:]) if p.t[-1] * q.t[-1] < 0]
    return float(turned[0]) if turned else None
