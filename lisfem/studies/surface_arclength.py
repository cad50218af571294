"""Pseudo-arclength continuation of a triangulated surface (``lisfem.sweep(...,
method="arclength")`` on a builder of Surfaces): the surface model's branch for the walk of
:func:`lisfem.studies.arclength.follow` (its predictor, corrector, step control and fold
location are used as they are).

The unknowns are ``y = (X, nu_b, nu_c)``: the free coordinates without the rigid motions that
nothing stops (pinned as the solver and the sensitivities pin them,
:meth:`~lisfem.assembly.surface_problem.SurfaceProblem.gauge_pins`), the volume and centroid
rows' multipliers and the level-set multipliers, and the parameter ``lam``, a parameter the
surface declares (``Surface.laws``; the scene at ``lam`` is the same mesh with its
coefficients from the laws, :func:`lisfem.model.surface_parameters.with_parameters`). The
equations are the surface KKT conditions ``g - J^T nu_b - C^T nu_c = 0``, ``V - V0(lam) = 0``,
``c = 0`` with the exact Hessian of the Lagrangian (no tangential shift: it is no part of the
KKT conditions), and ``G_lam`` is exact: ``[d(grad E)/dlam; -dV0/dlam; 0]`` from the derivative
surface (:func:`lisfem.model.surface_parameters.derivative_surface`, the laws differentiated
by JAX). The smallest eigenvalue of the reduced Hessian (dense, on the null space of the rows;
meshes of at most :data:`DENSE_LIMIT` unknowns, else None and folds are only seen as the
parameter turning back) is what locates a fold.

The branch is followed on each level of one coarse-to-fine solve of the first point (``levels``
meshes by 1->4 refinement); rows are the finest level's points, a fold's value is extrapolated
over the levels (``h`` halves per refinement). Refused (``ValueError``): a parameter without a
law, walls (one-sided constraints) or vertices sliding on a parametric boundary.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from lisfem.studies.arclength import BranchNorms

__all__ = ["SurfaceBranch", "surface_sweep_arclength", "fold_estimate", "DENSE_LIMIT"]

#: the largest number of unknowns whose reduced Hessian's smallest eigenvalue is computed
DENSE_LIMIT = 1500


class _Lin:
    """A surface linearization restricted to the branch's unknowns (the gauge removed)."""

    def __init__(self, lin, keep, targets):
        self.energy = float(lin.energy)
        self.grad = np.asarray(lin.grad)[keep]
        self.volumes = np.asarray(lin.volumes, float)
        self.row_values = self.volumes - targets
        self.volume_jac = np.atleast_2d(lin.volume_jac).reshape(len(targets), -1)[:, keep]
        self.cons = np.asarray(lin.cons, float)
        self.cons_jac = lin.cons_jac.tocsr()[:, keep]
        self.hess = lin.hess.tocsr()[keep][:, keep]


class _SurfacePoint:
    def __init__(self, lin, nu_b, nu_c):
        self.lin, self.nu_b, self.nu_c = lin, nu_b, nu_c

    def lagrangian_gradient(self):
        g = self.lin.grad - self.lin.volume_jac.T @ self.nu_b
        if len(self.nu_c):
            g = g - self.lin.cons_jac.T @ self.nu_c
        return g

    @property
    def min_eigenvalue(self):
        lin = self.lin
        n = lin.hess.shape[0]
        if n > DENSE_LIMIT:
            return None
        from scipy.linalg import eigh, null_space
        A = np.vstack([lin.volume_jac, lin.cons_jac.toarray()]) if len(lin.cons) \
            else lin.volume_jac
        Z = null_space(A) if A.shape[0] else np.eye(n)
        H = lin.hess.toarray()
        return float(eigh(Z.T @ (0.5 * (H + H.T)) @ Z, eigvals_only=True)[0])


