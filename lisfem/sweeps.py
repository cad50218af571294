"""Continuation sweeps over one control parameter (the paper's coarsen-then-refine schedule).

``sweep(builder, "oil_volume", values, fixed=dict(...))`` solves one equilibrium per value. The
first value starts from the builder's guess; every next value starts from the previous
equilibrium: its mesh is carried over with the new value's physical data (body targets,
tensions per interface, point-term weights, taken by name from a freshly built scene, so the
builder's own conventions, such as the half-droplet area, are respected), coarsened to a few
edges per interface, re-solved, then refined progressively back to the resolution, solving at
every level (:func:`lisfem.extrapolate.solve_levels`). The levels give Richardson error
estimates for free (:mod:`lisfem.extrapolate`).

Failures are values: a point whose builder raises (no initial guess, invalid angles) or whose
solve does not converge is recorded with ``success=False`` and the message, and the sweep goes
on from the last good equilibrium. A continuation start that fails is retried once from the
builder's guess. With ``csv=path`` each row is written as soon as it is finished (flushed and
synced), and ``resume=True`` skips the values already in the file, so an interrupted sweep
loses nothing.
"""

from __future__ import annotations

import csv as _csv
import logging
import math
import os
import time
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Mapping

import numpy as np

from lisfem.extrapolate import solve_with_error
from lisfem.mesh import chain_edge_counts
from lisfem.scene import Scene

log = logging.getLogger(__name__)

#: quantities whose Richardson extrapolation and error estimate get their own columns
ESTIMATED = ("theta_app", "pressure_ratio", "h", "r", "energy")


@dataclass(frozen=True)
class SweepResult:
    """One row (a dict) per value, in the order of the values.

    Columns: the parameter; ``success``, ``message``, ``start`` (``builder`` or
    ``continuation``), ``coarse`` (the first level's edge count used), ``seconds``, ``nit``
    (all levels and marching steps), ``nit_levels`` (per level, ``;``-separated) and
    ``nit_march`` (coarse steps of a large target jump, see :func:`march_targets`), ``edges`` (finest edges per
    interface); ``energy``, ``pressure_<body>``; every float field of ``measure_lis`` for LIS
    scenes; ``<q>_extrapolated`` and ``<q>_error`` (Richardson, see :mod:`lisfem.extrapolate`)
    for ``q`` in :data:`ESTIMATED` and the pressures, and ``<q>_extrapolated_error`` (the
    estimated error of the extrapolated value); ``theta_app_minus_eq13`` for 2D LIS scenes.
    """

    parameter: str
    rows: tuple
    solutions: tuple = ()

    def __len__(self):
        return len(self.rows)

    def column(self, name: str) -> np.ndarray:
        """The column as a float array (``nan`` where a row has no value)."""
        out = []
        for r in self.rows:
            v = r.get(name)
            out.append(np.nan if v is None or isinstance(v, str) else float(v))
        return np.array(out)

    @property
    def success(self) -> np.ndarray:
        return np.array([bool(r.get("success")) for r in self.rows])

    def to_csv(self, path) -> None:
        _write_all(path, list(self.rows))


# --- CSV --------------------------------------------------------------------------------------

def _columns(rows) -> list:
    cols: list = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    return cols


def _write_all(path, rows) -> None:
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as fh:
        w = _csv.DictWriter(fh, fieldnames=_columns(rows), restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(v) for k, v in r.items()})
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _fmt(v):
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (np.floating,)):
        return repr(float(v))
    return v


def _parse(v: str):
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if v.lstrip("-").isdigit() else f


def read_csv(path) -> list:
    """Rows of a sweep CSV (numbers as floats/ints, ``True``/``False`` as bools)."""
    with open(os.fspath(path), newline="") as fh:
        return [{k: _parse(v) for k, v in row.items()} for row in _csv.DictReader(fh)]


def _append(path, row, rows_so_far) -> None:
    """Append ``row``; rewrite the file (atomically) if it brings new columns."""
    path = os.fspath(path)
    header = None
    if os.path.exists(path) and os.path.getsize(path) > 0:
        with open(path, newline="") as fh:
            header = next(_csv.reader(fh), None)
    if header is None or not set(row) <= set(header):
        _write_all(path, rows_so_far)
        return
    with open(path, "a", newline="") as fh:
        w = _csv.DictWriter(fh, fieldnames=header, restval="")
        w.writerow({k: _fmt(v) for k, v in row.items()})
        fh.flush()
        os.fsync(fh.fileno())


# --- continuation -----------------------------------------------------------------------------

def _interface_tensions(scene: Scene):
    out = {}
    for k, name in enumerate(scene.interface_names):
        t = np.unique(scene.tensions[scene.edge_interface == k])
        if len(t) > 1:
            return None
        if len(t):
            out[name] = float(t[0])
    return out


