"""Grids of parameters: lines continued point to point, run in parallel, one CSV for the grid.

``sweep(builder, {"a": values_a, "b": values_b, ...})`` solves every combination. The first
parameter is the *line* parameter: for each combination of the others, one line along it is a
continuation sweep (:func:`lisfem.studies.line_sweep.sweep_line`, each point from the previous equilibrium). The
lines are independent, so they run in parallel:

* ``jobs=1``: in this process, one line after another;
* ``jobs=N > 1``: ``N`` worker processes (``concurrent.futures.ProcessPoolExecutor`` with the
  spawn start method, one BLAS/OpenMP thread each). Each worker turns on JAX's persistent
  compilation cache, so it loads the compiled kernels from disk instead of compiling them;
* ``client=`` a ``dask.distributed.Client`` (the optional extra ``[distributed]``): the lines
  go to its cluster, one task per line: a line whose worker is lost is run again on another
  (the scheduler's rescheduling, up to dask's ``allowed-failures``; tested by killing a worker
  mid-line), and one that raises is retried twice (``retries=2``).

Every line runs with one BLAS thread wherever it runs, and a line's result depends only on its
own inputs, so the rows are identical, bit for bit, to ``jobs=1`` whatever the order in which
lines finish; the result holds them in grid order (line after line).

The CSV (``csv=path``): one file for the grid, with the settings header, the lock and the
resume and partial-row rules of :mod:`lisfem.studies.line_sweep`. While a line runs in a local worker, its
rows go to its own part file ``<csv>.parts/line-<k>.csv`` (a one-parameter sweep CSV: each row
written, flushed and synced as it finishes); a finished line's rows are appended to the grid
CSV and its part file removed. A killed sweep (the process and its workers) resumes from both:
finished lines from the grid CSV, a line cut short from its part file, and no row is kept
twice (rows are matched by their parameter values). Under dask, rows reach the CSV line by line
as the lines complete (workers need no shared file system). At the end the CSV is rewritten in
grid order.

Every point gets a row: a line that hands back fewer rows than its points is run once more,
and a point still missing is a failed row (``start="lost"``, with a message), which a resume
computes again. Progress (``progress=True``): :class:`lisfem.runtime.progress.CountProgress`.
"""

from __future__ import annotations

import itertools
import logging
import os
from typing import Callable, Mapping

log = logging.getLogger(__name__)

PARTS = ".parts"
LOST = "lost"       # the ``start`` of the failed row of a point no line handed back


def grid_lines(parameters: Mapping) -> tuple:
    """``(line_name, line_values, combos)``: the first parameter and its values, and the list
    of ``{name: value}`` of the other parameters, one per line (their product, the last
    parameter fastest)."""
    from lisfem.studies.sweep_csv import plain_value
    if not parameters:
        raise ValueError("a grid needs at least one parameter")
    names = list(parameters)
    vals = [[plain_value(v) for v in parameters[n]] for n in names]
    for n, v in zip(names, vals):
        if not v:
            raise ValueError(f"parameter {n!r} has no values")
    combos = [dict(zip(names[1:], c)) for c in itertools.product(*vals[1:])]
    return names[0], vals[0], combos


def _limit_threads():
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[k] = "1"


def _init_worker():
    """Worker start: one BLAS thread, JAX's on-disk compilation cache."""
    _limit_threads()
    from lisfem.runtime.compilation_cache import enable_compilation_cache
    enable_compilation_cache()


def run_line(builder, line_name, line_values, fixed, combo, part_csv, sweep_kw):
    """One line of the grid (a picklable task): the continuation sweep along ``line_name`` at
    ``combo``; its rows, each with the ``combo`` values, in the line's order."""
    from threadpoolctl import threadpool_limits
    from lisfem.studies.line_sweep import sweep_line
    with threadpool_limits(1):
        res = sweep_line(builder, line_name, line_values, fixed={**fixed, **combo}, csv=part_csv,
                    resume=True, **sweep_kw)
    rows = []
    for r in res.rows:
        row = dict(combo)
        row.update(r)
        rows.append(row)
    return rows


def run_line_on_worker(*args):
    """:func:`run_line` on a dask worker: one BLAS thread, JAX's on-disk kernel cache."""
    _init_worker()
    return run_line(*args)


def _find(rows, names, point):
    """The row of ``rows`` at ``point`` (values matched as :func:`lisfem.studies.sweep_csv.same_value` does:
    to a relative 1e-9, so values read back from a CSV match), or None."""
    from lisfem.studies.sweep_csv import same_value
    for r in rows:
        if all(same_value(r.get(n), point[n]) for n in names):
            return r
    return None