class SurfaceBranch(BranchNorms):
    """The surface KKT system of one mesh as a function of ``(y, lam)`` (module docstring),
    with the interface :func:`lisfem.studies.arclength.follow` walks."""

    def __init__(self, first_solution, parameter, lam_scale):
        from lisfem.assembly.surface_problem import SurfaceProblem
        s = first_solution.scene
        if parameter not in s.parameters or not s.laws:
            raise ValueError(f"arclength on a surface follows a parameter with laws; "
                             f"{parameter!r} is not one (the surface declares "
                             f"{sorted(s.parameters)})")
        self.scene0, self.parameter, self.lam_scale = s, parameter, lam_scale
        self.targets_only = False
        self.coords0 = np.asarray(s.vertices, dtype=float)
        prob = SurfaceProblem(s)
        if prob.n_walls or prob.n != 3 * int(np.count_nonzero(prob.free)):
            raise ValueError("arclength on a surface does not take walls (one-sided "
                             "constraints) or vertices sliding on a parametric boundary")
        self.prob = prob
        self.keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(self.coords0))
        self.X0 = prob.pack(self.coords0)
        self.n = len(self.keep)
        self.nb = len(prob.body_names)
        self.m = prob.m
        self._cache = {}

    def scene_at(self, lam):
        return self.scene0.with_parameters(**{self.parameter: float(lam)})

    def _problem(self, lam):
        from lisfem.assembly.surface_problem import SurfaceProblem
        key = float(lam)
        if key not in self._cache:
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[key] = SurfaceProblem(self.scene_at(lam))
        return self._cache[key]

    def coords(self, y):
        X = self.X0.copy()
        X[self.keep] = y[:self.n]
        return self.prob.unpack(X, base=self.coords0)

    def point(self, y, lam):
        prob = self._problem(lam)
        nu_b, nu_c = y[self.n:self.n + self.nb], y[self.n + self.nb:]
        lin = prob.linearize(self.coords(y), nu_b, nu_c)
        return _SurfacePoint(_Lin(lin, self.keep, _targets(prob)), nu_b, nu_c)

    def residual(self, y, lam):
        pt = self.point(y, lam)
        return np.concatenate([pt.lagrangian_gradient(), pt.lin.row_values, pt.lin.cons]), pt

    def jac_y(self, lin):
        A = sp.vstack([sp.csr_matrix(lin.volume_jac), lin.cons_jac])
        k = A.shape[0]
        return sp.bmat([[lin.hess, -A.T], [A, sp.csr_matrix((k, k))]], format="csc")

    def g_lam(self, y, lam):
        from lisfem.assembly.surface_problem import SurfaceProblem
        from lisfem.model.surface_parameters import derivative_surface
        D, rates = derivative_surface(self.scene_at(lam), self.parameter)
        pd = SurfaceProblem(D)
        lin = pd.linearize(self.coords(y), np.zeros(len(pd.body_names)), np.zeros(pd.m))
        dV0 = np.array([rates.get(b, 0.0) for b in self.prob.body_names], dtype=float)
        return np.concatenate([np.asarray(lin.grad)[self.keep], -dV0, np.zeros(self.m)])


    def start_point(self, solution, lam, direction):
        """The branch point of the converged first solution: multipliers by least squares
        (:func:`lisfem.solver.tangential.kkt_residual`), polished by up to three Newton steps
        of the KKT system at fixed ``lam`` (kept while the residual falls), the tangent towards
        increasing ``lam`` times ``direction``."""
        from scipy.sparse.linalg import splu
        from lisfem.solver.tangential import kkt_residual
        from lisfem.studies.arclength import BranchPoint
        prob = self._problem(lam)
        lin0 = prob.linearize(self.coords0, np.zeros(self.nb), np.zeros(self.m))
        _, nu_b, nu_c = kkt_residual(lin0)
        y = np.concatenate([self.X0[self.keep], nu_b, nu_c])
        r, pt = self.residual(y, lam)
        for _ in range(3):          # polish at fixed lam: the start to the corrector's residual
            d = splu(self.jac_y(pt.lin)).solve(-r)
            if not np.all(np.isfinite(d)):
                break
            y = y + d
            r_new, pt_new = self.residual(y, lam)
            if np.linalg.norm(r_new) >= np.linalg.norm(r):
                y = y - d
                break
            r, pt = r_new, pt_new
        w = self.weights()
        dy = splu(self.jac_y(pt.lin)).solve(-self.g_lam(y, lam))
        t = np.concatenate([dy, [1.0]]) * direction
        t /= math.sqrt(float(np.sum(w * t * t)))
        return BranchPoint(y, lam, t, pt.lin, pt.min_eigenvalue)


def _targets(prob) -> np.ndarray:
    """The rows' targets as the linearization's row values see them (``V + VOLCONST`` against
    the body's target, then the centroid rows)."""
    return np.array(prob.targets, dtype=float)


def _row(parameter, br, pt, facets):
    row = {parameter: float(pt.lam), "success": True, "message": "arclength point",
           "start": "arclength", "facets": int(facets), "edges": int(br.scene0.n_edges),
           "nit": int(pt.nit), "energy": float(pt.lin.energy)}
    for name, nu in zip(br.prob.body_names, pt.y[br.n:br.n + br.nb]):
        row[f"pressure_{name}"] = float(nu)
    row["min_eigenvalue"] = pt.min_eig
    row["dparameter_ds"] = float(pt.t[-1])
    return row


def fold_estimate(values) -> tuple:
    """``(value, error)`` of a fold from its values on meshes coarse to fine (``h`` halving):
    :func:`lisfem.accuracy.extrapolation.best_estimate`, except that levels whose changes
    alternate in sign are not in the asymptotic range: the error is then at least three times
    the largest change (measured: the pendant drop's fold at bond 2 on 40, 160, 640 facets,
    2.8683, 2.9124, 2.9112, whose extrapolated bar 0.0038 missed its true error 0.0047)."""
    from lisfem.accuracy.extrapolation import best_estimate
    vals = [float(v) for v in values]
    best, err, _ = best_estimate(vals, [2.0] * (len(vals) - 1))
    d = np.diff(vals)
    if len(d) >= 2 and np.any(np.sign(d[1:]) != np.sign(d[:-1])):
        err = max(float(err), 3.0 * float(np.max(np.abs(d))))
    return float(best), float(err)