def continue_from(previous: Scene, fresh: Scene) -> Scene | None:
    """``previous``'s mesh and shape with ``fresh``'s physical data, or ``None`` when the two
    scenes are not the same kind of problem.

    Taken from ``fresh`` by name: body targets, densities and prescribed pressures, the tension
    of every interface, point-term weights and functions, gravity and metadata. Needed for a
    match: the same model, interface, body, point-term, constraint and landmark names, and one
    tension per interface.
    """
    if previous.model != fresh.model or previous.interface_names != fresh.interface_names:
        return None
    if [b.name for b in previous.bodies] != [b.name for b in fresh.bodies]:
        return None
    if [p.name for p in previous.point_terms] != [p.name for p in fresh.point_terms]:
        return None
    if [c.name for c in previous.constraints] != [c.name for c in fresh.constraints]:
        return None
    if set(previous.landmarks) != set(fresh.landmarks):
        return None
    tp, tf = _interface_tensions(previous), _interface_tensions(fresh)
    if tp is None or tf is None or set(tp) != set(tf):
        return None
    if any(len(p.vertices) != len(q.vertices) for p, q in zip(previous.point_terms,
                                                              fresh.point_terms)):
        return None
    names = previous.interface_names
    tensions = np.array([tf[names[k]] for k in previous.edge_interface]) if names else \
        previous.tensions
    bodies = tuple(replace(b, target=f.target, density=f.density, pressure=f.pressure)
                   for b, f in zip(previous.bodies, fresh.bodies))
    points = tuple(replace(f, vertices=p.vertices)
                   for p, f in zip(previous.point_terms, fresh.point_terms))
    return replace(previous, tensions=tensions, bodies=bodies, point_terms=points,
                   constraints=fresh.constraints, gravity=fresh.gravity,
                   metadata=fresh.metadata)


def march_targets(scene: Scene, previous_targets: Mapping, *, coarse: int = 8,
                  max_factor: float = 2.0, **newton_kw):
    """Coarse equilibrium of ``scene`` reached from ``previous_targets`` in small steps.

    ``scene`` carries an equilibrium for ``previous_targets`` (body name -> volume) and the new
    targets. When a target changes by more than ``max_factor`` (a 10x jump of the lubricant
    volume), the coarsened mesh is walked to the new targets in geometric steps of at most that
    factor, one cheap Newton solve at the coarse level each. Returns ``(scene, nit)``: the
    coarse Scene at the new targets (its equilibrium) and the Newton iterations spent, or
    ``(None, nit)`` if no marching is needed or a step fails.
    """
    from lisfem.mesh import chain_edge_counts, level_counts, resample
    from lisfem.solver import newton

    new = {b.name: b.target for b in scene.bodies}
    steps = 1
    for name, t in new.items():
        t0 = previous_targets.get(name)
        if t0 and t and t0 * t > 0:
            steps = max(steps, math.ceil(abs(math.log(t / t0)) / math.log(max_factor) - 1e-9))
    nit = 0
    if steps <= 1:
        return None, nit
    current = resample(scene, level_counts(chain_edge_counts(scene), coarse)[0])
    press = None
    for k in range(1, steps + 1):
        f = k / steps
        tg = {n: (previous_targets[n] ** (1 - f) * t ** f
                  if previous_targets.get(n) and previous_targets[n] * t > 0 else t)
              for n, t in new.items()}
        sol = newton(current.with_targets(tg), pressures=press, check_stability=False,
                     **newton_kw)
        nit += sol.nit
        if not sol.success:
            return None, nit
        current, press = sol.scene, dict(sol.pressures)
    return current, nit


def _targets_only(previous: Scene, fresh: Scene) -> bool:
    """Do the two scenes differ only in body targets (same tensions, weights, gravity)?"""
    tp, tf = _interface_tensions(previous), _interface_tensions(fresh)
    if tp != tf or previous.gravity != fresh.gravity:
        return False
    if any(p.pressure != f.pressure for p, f in zip(previous.bodies, fresh.bodies)):
        return False
    return all(p.weights == f.weights and p.func == f.func
               for p, f in zip(previous.point_terms, fresh.point_terms))


def _row(parameter, value, est, start, seconds, eq13: bool) -> dict:
    sol = est.solution
    row = {parameter: value, "success": bool(sol.success), "message": sol.message,
           "start": start, "coarse": est.attempts[-1]["coarse"] if est.attempts else None,
           "seconds": seconds, "nit": int(sol.nit),
           "nit_levels": ";".join(str(lv["nit"]) for lv in sol.levels),
           "edges": max(sol.levels[-1]["edges"]) if sol.levels else None}
    if not sol.success:
        return row
    row.update(est.measures)
    for name, r in est.estimates.items():
        if name in ESTIMATED or name.startswith("pressure_") and name != "pressure_ratio":
            row[f"{name}_extrapolated"] = r.extrapolated
            row[f"{name}_error"] = r.error
            row[f"{name}_extrapolated_error"] = r.extrapolated_error
        if name == "pressure_ratio":
            row["pressure_ratio_extrapolated"] = r.extrapolated
            row["pressure_ratio_error"] = r.error
            row["pressure_ratio_extrapolated_error"] = r.extrapolated_error
    if eq13 and row.get("theta_app_eq13") is not None:
        row["theta_app_minus_eq13"] = row["theta_app"] - row["theta_app_eq13"]
    if sol.warnings:
        row["warnings"] = " | ".join(sol.warnings)
    return row