def line_options(options=None, solver=None, keywords: Mapping | None = None):
    """``(AccuracyOptions, SolverOptions, rest)`` of a sweep's options and keywords: the old
    accuracy and solver keywords (``None`` ignored, ``error_levels`` is ``levels``) mapped onto
    the records (:func:`lisfem.accuracy.options.split_options`), ``rest`` the other keywords
    of :func:`lisfem.studies.line_sweep.sweep_line`."""
    from lisfem.accuracy.options import AccuracyOptions, split_options
    from lisfem.solver.options import SolverOptions
    kw = dict(keywords or {})
    if "error_levels" in kw:
        kw["levels"] = kw.pop("error_levels")
    names = set(AccuracyOptions.names()) | set(SolverOptions.names())
    old = {k: kw.pop(k) for k in list(kw) if k in names}
    acc, opts = split_options(options, solver, {k: v for k, v in old.items() if v is not None})
    return acc, opts, kw


def _sweep_settings(acc, opts, rest) -> dict:
    """The grid settings' ``sweep`` entry: the target and its caps always (``max_edges`` None
    for the default cap, as the keywords recorded them), the other accuracy fields and the
    solver's where they differ from the defaults, then the other sweep keywords."""
    from lisfem.accuracy.options import DEFAULT_MAX_EDGES, AccuracyOptions
    from lisfem.solver.options import SolverOptions
    out = dict(accuracy=acc.accuracy,
               max_edges=(None if acc.max_edges == DEFAULT_MAX_EDGES else
                          "none" if acc.max_edges is None else acc.max_edges),
               max_seconds=acc.max_seconds)
    for record, default in ((acc, AccuracyOptions()), (opts, SolverOptions())):
        for k in type(record).names():
            if k not in out and getattr(record, k) != getattr(default, k):
                out["error_levels" if k == "levels" else k] = getattr(record, k)
    out.update(rest)
    return out


def sweep_grid(builder: Callable, parameters: Mapping, *, fixed=None, options=None,
               solver=None, csv=None, resume=True, force=False, settings=None, jobs=1,
               client=None, progress=False, progress_stream=None, progress_terminal=None,
               **sweep_kw):
    """Solve a grid of parameters (see the module docstring), line by line.

    Parameters
    ----------
    builder : callable
        ``builder(**fixed, **point)`` returns the Scene of one grid point; picklable for
        ``jobs > 1`` or ``client``.
    parameters : mapping
        ``{name: values}``; the first name is the line parameter, the others are combined
        (their product, the last fastest).
    fixed : mapping, optional
        Further keywords of ``builder``, the same at every point.
    options : AccuracyOptions, optional
        The accuracy knobs of every point (:class:`lisfem.AccuracyOptions`).
    solver : SolverOptions, optional
        The options of every Newton solve (:class:`lisfem.SolverOptions`).
    csv : path, optional
        The grid's CSV (settings header, lock, resume; the module docstring).
    resume : bool, default True
        Keep the rows already in ``csv`` (if its settings match).
    force : bool, default False
        Start ``csv`` anew when its settings differ.
    settings : mapping, optional
        Anything else the CSV's settings should hold and a resume should match.
    jobs : int, default 1
        Worker processes for the lines (1: in this process).
    client : dask.distributed.Client, optional
        Run the lines on its cluster instead.
    progress : bool, default False
        Show the count of finished points on ``progress_stream`` (default stderr;
        :class:`lisfem.runtime.progress.CountProgress`: a bar on a terminal, plain lines
        otherwise, or ``progress_terminal`` to say which).
    **sweep_kw
        The other keywords of :func:`lisfem.studies.line_sweep.sweep_line` for every line
        (``continuation``, ``measure``, ``element``, ...), and for compatibility its old
        accuracy and solver keywords (:func:`line_options`).

    Returns
    -------
    SweepResult
        One row per grid point, in grid order (``parameters``: the names), never a missing
        one: a point whose line handed back no row for it is run again (its line, once), and
        if still missing it is a failed row (``start="lost"``, with a message), written to the
        CSV and computed again on resume.

    Raises
    ------
    ValueError
        A parameter also in ``fixed``, a parameter without values, or an option out of range.
    SweepCSVError
        ``csv`` exists with other settings (and neither ``force`` nor ``resume=False``).
    """
    from lisfem import __version__
    from lisfem.runtime.progress import CountProgress
    from lisfem.studies.line_sweep import SweepResult
    from lisfem.studies.sweep_csv import CSVLock, plain_value, rows_to_resume, write_rows
    fixed = dict(fixed or {})
    names = list(parameters)
    for n in names:
        if n in fixed:
            raise ValueError(f"parameter {n!r} is also in fixed")
    line_name, line_values, combos = grid_lines(parameters)
    acc, opts, rest = line_options(options, solver, sweep_kw)
    meta = dict(builder=plain_value(builder), grid={n: [plain_value(v) for v in parameters[n]]
                                               for n in names},
                fixed=plain_value(fixed), sweep=plain_value(_sweep_settings(acc, opts, rest)),
                lisfem_version=__version__)
    sweep_kw = dict(rest, options=acc, solver=opts)      # what every line gets
    if settings:
        meta["settings"] = plain_value(dict(settings))
    total = len(line_values) * len(combos)
    bar = CountProgress(total, stream=progress_stream, enabled=progress,
                        terminal=progress_terminal, label="grid")
    points = [dict(c, **{line_name: v}) for c in combos for v in line_values]
    if csv is None:
        results = _run(builder, line_name, line_values, fixed, combos, None, sweep_kw, jobs,
                       client, bar, [], names, None, meta, [])
    else:
        path = os.fspath(csv)
        with CSVLock(path):
            done = rows_to_resume(path, meta, line_name, resume, force)
            # a point lost by an earlier run is computed again
            done = [r for r in done if all(n in r for n in names) and r.get("start") != LOST]
            if not done and os.path.exists(path):
                os.remove(path)
            elif done:
                write_rows(path, done, meta)
            parts = path + PARTS
            if force or not resume:
                _clear_parts(parts)
            os.makedirs(parts, exist_ok=True)
            results = _run(builder, line_name, line_values, fixed, combos, path, sweep_kw,
                           jobs, client, bar, done, names, parts, meta, points)
            ordered = _in_grid_order(results, names, points)
            write_rows(path, ordered, meta)
            _clear_parts(parts)
    bar.close()
    ordered = _in_grid_order(results, names, points)
    return SweepResult(parameter=line_name, rows=tuple(ordered), settings=meta,
                       parameters=tuple(names))