def surface_sweep_arclength(builder, parameter, values, *, result, fold_class, fixed=None,
                            levels=None, max_steps=200, ds=None, csv=None, settings=None):
    """The branch of ``builder(**fixed, parameter=values[0])`` towards ``values[-1]`` on each
    of ``levels`` meshes (module docstring; default 2: the builder's mesh and its 1->4
    refinement; three give the folds' order observed); a
    :class:`~lisfem.studies.line_sweep.SweepResult` (``result``) of the finest level's points
    and the folds (``fold_class``) with their values extrapolated over the levels. Raises
    ``RuntimeError`` if the first point does not converge, ``ValueError`` for what the surface
    branch does not take.

    ``csv=path``: the finest level's rows are written as they are found (each flushed and
    synced, as the chain branch's: an interrupted branch keeps its points), under the settings
    block of :mod:`lisfem.studies.sweep_csv` (``settings``: more entries for it); a rerun walks
    the branch again and writes the file anew (a CSV not written by a lisfem sweep is never
    overwritten)."""
    if csv is None:
        return _surface_branch(builder, parameter, values, result, fold_class, fixed, levels,
                               max_steps, ds, None)
    import os
    from lisfem.studies.sweep_csv import CSVLock, append_row, rows_to_resume, write_rows
    meta = dict(method="arclength", parameter=parameter, fixed=dict(fixed or {}),
                model="surface", **({"settings": dict(settings)} if settings else {}))
    written = []

    def write(row):
        written.append(row)
        append_row(csv, row, written, meta)

    with CSVLock(csv):
        rows_to_resume(csv, meta, parameter, resume=False, force=True)   # refuses a foreign CSV
        if os.path.exists(os.fspath(csv)):
            os.remove(os.fspath(csv))
        res = _surface_branch(builder, parameter, values, result, fold_class, fixed, levels,
                              max_steps, ds, write)
        write_rows(csv, written, meta)
    return res


def _surface_branch(builder, parameter, values, result, fold_class, fixed, levels, max_steps,
                    ds, on_finest_row):
    """:func:`surface_sweep_arclength` without the CSV; ``on_finest_row(row)`` is called with
    each finest-level point's row as soon as it is found."""
    from lisfem.solver import surface_driver
    from lisfem.studies.arclength import follow
    fixed = dict(fixed or {})
    values = [float(v) for v in values]
    if len(values) < 2:
        raise ValueError("arclength continuation needs a first and a last value")
    start, stop = values[0], values[-1]
    first = builder(**fixed, **{parameter: start})
    if parameter not in first.parameters or not first.laws:
        why = (first.metadata.get("interim_parameters") or {}).get(parameter)
        raise ValueError(f"arclength on a surface follows a parameter with laws; "
                         f"{parameter!r} is not one"
                         + (f" (it is used in {why}, where no law is compiled)" if why else "")
                         + f" (the surface declares {sorted(first.parameters)})")
    if levels is None:
        levels = 2
    if int(levels) < 1:
        raise ValueError(f"levels must be at least 1, got {levels!r}")
    sol = surface_driver.minimize(first, refinements=max(int(levels) - 1, 0))
    if not sol.success:
        raise RuntimeError(f"arclength: the first point {parameter} = {start!r} did not "
                           f"converge: {sol.message}")
    level_sols = [x for x in sol.level_solutions if x.success] or [sol]
    scale = abs(stop - start) or 1.0
    runs = []
    for k, ls in enumerate(level_sols):
        br = SurfaceBranch(ls, parameter, scale)
        finest = on_finest_row is not None and k == len(level_sols) - 1
        on_point = ((lambda pt, b, _n=ls.scene.n_facets: on_finest_row(_row(parameter, b, pt, _n)))
                    if finest else None)
        pts, folds, br = follow(ls, br.scene_at, start, stop, ds=ds, max_steps=max_steps,
                                branch=br, on_point=on_point)
        runs.append((ls.scene.n_facets, pts, folds, br))
    facets, pts, folds, br = runs[-1]
    rows = tuple(_row(parameter, br, p, facets) for p in pts)
    out = []
    for i, (lam, pt) in enumerate(folds):
        vals = [ff[i][0] for _, _, ff, _ in runs if len(ff) > i]
        best, err = fold_estimate(vals) if len(vals) >= 2 else (lam, math.nan)
        row = _row(parameter, br, pt, facets)
        out.append(fold_class(parameter, float(best), float(err), tuple(vals),
                              tuple(r[0] for r in runs[:len(vals)]), row["energy"],
                              {k[len("pressure_"):]: v for k, v in row.items()
                               if k.startswith("pressure_")}))
    meta = dict(method="arclength", parameter=parameter, fixed=dict(fixed), model="surface")
    return result(parameter=parameter, rows=rows, settings=meta, folds=tuple(out))
