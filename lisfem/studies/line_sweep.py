"""Continuation sweeps over one control parameter (the paper's coarsen-then-refine schedule).

``sweep_line(builder, "volume", values, fixed=dict(...))`` solves one equilibrium per value. The
first value starts from the builder's guess; every next value starts from the previous
equilibrium: its mesh is carried over with the new value's physical data (body targets,
tensions per interface, point-term weights, taken by name from a freshly built scene, so the
builder's own conventions, such as a half scene holding half the area, are respected),
coarsened to a few edges per interface, re-solved, then refined progressively back to the resolution, solving at
every level (:func:`lisfem.accuracy.solve_levels`). The levels give Richardson error
estimates for free (:mod:`lisfem.accuracy`).

Failures are values: a point whose builder raises (no initial guess, invalid angles) or whose
solve does not converge is recorded with ``success=False`` and the message, and the sweep goes
on from the last good equilibrium. A continuation start that fails is retried once from the
builder's guess. With ``csv=path`` each row is written as soon as it is finished (flushed and
synced), and ``resume=True`` skips the values already in the file, so an interrupted sweep
loses nothing. The CSV itself (header, rows, lock, resume) is :mod:`lisfem.studies.sweep_csv`; this
module is the sweep loop.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Mapping

import numpy as np

from lisfem.model import kinds
from lisfem.accuracy.loop import solve_with_error
from lisfem.mesh.resampling import chain_edge_counts
from lisfem.model.scene import Scene
from lisfem.model.units import UNITS_RULE
# the sweep CSV (settings header, rows, lock, resume) is lisfem.studies.sweep_csv
from lisfem.studies.sweep_csv import (CSVLock, append_row, column_names, plain_value,
                                      rows_to_resume, same_value, units_block, write_rows)

log = logging.getLogger(__name__)

#: quantities whose Richardson extrapolation and error estimate get their own columns (with the
#: pressures ``pressure_<body>`` and the problem kind's ``estimated`` names)
ESTIMATED = ("energy",)


@dataclass(frozen=True)
class SweepResult:
    """The result of a sweep: one row (a dict) per value, in the order of the values.

    Columns: the parameter; ``success``, ``message``, ``start`` (``builder`` or
    ``continuation``), ``coarse`` (the first level's edge count used), ``seconds``, ``nit`` (all
    levels and marching steps), ``nit_levels`` (per level, ``;``-separated) and ``nit_march``
    (coarse steps of a large target jump, see :func:`march_targets`), ``edges`` (finest edges per
    interface); ``energy``, ``pressure_<body>``; every float field of the measure (the problem
    kind's for ``measure="auto"``, :mod:`lisfem.model.kinds`); ``<q>_extrapolated`` and
    ``<q>_error`` (Richardson, see :mod:`lisfem.accuracy`) for ``q`` in :data:`ESTIMATED`, the
    pressures and the kind's ``estimated`` names, and ``<q>_extrapolated_error`` (the estimated
    error of the extrapolated value); then the kind's ``sweep_columns`` (for LIS scenes
    ``theta_app_minus_eq13``, see :mod:`lisfem.lis`). Angles in radians; a ``*_deg`` name in
    degrees, ``<name>_error`` in ``<name>``'s unit (:mod:`lisfem.model.units`, :attr:`units`).

    Parameters
    ----------
    parameter : str
        The swept parameter (a grid's line parameter).
    rows : tuple of dict
        The rows.
    solutions : tuple, default ()
        Every point's Solution, with ``keep_solutions=True``.
    settings : mapping, optional
        The settings block of the CSV.
    folds : tuple, default ()
        Folds found by ``method="arclength"`` (:class:`lisfem.studies.arclength.Fold`:
        ``value``, ``error``, the values per mesh level).
    parameters : tuple of str, default ()
        A grid's swept parameters (the first is :attr:`parameter`).
    """

    parameter: str
    rows: tuple
    solutions: tuple = ()
    settings: Mapping | None = None
    #: folds found by ``method="arclength"`` (:class:`lisfem.studies.arclength.Fold`: ``value``,
    #: ``error``, the values per mesh level)
    folds: tuple = ()
    #: a grid's swept parameters (the first is :attr:`parameter`, the line parameter)
    parameters: tuple = ()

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
        write_rows(path, list(self.rows), self.settings)

    def to_dataframe(self):
        """The rows as a ``pandas.DataFrame`` (one row per point, the CSV's columns)."""
        import pandas as pd
        return pd.DataFrame(list(self.rows))

    def to_xarray(self):
        """An ``xarray.Dataset`` with one dimension per swept parameter (the optional extra
        ``[xarray]``): every numeric column a variable on the grid."""
        try:
            import xarray  # noqa: F401
        except ImportError as exc:
            raise ImportError("SweepResult.to_xarray needs xarray: "
                              "pip install 'lisfem[xarray]'") from exc
        names = list(self.parameters or (self.parameter,))
        df = self.to_dataframe()
        keep = [c for c in df.columns if c in names or df[c].dtype.kind in "fiub"]
        ds = df[keep].set_index(names).to_xarray()
        for name, unit in units_block(self.settings, list(ds.variables))["columns"].items():
            ds[name].attrs["units"] = unit          # CF: "radian" or "degree"
        ds.attrs["units_rule"] = UNITS_RULE
        return ds

    @property
    def units(self) -> dict:
        """The unit of every angle-valued column (``"radian"`` or ``"degree"``,
        :mod:`lisfem.model.units`), as the CSV's ``# units:`` line writes it."""
        return units_block(self.settings, column_names(self.rows))["columns"]

    #: estimated quantities (columns) and rows a repr shows; the CSV and ``column()`` have all
    REPR_COLUMNS = 3
    REPR_ROWS = 6

    def estimated_columns(self) -> list:
        """The estimated quantities: each column ``<q>`` that has a ``<q>_error`` (not the
        ``_extrapolated`` and ``_best`` copies), in column order."""
        cols = column_names(self.rows)
        done = ("_extrapolated_error", "_best_error")
        return [c[:-len("_error")] for c in cols
                if c.endswith("_error") and not c.endswith(done) and c[:-len("_error")] in cols]

    def __repr__(self) -> str:
        """A few lines (docs/outputs.md): the swept values, how many converged, a short table of
        the first estimated quantities with their errors (the best estimate and its error with
        an accuracy target, else the finest value and its error), the folds."""
        from lisfem.model import numfmt
        from lisfem.model.units import DEGREE, RADIAN, angle_unit
        names = list(self.parameters or (self.parameter,))
        cols = column_names(self.rows)
        est = self.estimated_columns()
        shown, more = est[:self.REPR_COLUMNS], est[self.REPR_COLUMNS:]
        unit = {RADIAN: " [rad]", DEGREE: " [deg]"}

        def cell(row, q):
            best = f"{q}_best" if f"{q}_best" in row else q
            return numfmt.with_error(row.get(best), row.get(f"{best}_error"))

        def line(row):
            head = [numfmt.plain(row.get(n)) for n in names]
            if not row.get("success"):
                return [*head, f"failed: {row.get('message')}"]
            return [*head, *(cell(row, q) for q in shown)]

        rows = list(self.rows)
        if len(rows) > self.REPR_ROWS:
            k = self.REPR_ROWS // 2
            body = [*map(line, rows[:k]), ["..."], *map(line, rows[-(self.REPR_ROWS - k - 1):])]
        else:
            body = list(map(line, rows))
        header = [*names, *(q + unit.get(angle_unit(q), "") for q in shown)]
        ok = int(np.sum(self.success)) if rows else 0
        vals = self.column(self.parameter)
        span = (f"{self.parameter} from {numfmt.plain(np.nanmin(vals))} to "
                f"{numfmt.plain(np.nanmax(vals))}" if np.isfinite(vals).any() else self.parameter)
        title = (f"SweepResult: {'grid of ' + ' x '.join(names) if len(names) > 1 else span}, "
                 f"{len(rows)} points, {ok} converged")
        return numfmt.record(title, [
            ("rows", numfmt.table([header, *body]) if rows else None),
            ("more", None if not more else f"{numfmt.names_list(more, 4)}, with errors"),
            ("columns", f"{len(cols)}: column(name), to_csv(), to_dataframe()" if rows else None),
            ("folds", "; ".join(numfmt.with_error(f.value, f.error) for f in self.folds)
             if self.folds else None)])


# --- continuation -----------------------------------------------------------------------------

def continue_from(previous: Scene, fresh: Scene) -> Scene | None:
    """``previous``'s mesh and shape with ``fresh``'s physical data, or ``None`` when the two
    scenes are not the same kind of problem, or ``fresh``'s fixed vertices are not
    ``previous``'s (a PARAMETER moved them).

    Taken from ``fresh`` by name (:meth:`lisfem.model.scene.Scene.with_physics`): body targets,
    densities and prescribed pressures, the tension of every interface, point-term weights and
    functions, constraints, generic terms, gravity, parameters and metadata. Needed for a match
    (:meth:`lisfem.model.terms.Physics.mismatch`): the same model, interface, body, point-term,
    constraint, term and landmark names, and one tension per interface.
    """
    if previous.model != fresh.model:
        return None
    from lisfem.solver.continuation import same_fixed_vertices
    if not same_fixed_vertices(previous, fresh):
        return None          # a PARAMETER moved fixed vertices: the point starts from the builder
    phys = fresh.physics()
    if phys.line_tension.per_interface is None or previous.physics().mismatch(phys):
        return None
    return previous.with_physics(phys)


def march_targets(scene: Scene, previous_targets: Mapping, *, coarse: int = 8,
                  max_factor: float = 2.0, options=None, **option_keywords):
    """Coarse equilibrium of ``scene`` reached from ``previous_targets`` in small steps.

    ``scene`` carries an equilibrium for ``previous_targets`` (body name -> volume) and the new
    targets. When a target changes by more than ``max_factor`` (a 10x jump of the lubricant
    volume), the coarsened mesh is walked to the new targets in geometric steps of at most that
    factor, one cheap Newton solve at the coarse level each. Returns ``(scene, nit)``: the
    coarse Scene at the new targets (its equilibrium) and the Newton iterations spent, or
    ``(None, nit)`` if no marching is needed or a step fails.
    """
    from lisfem.mesh.resampling import chain_edge_counts, level_counts, resample
    from lisfem.solver.driver import newton
    from lisfem.solver.options import SolverOptions

    opts = SolverOptions.resolve(options, **option_keywords).replace(check_stability=False)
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
        sol = newton(current.with_targets(tg), pressures=press, options=opts)
        nit += sol.nit
        if not sol.success:
            return None, nit
        current, press = sol.scene, dict(sol.pressures)
    return current, nit


def _targets_only(previous: Scene, fresh: Scene) -> bool:
    """Do the two scenes differ only in targets (same tensions, weights, gravity)?"""
    return previous.physics().only_targets_differ(fresh.physics())


def _row(parameter, value, est, start, seconds) -> dict:
    sol = est.solution
    row = {parameter: value, "success": bool(sol.success), "message": sol.message,
           "start": start, "coarse": est.attempts[-1]["coarse"] if est.attempts else None,
           "seconds": seconds, "nit": int(sol.nit),
           "nit_levels": ";".join(str(lv["nit"]) for lv in sol.levels),
           "edges": (sol.scene.n_edges if getattr(sol.scene, "model", None) == "surface"
                     else max(sol.levels[-1]["edges"]) if sol.levels else None)}
    if getattr(sol.scene, "model", None) == "surface":      # mesh edges and facets
        row["facets"] = sol.scene.n_facets
    if not sol.success:
        return row
    row.update(est.measures)
    kind = kinds.kind_of(sol.scene)
    estimated = ESTIMATED + (kind.estimated if kind is not None else ())
    for name, r in est.estimates.items():
        if name in estimated or name.startswith("pressure_"):
            row[f"{name}_extrapolated"] = r.extrapolated
            row[f"{name}_error"] = r.error
            row[f"{name}_extrapolated_error"] = r.extrapolated_error
    if est.accuracy is not None:
        for name in est.best_values:
            if name in estimated or name.startswith("pressure_"):
                row[f"{name}_best"] = est.best(name)
                row[f"{name}_best_error"] = est.error(name)
        row.update(accuracy=est.accuracy if not isinstance(est.accuracy, Mapping) else
                   json.dumps(plain_value(dict(est.accuracy)), sort_keys=True),
                   target_met=bool(est.target_met), accuracy_reason=est.reason or "",
                   missed_by=est.missed_by)
    if kind is not None and kind.sweep_columns is not None:
        row.update(kind.sweep_columns(row, sol.scene))
    if sol.warnings:
        row["warnings"] = " | ".join(sol.warnings)
    return row


class _ElementBuilder:
    """``builder``'s scene converted to ``element`` (its own edges per curve): a module-level
    class, so a grid's worker processes can take it (picklable when ``builder`` is)."""

    def __init__(self, builder, element: str):
        self.builder, self.element = builder, element

    def __call__(self, **kw):
        from lisfem.mesh.resampling import chain_edge_counts, with_element
        scene = self.builder(**kw)
        return with_element(scene, self.element, chain_edge_counts(scene))

    def __repr__(self):
        return f"{plain_value(self.builder)} as {self.element}"


def with_sweep_element(builder, element: str, first: Mapping | None, accuracy):
    """``(builder, element used, order, coarse)`` for :func:`sweep`'s ``element``: a name
    converts every scene to it (its formal order, :attr:`lisfem.model.elements.Element.order`);
    ``"auto"`` chooses by the pilots of :func:`lisfem.accuracy.element_choice.choose_element` on the
    scene at ``first`` (the sweep's first point) for ``accuracy`` (its measured order).
    ``coarse``: the element's first level (:data:`lisfem.accuracy.element_choice.COARSE_EDGES`)."""
    from lisfem.accuracy.element_choice import COARSE_EDGES, choose_element
    from lisfem.model.elements import element_for, element_names
    if element == "auto" and accuracy is None:
        raise ValueError("element='auto' chooses the element by the accuracy target: give "
                         "accuracy=, or name the element")
    if element == "auto" and first is None:
        raise ValueError("element='auto' needs at least one value to choose on")
    scene = builder(**first) if first is not None else None
    model = scene.model if scene is not None else "string"
    if element == "auto":
        choice, _ = choose_element(scene, accuracy)
        name, order = choice.element, float(choice.order)
        log.info("sweep: element %s (%s)", name, choice.reason)
    elif element in element_names(model):
        name, order = element, float(element_for(model, element).order)
    else:
        raise ValueError(f"element must be 'auto' or one of {list(element_names(model))}, "
                         f"not {element!r}")
    formal = float(element_for(model, name).order)
    return _ElementBuilder(builder, name), name, order, COARSE_EDGES.get(formal, 8)


def sweep_line(builder: Callable[..., Scene], parameter, values: Iterable | None = None, *,
               fixed: Mapping | None = None, options=None, solver=None, csv=None,
               resume: bool = True, force: bool = False, settings: Mapping | None = None,
               continuation: bool | str = True, measure="auto", retry: bool = True,
               keep_solutions: bool = False, method: str = "natural", element: str | None = None,
               **keywords) -> SweepResult:
    """Solve ``builder(**fixed, parameter=value)`` for every value, by continuation.

    A point starts from the previous equilibrium when only body targets change (a volume
    parameter); when another physical parameter changes (a tension or contact angle) it walks
    that parameter from the previous equilibrium on the coarse mesh
    (:mod:`lisfem.solver.continuation`, through ``minimize(start=)``), and falls back to the
    builder's guess if the walk fails. Every point is then solved coarse to fine with error
    estimates (:func:`lisfem.solve_with_error`, its first level ``options.coarse`` edges per
    interface: the previous equilibrium is coarsened to it), and with an accuracy target
    refined until it meets it. A natural sweep whose step fails past a fold stops there with
    "no equilibrium beyond ...: fold at ...".

    The CSV opens with a settings block (the builder, ``parameter``, every ``fixed`` value, the
    sweep and solver options, the lisfem version, and ``settings``). ``resume=True`` reuses the
    rows of an existing CSV only if its settings match (swept values matched to a relative
    ``MATCH_RTOL``), and otherwise raises :class:`SweepCSVError`. A CSV not written by a lisfem
    sweep is never overwritten. A partial last row (an interrupted write) is dropped and
    recomputed. ``<csv>.lock`` keeps a second sweep from writing the same CSV at the same time.

    ``lisfem.sweep`` (:func:`lisfem.studies.grid.sweep`) also takes a mapping
    ``{name: values, ...}`` for ``parameter`` (a grid) and its ``jobs``, ``client`` and
    ``progress``; this function sweeps one parameter.

    Parameters
    ----------
    builder : callable
        ``builder(**fixed, **{parameter: value})`` returns the Scene of one point.
    parameter : str
        The swept keyword of ``builder`` (its column in the result).
    values : iterable of float
        The parameter's values, in sweep order.
    fixed : mapping, optional
        Further keywords of ``builder``, the same at every point.
    options : AccuracyOptions, optional
        The accuracy knobs of every point (:class:`lisfem.AccuracyOptions`): ``accuracy``
        (with ``max_edges``, ``max_seconds``: every point refined until it meets the target),
        ``coarse`` (edges per interface of each point's first level), ``levels`` (the finest
        levels the Richardson estimates use), ``order`` (the order they assume). With
        ``element``, a default ``coarse`` and ``order`` become the element's. A
        :class:`lisfem.SolverOptions` here (the older form) is taken as ``solver``.
    solver : SolverOptions, optional
        The options of every Newton solve (:class:`lisfem.SolverOptions`).
    csv : path, optional
        Write each row here as soon as it is finished (flushed and synced).
    resume : bool, default True
        Skip the values already in ``csv`` (if its settings match).
    force : bool, default False
        Start ``csv`` anew when its settings differ.
    settings : mapping, optional
        Anything else the CSV's settings should hold and a resume should match (e.g. the
        input file's hash).
    continuation : bool or "all", default True
        ``"all"``: continue from the previous shape with the new data in every case;
        False: every point from the builder's guess.
    measure : callable or None or "auto", default "auto"
        As in :func:`lisfem.solve_with_error`.
    retry : bool, default True
        Restart a failing point with a finer coarse level.
    keep_solutions : bool, default False
        Keep every point's Solution in the result.
    method : {"natural", "arclength"}, default "natural"
        ``"arclength"``: pseudo-arclength continuation from ``values[0]`` towards
        ``values[-1]`` through folds (:mod:`lisfem.studies.arclength`; the result's ``folds``;
        no accuracy target).
    element : str, optional
        None solves the builder's scenes as built; a name (``"linear"``, ``"arc"``) converts
        every scene to that element with its formal order; ``"auto"`` (with an accuracy
        target) chooses the cheapest element for it on the first value's scene
        (:mod:`lisfem.accuracy.element_choice`). The rows then get an ``element`` column.
    **keywords
        For compatibility, the old keywords, mapped onto the records by
        :func:`lisfem.accuracy.options.split_options`: ``accuracy``, ``max_edges``,
        ``max_seconds``, ``coarse``, ``order``, ``error_levels`` (the record's ``levels``),
        and the SolverOptions fields (``tol``, ``spacing``, ...). ``None`` leaves a field at
        the record's value.

    Returns
    -------
    SweepResult
        One row per value, in the order of the values; a point whose builder raises or whose
        solve fails is a row with ``success=False`` and the message (the sweep goes on from
        the last good equilibrium).

    Raises
    ------
    ValueError
        No values, ``parameter`` also in ``fixed``, an unknown ``method`` or ``element``, an
        option out of range, or an accuracy target with ``method="arclength"``.
    TypeError
        An unknown keyword.
    SweepCSVError
        ``csv`` exists with other settings (and neither ``force`` nor ``resume=False``), or
        was not written by a lisfem sweep.
    """
    from lisfem import __version__
    from lisfem.accuracy.options import DEFAULT_COARSE, DEFAULT_MAX_EDGES, split_options
    if "error_levels" in keywords:          # the sweep's old name of the record's levels
        keywords["levels"] = keywords.pop("error_levels")
    branch_levels = keywords.get("levels")  # a surface branch: the meshes it is followed on
    # a sweep's old keywords: None meant "the default" (max_edges=None: the default cap)
    acc, opts = split_options(options, solver,
                              {k: v for k, v in keywords.items() if v is not None})
    fixed = dict(fixed or {})
    if values is None:
        raise ValueError("sweep needs the values of the parameter")
    if parameter in fixed:
        raise ValueError(f"parameter {parameter!r} is also in fixed")
    values = [plain_value(v) for v in values]      # plain numbers: np.float64 -> float
    accuracy = acc.accuracy
    surface = _is_surface_sweep(builder, fixed, parameter, values)
    if surface and (method not in ("natural", "arclength") or element is not None):
        raise ValueError("a sweep of triangulated surfaces takes method='natural' or "
                         "'arclength' and no element (flat facets; levels by 1->4 refinement)")
    if surface and method == "arclength":
        if accuracy is not None:
            raise ValueError("method='arclength' follows the branch on the surface's levels; "
                             "it takes no accuracy target")
        from lisfem.studies.arclength import Fold
        from lisfem.studies.surface_arclength import surface_sweep_arclength
        return surface_sweep_arclength(builder, parameter, list(values), fixed=fixed,
                                       result=SweepResult, fold_class=Fold, csv=csv,
                                       settings=settings, levels=branch_levels)
    if method == "arclength":     # pseudo-arclength continuation through folds
        if accuracy is not None:
            raise ValueError("method='arclength' follows the branch on the builder's mesh; it "
                             "takes no accuracy target (the folds get their errors from "
                             "three meshes): leave accuracy out, or use method='natural'")
        if element == "auto":
            raise ValueError("method='arclength' takes no accuracy target, so it cannot choose "
                             "the element: name it (element='arc' or 'linear')")
        if element is not None:
            builder = with_sweep_element(builder, element,
                                               {**fixed, parameter: values[0]}, None)[0]
        from lisfem.studies.arclength import sweep_arclength
        return sweep_arclength(builder, parameter, list(values), fixed=fixed,
                               continue_from=continue_from, targets_only=_targets_only,
                               result=SweepResult, csv=csv, settings=settings)
    if method != "natural":
        raise ValueError(f"method must be 'natural' or 'arclength', not {method!r}")
    used = None
    if element is not None:
        builder, used, el_order, el_coarse = with_sweep_element(
            builder, element, {**fixed, parameter: values[0]} if values else None,
            accuracy)
        # the element's order and first level, unless asked for explicitly (not the defaults)
        acc = acc.replace(order=el_order if acc.order == 2.0 else acc.order,
                          coarse=el_coarse if acc.coarse == DEFAULT_COARSE else acc.coarse)
    from lisfem.solver.options import SolverOptions
    default = SolverOptions()
    # the settings record the options that differ from the defaults (what the keywords did)
    solver_kw = {k: getattr(opts, k) for k in SolverOptions.names()
                 if getattr(opts, k) != getattr(default, k)}
    meta = dict(builder=plain_value(builder), parameter=parameter, fixed=plain_value(fixed),
                coarse=acc.coarse, continuation=continuation, error_levels=acc.levels,
                retry=retry, measure=measure if isinstance(measure, str) else plain_value(measure),
                solver=plain_value(solver_kw), lisfem_version=__version__)
    if settings:
        meta["settings"] = plain_value(dict(settings))
    if accuracy is not None:     # only then in the settings: older CSVs keep resuming
        # max_edges as the old keyword recorded it: None for the default cap
        cap = (None if acc.max_edges == DEFAULT_MAX_EDGES else
               "none" if acc.max_edges is None else acc.max_edges)
        meta.update(accuracy=plain_value(accuracy), max_edges=cap, max_seconds=acc.max_seconds)
    if element is not None:      # likewise
        meta.update(element=element, element_used=used)
    if acc.order != 2.0:    # the element's order for the estimates (4 for arcs); only then recorded
        meta["order"] = None if acc.order is None else float(acc.order)
    loop = _surface_sweep if surface else _sweep
    if csv is None:
        return loop(builder, parameter, values, fixed, None, [], meta, continuation,
                    measure, retry, keep_solutions, acc, opts)
    with CSVLock(csv):
        done = rows_to_resume(csv, meta, parameter, resume, force)
        if not done and os.path.exists(os.fspath(csv)):
            os.remove(os.fspath(csv))
        elif done:     # rewrite without a partial row, so appends start on a whole line
            write_rows(csv, done, meta)
        return loop(builder, parameter, values, fixed, csv, done, meta, continuation,
                    measure, retry, keep_solutions, acc, opts)


def _fold_check(prev, builder, fixed, parameter, prev_value, value):
    """The parameter of a fold between ``prev_value`` (solved: ``prev``) and ``value`` (failed),
    or None (:func:`lisfem.studies.arclength.fold_between`)."""
    from lisfem.studies.arclength import fold_between
    try:
        other = builder(**fixed, **{parameter: value})
    except Exception:     # noqa: BLE001 - the failed point's builder already ran once
        return None

    def scene_at(lam):
        out = continue_from(prev.scene, builder(**fixed, **{parameter: lam}))
        if out is None:
            raise ValueError("not the same problem")
        return out
    found = fold_between(prev, scene_at, prev_value, value,
                         targets_only=_targets_only(prev.scene, other))
    if found is None or not min(prev_value, value) <= found <= max(prev_value, value):
        return None
    return found


def _sweep(builder, parameter, values, fixed, csv, done, meta, continuation, measure,
           retry, keep_solutions, acc, opts):
    """The sweep loop (:func:`sweep`): ``acc``, ``opts`` the AccuracyOptions and SolverOptions
    of every point."""
    coarse, error_levels = acc.coarse, acc.levels
    extra = [r for r in done if not any(same_value(r[parameter], v) for v in values)]
    rows: list = []
    sols: list = []
    prev = None       # last good Solution
    prev_value, fold = None, None     # its parameter value; a fold found beyond it
    for value in values:
        old = next((r for r in done if same_value(r[parameter], value)), None)
        if old is not None:
            rows.append(old)
            sols.append(None)
            log.info("%s=%r: already in %s", parameter, value, csv)
            continue
        t0 = time.perf_counter()
        if fold is not None and (value - fold[0]) * fold[1] > 0:    # beyond a fold found before
            row = {parameter: value, "success": False, "message": fold[2], "start": "fold",
                   "seconds": 0.0, "nit": 0}
            rows.append(row)
            sols.append(None)
            if csv is not None:
                append_row(csv, row, extra + rows, meta)
            continue
        try:
            fresh = builder(**fixed, **{parameter: value})
        except Exception as exc:     # the builder's own message names the condition
            _keep_builder_failure(parameter, value, exc, t0, rows, sols, csv, extra, meta)
            continue
        start, label, nit_march = fresh, "builder", 0
        counts = chain_edge_counts(fresh)
        c_use = coarse
        walk_from = None
        if continuation and prev is not None:
            warm = continue_from(prev.scene, fresh)
            if warm is not None and continuation != "all" and not _targets_only(prev.scene, fresh):
                # another physical parameter changed (an angle, a tension): walk it from the
                # previous equilibrium on the coarse mesh (minimize's start=); a datafile's
                # own guess would be fitted to its file's values, not to the new ones
                walk_from, warm = prev.scene, None
                start, label = continue_from(prev.scene, fresh), "parameter continuation"
            if warm is not None:
                start, label = warm, "continuation"
                # near the previous equilibrium the levels below those of the error estimate
                # are not needed: coarsen to N / 2^(error_levels - 1) (at least ``coarse``)
                c_use = max(coarse, max(counts) // 2 ** (error_levels - 1))
                marched, nit_march = march_targets(
                    warm, {b.name: b.target for b in prev.scene.bodies}, coarse=c_use,
                    options=opts)
                if marched is not None:
                    start = marched
        est = solve_with_error(start, options=acc.replace(coarse=c_use), solver=opts,
                               measure=measure, retry=retry, counts=counts, start=walk_from)
        if not est.success and label != "builder" and prev_value is not None:
            found = _fold_check(prev, builder, fixed, parameter, prev_value, value)
            if found is not None:     # never a silent jump to another branch: stop here
                msg = (f"no equilibrium beyond {parameter} = {found:.10g}: fold at "
                       f"{parameter} = {found:.10g} (the branch turns back; "
                       f"method='arclength' follows it)")
                fold = (found, 1.0 if value > prev_value else -1.0, msg)
                log.warning("%s", msg)
                row = {parameter: value, "success": False, "message": msg, "start": "fold",
                       "seconds": time.perf_counter() - t0, "nit": int(est.solution.nit)}
                rows.append(row)
                sols.append(None)
                if csv is not None:
                    append_row(csv, row, extra + rows, meta)
                continue
        if not est.success and label != "builder":
            log.info("%s=%r: continuation failed (%s); from the builder's guess", parameter,
                     value, est.solution.message)
            est2 = solve_with_error(fresh, options=acc, solver=opts, measure=measure,
                                    retry=retry)
            if est2.success:
                est, label = est2, "builder (continuation failed)"
        row = _row(parameter, value, est, label, time.perf_counter() - t0)
        if meta.get("element") is not None:      # the element option: which one solved it
            row["element"] = est.solution.scene.element
        row["nit_march"] = nit_march
        row["nit"] += nit_march
        _keep_solved(parameter, value, row, est, rows, sols, keep_solutions, csv, extra, meta)
        if est.success:
            prev, prev_value = est.solution, value
    return SweepResult(parameter=parameter, rows=tuple(rows),
                       solutions=tuple(sols) if keep_solutions else (), settings=meta)


# --- surfaces (the surface model: levels by 1->4 refinement) ------------------------------------

def _is_surface_sweep(builder, fixed, parameter, values) -> bool:
    """Does the builder make :class:`~lisfem.model.surface.Surface` scenes (the first value
    that builds decides; none: the chain loop, whose rows then record the failures)? A
    ``model`` keyword other than ``"surface"`` decides without building."""
    model = fixed.get("model")
    if isinstance(model, str) and model != "surface":
        return False
    for v in values:
        try:
            return getattr(builder(**fixed, **{parameter: v}), "model", None) == "surface"
        except Exception:     # noqa: BLE001 - the loop records the builder's failure
            continue
    return False


def surface_warm_start(previous, fresh, parameter):
    """The continuation start of a surface sweep's next point: the previous point's COARSEST
    converged level (``previous.level_solutions[0]``, its shape and mesh) with ``fresh``'s
    parameters set by the laws (:func:`lisfem.model.surface_parameters.with_parameters`), so
    the coarse-to-fine levels and their error estimates are made again from it (a SOAPFILM
    file's PARAMETER without a law, ``metadata["interim_parameters"]``: the re-read file's
    data put on it, :func:`~lisfem.model.surface_parameters.with_data_of`); None when the
    swept keyword is not a declared parameter of both, or another parameter differs too."""
    from lisfem.model.surface_parameters import with_data_of, with_parameters
    base = previous.level_solutions[0].scene if previous.level_solutions else previous.scene
    interim = parameter in fresh.metadata.get("interim_parameters", {})
    if (not base.laws and not fresh.laws) or interim:   # a file re-read at the new value
        out = with_data_of(base, fresh)
        if out is not None:
            out = _with_fixed_vertices(out, base, fresh)
        return None if out is None else replace(out, metadata=dict(
            out.metadata, refinements=fresh.metadata.get("refinements", 0)))
    if parameter not in fresh.parameters or parameter not in base.parameters or not base.laws:
        return None
    if set(fresh.parameters) != set(base.parameters):
        return None
    diff = {k: v for k, v in fresh.parameters.items() if not same_value(v, base.parameters[k])}
    if set(diff) - {parameter}:
        return None
    out = with_parameters(base, **diff)
    return replace(out, metadata=dict(out.metadata,
                                      refinements=fresh.metadata.get("refinements", 0)))


def _with_fixed_vertices(out, base, fresh):
    """``out`` (``base``'s mesh with ``fresh``'s data) with its fixed vertices where ``fresh``
    (the file re-read at the new value) puts the file's
    (:func:`lisfem.mesh.fixed_vertices.with_fixed_vertices_of`; a PARAMETER in a vertex's
    coordinates or a BOUNDARY moves them), or None (the point then starts from the builder)
    where that is not known."""
    from lisfem.mesh.fixed_vertices import with_fixed_vertices_of
    n = fresh.n_vertices
    if out.n_vertices < n:
        return None
    fx = np.asarray(fresh.fixed, bool)
    V = np.array(fresh.vertices, dtype=float)
    V[fx] = np.asarray(base.vertices, dtype=float)[:n][fx]
    reference = replace(fresh, vertices=V, constraints=base.constraints)
    try:
        return with_fixed_vertices_of(out, fresh, reference)
    except ValueError:
        return None


def _surface_sweep(builder, parameter, values, fixed, csv, done, meta, continuation, measure,
                   retry, keep_solutions, acc, opts):
    """The sweep loop for surfaces (:func:`sweep_line`): every point is
    :func:`lisfem.solve_with_error` (levels by 1->4 refinement), started from the previous
    point's coarsest equilibrium with the new value (:func:`surface_warm_start`: by the laws,
    or for surfaces without laws, such as a SOAPFILM file re-read at the new value, with its
    data, :func:`lisfem.model.surface_parameters.with_data_of`), else from the
    builder's start (its own continuation stages); a continuation start that fails is retried
    once from the builder's. Rows are written as they finish; a failing point is a row with
    ``success=False`` and the message, and the sweep goes on from the last good point."""
    extra = [r for r in done if not any(same_value(r[parameter], v) for v in values)]
    rows: list = []
    sols: list = []
    prev = None
    for value in values:
        old = next((r for r in done if same_value(r[parameter], value)), None)
        if old is not None:
            rows.append(old)
            sols.append(None)
            continue
        t0 = time.perf_counter()
        try:
            fresh = builder(**fixed, **{parameter: value})
        except Exception as exc:     # the builder's own message names the condition
            _keep_builder_failure(parameter, value, exc, t0, rows, sols, csv, extra, meta)
            continue
        start, label = fresh, "builder"
        if continuation and prev is not None:
            warm = surface_warm_start(prev, fresh, parameter)
            if warm is not None:
                start, label = warm, "continuation"
        est = solve_with_error(start, options=acc, solver=opts, measure=measure)
        if not est.success and label != "builder":
            log.info("%s=%r: continuation failed (%s); from the builder's start", parameter,
                     value, est.solution.message)
            est2 = solve_with_error(fresh, options=acc, solver=opts, measure=measure)
            if est2.success:
                est, label = est2, "builder (continuation failed)"
        row = _row(parameter, value, est, label, time.perf_counter() - t0)
        _keep_solved(parameter, value, row, est, rows, sols, keep_solutions, csv, extra, meta)
        if est.success:
            prev = est.solution
    return SweepResult(parameter=parameter, rows=tuple(rows),
                       solutions=tuple(sols) if keep_solutions else (), settings=meta)


def _keep_builder_failure(parameter, value, exc, t0, rows, sols, csv, extra, meta) -> None:
    """A point whose builder raised: its row (``success`` False, the builder's message, start
    "builder") appended to ``rows`` (and its empty solution to ``sols``), written to the CSV
    at once when there is one, and logged."""
    row = {parameter: value, "success": False, "message": f"{type(exc).__name__}: {exc}",
           "start": "builder", "seconds": time.perf_counter() - t0, "nit": 0}
    rows.append(row)
    sols.append(None)
    if csv is not None:
        append_row(csv, row, extra + rows, meta)
    log.warning("%s=%r: %s", parameter, value, row["message"])


def _keep_solved(parameter, value, row, est, rows, sols, keep_solutions, csv, extra,
                 meta) -> None:
    """A solved point (converged or not): its row appended to ``rows`` (and its solution to
    ``sols`` when they are kept), written to the CSV at once when there is one, and logged."""
    rows.append(row)
    sols.append(est.solution if keep_solutions else None)
    if csv is not None:
        append_row(csv, row, extra + rows, meta)
    log.info("%s=%r: %s in %.2f s (%s)", parameter, value, est.solution.message,
             row["seconds"], row["nit_levels"])