def _in_grid_order(results, names, points):
    """The rows at ``points``, in grid order; every point has one (:func:`_run` sees to it)."""
    ordered = [_find(results, names, p) for p in points]
    missing = [p for p, r in zip(points, ordered) if r is None]
    if missing:           # a bug in this module, never a silent None in the result
        raise RuntimeError(f"grid: {len(missing)} point(s) have no row, e.g. {missing[0]}")
    return ordered


def _lost_row(point, line_name, combo, n_rows, n_points):
    """The failed row of a grid point its line did not hand back (twice)."""
    at = ", ".join(f"{k}={v!r}" for k, v in combo.items()) or "the line"
    return dict(point, success=False, start=LOST, seconds=0.0, nit=0,
                message=f"lost: the line along {line_name} at {at} handed back rows "
                        f"for {n_rows} of its {n_points} points, also when run a second time; "
                        f"no row for this point (a resumed sweep computes it again)")


def _clear_parts(parts):
    if os.path.isdir(parts):
        for f in os.listdir(parts):
            try:
                os.remove(os.path.join(parts, f))
            except FileNotFoundError:
                pass
        try:
            os.rmdir(parts)
        except OSError:
            pass


def _count_part(part):
    """``(rows, failed)`` in one line's part file so far (for the progress count): ``None`` when
    it cannot be read (absent, or caught while its worker writes it)."""
    from lisfem.studies.sweep_csv import read_csv
    if not part:
        return None
    try:
        rows = read_csv(part)
    except (OSError, ValueError):
        return None
    return len(rows), sum(1 for r in rows if not r.get("success"))


def _run(builder, line_name, line_values, fixed, combos, path, sweep_kw, jobs, client, bar,
         done, names, parts, meta, points):
    """Run the lines not finished in ``done``; rows of every line (grid rows, unordered), one
    for every point: a line that hands back too few rows is run once more, and a point still
    missing then gets a failed row (:func:`_lost_row`)."""
    from lisfem.studies.sweep_csv import append_row
    results = list(done)

    def missing_of(combo):
        return [v for v in line_values
                if _find(results, names, dict(combo, **{line_name: v})) is None]

    todo = [(k, combo) for k, combo in enumerate(combos) if missing_of(combo)]
    n_done = len(results)
    n_fail = sum(1 for r in results if not r.get("success"))
    running = {}          # line -> (rows, failed) seen in its part file (the highest)
    bar(n_done, n_fail)

    def show():
        bar(n_done + sum(c[0] for c in running.values()),
            n_fail + sum(c[1] for c in running.values()))

    def finish(k, rows):
        nonlocal n_done, n_fail
        running.pop(k, None)
        for r in rows:
            key = {n: r[n] for n in names}
            if _find(results, names, key) is not None:
                continue      # already in the CSV (a resumed line): never twice
            results.append(r)
            n_done += 1
            n_fail += 0 if r.get("success") else 1
            if path is not None:
                append_row(path, r, results, meta)
        show()

    def part_of(k):
        return None if parts is None else os.path.join(parts, f"line-{k}.csv")

    _run_lines(builder, line_name, line_values, fixed, combos, todo, sweep_kw, jobs, client,
               part_of, finish, running, show if bar.enabled else None)
    again = [(k, combo) for k, combo in todo if missing_of(combo)]
    if again:
        log.warning("grid: %d line(s) handed back fewer rows than points; running them again",
                    len(again))
        _run_lines(builder, line_name, line_values, fixed, combos, again, sweep_kw, 1, client,
                   part_of, finish, running, None)
    for k, combo in again:
        lost = missing_of(combo)
        for v in lost:
            row = _lost_row(dict(combo, **{line_name: v}), line_name, combo,
                            len(line_values) - len(lost), len(line_values))
            log.error("grid: %s", row["message"])
            finish(k, [row])
    return results