def _same(a, b) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    except (TypeError, ValueError):
        return a == b


def sweep(scene_builder: Callable[..., Scene], parameter: str, values: Iterable, *,
          fixed: Mapping | None = None, csv=None, resume: bool = True, coarse: int = 8,
          continuation: bool | str = True, measure="auto", error_levels: int = 3,
          retry: bool = True, keep_solutions: bool = False, **solver_kw) -> SweepResult:
    """Solve ``scene_builder(**fixed, parameter=value)`` for every value, by continuation.

    ``coarse``: edges per interface of the first level of every point (the previous
    equilibrium is coarsened to it). ``continuation=True`` starts a point from the previous
    equilibrium when only body targets change (``oil_volume``, ``droplet_volume``); when another
    physical parameter changes (a Neumann or CB angle) the builder's guess, which has the right
    angles, is the better start and is used; ``continuation="all"`` continues in every case and
    ``False`` never. ``measure``: see :func:`lisfem.extrapolate.solve_with_error`. ``error_levels``: the
    number of finest levels used for the Richardson estimates. ``retry``: restart a failing
    point with a finer coarse level. ``keep_solutions`` keeps every Solution in the result.
    Extra keyword arguments go to the Newton solver (``tol``, ``vol_rtol``, ``max_iter``,
    ``check_stability``). Returns a :class:`SweepResult`.
    """
    fixed = dict(fixed or {})
    if parameter in fixed:
        raise ValueError(f"parameter {parameter!r} is also in fixed")
    values = list(values)
    done: list = []
    if csv is not None and resume and os.path.exists(os.fspath(csv)):
        done = [r for r in read_csv(csv) if parameter in r]
    elif csv is not None and os.path.exists(os.fspath(csv)):
        os.remove(os.fspath(csv))
    extra = [r for r in done if not any(_same(r[parameter], v) for v in values)]
    rows: list = []
    sols: list = []
    prev = None       # last good Solution
    for value in values:
        old = next((r for r in done if _same(r[parameter], value)), None)
        if old is not None:
            rows.append(old)
            sols.append(None)
            log.info("%s=%r: already in %s", parameter, value, csv)
            continue
        t0 = time.perf_counter()
        try:
            fresh = scene_builder(**fixed, **{parameter: value})
        except Exception as exc:     # the builder's own message names the condition
            row = {parameter: value, "success": False,
                   "message": f"{type(exc).__name__}: {exc}", "start": "builder",
                   "seconds": time.perf_counter() - t0, "nit": 0}
            rows.append(row)
            sols.append(None)
            if csv is not None:
                _append(csv, row, extra + rows)
            log.warning("%s=%r: %s", parameter, value, row["message"])
            continue
        eq13 = fresh.model == "string"
        start, label, nit_march = fresh, "builder", 0
        counts = chain_edge_counts(fresh)
        c_use = coarse
        if continuation and prev is not None:
            warm = continue_from(prev.scene, fresh)
            if warm is not None and continuation != "all" and not _targets_only(prev.scene, fresh):
                warm = None    # another physical parameter changed: the builder's guess is better
            if warm is not None:
                start, label = warm, "continuation"
                # near the previous equilibrium the levels below those of the error estimate
                # are not needed: coarsen to N / 2^(error_levels - 1) (at least ``coarse``)
                c_use = max(coarse, max(counts) // 2 ** (error_levels - 1))
                newton_kw = {k: v for k, v in solver_kw.items() if k != "check_stability"}
                marched, nit_march = march_targets(
                    warm, {b.name: b.target for b in prev.scene.bodies}, coarse=c_use,
                    **newton_kw)
                if marched is not None:
                    start = marched
        est = solve_with_error(start, coarse=c_use, levels=error_levels, measure=measure,
                               retry=retry, counts=counts, **solver_kw)
        if not est.success and label == "continuation":
            log.info("%s=%r: continuation failed (%s); from the builder's guess", parameter,
                     value, est.solution.message)
            est2 = solve_with_error(fresh, coarse=coarse, levels=error_levels, measure=measure,
                                    retry=retry, **solver_kw)
            if est2.success:
                est, label = est2, "builder (continuation failed)"
        row = _row(parameter, value, est, label, time.perf_counter() - t0, eq13)
        row["nit_march"] = nit_march
        row["nit"] += nit_march
        rows.append(row)
        sols.append(est.solution if keep_solutions else None)
        if est.success:
            prev = est.solution
        if csv is not None:
            _append(csv, row, extra + rows)
        log.info("%s=%r: %s in %.2f s (%s)", parameter, value, est.solution.message,
                 row["seconds"], row["nit_levels"])
    return SweepResult(parameter=parameter, rows=tuple(rows),
                       solutions=tuple(sols) if keep_solutions else ())