def _run_lines(builder, line_name, line_values, fixed, combos, todo, sweep_kw, jobs, client,
               part_of, finish, running, show):
    """Run the lines ``todo`` (``(k, combo)``), calling ``finish(k, rows)`` as each ends; while
    local workers run, ``show()`` (if given) is called with ``running`` updated from the part
    files (each line's count held at its highest, so the total never goes down)."""
    if client is not None:
        futs = {client.submit(run_line_on_worker, builder, line_name, line_values, fixed, combo,
                              None, sweep_kw, retries=2, pure=False): k for k, combo in todo}
        from distributed import as_completed
        for fut in as_completed(list(futs)):
            finish(futs[fut], fut.result())
        return
    if jobs <= 1 or len(todo) <= 1:
        for k, combo in todo:
            finish(k, run_line(builder, line_name, line_values, fixed, combo, part_of(k),
                               sweep_kw))
            _remove(part_of(k))
        return
    import concurrent.futures as cf
    import multiprocessing as mp
    saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                            "MKL_NUM_THREADS")}
    _limit_threads()      # inherited by the spawned workers before they import numpy
    try:
        with cf.ProcessPoolExecutor(max_workers=min(jobs, len(todo)),
                                    mp_context=mp.get_context("spawn"),
                                    initializer=_init_worker) as pool:
            futs = {pool.submit(run_line, builder, line_name, line_values, fixed, combo,
                                part_of(k), sweep_kw): k for k, combo in todo}
            pending = set(futs)
            while pending:
                fin, pending = cf.wait(pending, timeout=1.0,
                                       return_when=cf.FIRST_COMPLETED)
                for f in fin:
                    finish(futs[f], f.result())
                    _remove(part_of(futs[f]))
                if pending and show is not None:
                    for f in pending:
                        c = _count_part(part_of(futs[f]))
                        if c is not None:
                            old = running.get(futs[f], (0, 0))
                            running[futs[f]] = (max(c[0], old[0]), max(c[1], old[1]))
                    show()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _remove(p):
    if p:
        for q in (p, p + ".lock"):
            try:
                os.remove(q)
            except FileNotFoundError:
                pass


def sweep(builder, parameter, values=None, *, jobs=1, client=None, progress=False, **kw):
    """Sweep one parameter by continuation, or a grid of several (``lisfem.sweep``).

    Parameters
    ----------
    builder : callable
        ``builder(**fixed, **point)`` returns the Scene of one point.
    parameter : str or mapping
        The swept keyword of ``builder``, or a grid ``{name: values}`` (its lines along the
        first name; one name with ``method="arclength"`` is a one-parameter sweep).
    values : iterable of float, optional
        The values of a single ``parameter`` (a grid takes them in the mapping).
    jobs : int, default 1
        A grid's worker processes (:func:`sweep_grid`).
    client : dask.distributed.Client, optional
        Run a grid's lines on its cluster.
    progress : bool, default False
        A grid's progress count on stderr.
    **kw
        The keywords of :func:`lisfem.studies.line_sweep.sweep_line`: ``fixed``,
        ``options=AccuracyOptions(...)``, ``solver=SolverOptions(...)``, ``csv``,
        ``resume``, ``force``, ``settings``, ``continuation``, ``measure``, ``retry``,
        ``keep_solutions``, ``method``, ``element``, and the old keywords.

    Returns
    -------
    SweepResult
        One row per point (a grid: in grid order, ``parameters`` its names).

    Raises
    ------
    ValueError
        A grid given ``values`` too, a grid of several parameters with
        ``method="arclength"``, or the errors of the sweep itself.
    """
    from lisfem.studies.line_sweep import sweep_line
    if isinstance(parameter, Mapping):
        if values is not None:
            raise ValueError("a grid sweep takes its values in the mapping, not in values")
        if len(parameter) == 1 and kw.get("method") == "arclength":
            (parameter, values), = parameter.items()
        else:
            if kw.pop("method", "natural") != "natural":
                raise ValueError("a grid of several parameters is swept by natural "
                                 "continuation along its lines (method='natural')")
            return sweep_grid(builder, parameter, jobs=jobs, client=client,
                              progress=progress, **kw)
    return sweep_line(builder, parameter, values, **kw)
