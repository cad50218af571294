"""Grids of parameters: lines continued point to point, run in parallel, one CSV for the grid.

``sweep(builder, {"a": values_a, "b": values_b, ...})`` solves every combination. The first
parameter is the *line* parameter: for each combination of the others, one line along it is a
continuation sweep (:func:`lisfem.studies.line_sweep.sweep`, each point from the previous equilibrium). The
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
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import sys
import time
from typing import Callable, Mapping

log = logging.getLogger(__name__)

PARTS = ".parts"


def grid_lines(parameters: Mapping) -> tuple:
    """``(line_name, line_values, combos)``: the first parameter and its values, and the list
    of ``{name: value}`` of the other parameters, one per line (their product, the last
    parameter fastest)."""
    from lisfem.studies.line_sweep import _plain
    if not parameters:
        raise ValueError("a grid needs at least one parameter")
    names = list(parameters)
    vals = [[_plain(v) for v in parameters[n]] for n in names]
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
    from lisfem.cli.common import enable_compilation_cache
    enable_compilation_cache()


def run_line(builder, line_name, line_values, fixed, combo, part_csv, sweep_kw):
    """One line of the grid (a picklable task): the continuation sweep along ``line_name`` at
    ``combo``; its rows, each with the ``combo`` values, in the line's order."""
    from threadpoolctl import threadpool_limits
    from lisfem.studies.line_sweep import sweep
    with threadpool_limits(1):
        res = sweep(builder, line_name, line_values, fixed={**fixed, **combo}, csv=part_csv,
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


class GridProgress:
    """``points done/total, failures, ETA`` on a stream (stderr), one line redrawn."""

    def __init__(self, total, stream=None, enabled=True):
        self.total, self.stream, self.enabled = total, stream or sys.stderr, enabled
        self.t0 = time.monotonic()
        self.start_done = None
        self.width = 0
        self.last = None

    def __call__(self, done, failed):
        if not self.enabled or (done, failed) == self.last:
            return
        self.last = (done, failed)
        if self.start_done is None:
            self.start_done = done
        el = time.monotonic() - self.t0
        new = done - self.start_done
        eta = (self.total - done) * el / new if new > 0 else math.nan
        eta_s = "?" if not math.isfinite(eta) else (f"{eta:.0f} s" if eta < 120 else
                                                     f"{eta / 60:.1f} min")
        pct = 100.0 * done / self.total if self.total else 100.0
        line = (f"grid: {done}/{self.total} points ({pct:.0f}%), {failed} failed, "
                f"{el:.0f} s elapsed, ETA {eta_s}")
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = len(line)

    def done(self):
        if self.enabled and self.width:
            self.stream.write("\n")
            self.stream.flush()


def _find(rows, names, point):
    """The row of ``rows`` at ``point`` (values matched as :func:`lisfem.studies.line_sweep._same` does:
    to a relative 1e-9, so values read back from a CSV match), or None."""
    from lisfem.studies.line_sweep import _same
    for r in rows:
        if all(_same(r.get(n), point[n]) for n in names):
            return r
    return None


def sweep_grid(builder: Callable, parameters: Mapping, *, fixed=None, csv=None,
               resume=True, force=False, settings=None, jobs=1, client=None, progress=False,
               progress_stream=None, **sweep_kw):
    """Solve the grid (see the module docstring). ``sweep_kw``: the options of
    :func:`lisfem.studies.line_sweep.sweep` for every line (``coarse``, ``accuracy``, solver options...).
    ``progress``: draw the progress line on ``progress_stream`` (stderr). Returns a
    :class:`lisfem.studies.line_sweep.SweepResult` with one row per grid point (``parameters``: the names)."""
    from lisfem import __version__
    from lisfem.studies.line_sweep import SweepResult, _Lock, _open_csv, _plain, _write_all
    fixed = dict(fixed or {})
    names = list(parameters)
    for n in names:
        if n in fixed:
            raise ValueError(f"parameter {n!r} is also in fixed")
    line_name, line_values, combos = grid_lines(parameters)
    meta = dict(builder=_plain(builder), grid={n: [_plain(v) for v in parameters[n]]
                                               for n in names},
                fixed=_plain(fixed), sweep=_plain(sweep_kw), lisfem_version=__version__)
    if settings:
        meta["settings"] = _plain(dict(settings))
    total = len(line_values) * len(combos)
    bar = GridProgress(total, progress_stream, progress)
    points = [dict(c, **{line_name: v}) for c in combos for v in line_values]
    if csv is None:
        results = _run(builder, line_name, line_values, fixed, combos, None, sweep_kw, jobs,
                       client, bar, [], names, None, meta, [])
    else:
        path = os.fspath(csv)
        with _Lock(path):
            done = _open_csv(path, meta, line_name, resume, force)
            done = [r for r in done if all(n in r for n in names)]
            if not done and os.path.exists(path):
                os.remove(path)
            elif done:
                _write_all(path, done, meta)
            parts = path + PARTS
            if force or not resume:
                _clear_parts(parts)
            os.makedirs(parts, exist_ok=True)
            results = _run(builder, line_name, line_values, fixed, combos, path, sweep_kw,
                           jobs, client, bar, done, names, parts, meta, points)
            ordered = [_find(results, names, p) for p in points]
            _write_all(path, ordered, meta)
            _clear_parts(parts)
    bar.done()
    ordered = [_find(results, names, p) for p in points]
    return SweepResult(parameter=line_name, rows=tuple(ordered), settings=meta,
                       parameters=tuple(names))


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


def _count_parts(parts):
    """Rows written so far in the part files, and how many failed (for the progress line)."""
    from lisfem.studies.line_sweep import read_csv
    n = f = 0
    if parts and os.path.isdir(parts):
        for name in os.listdir(parts):
            if name.endswith(".csv"):
                try:
                    rows = read_csv(os.path.join(parts, name))
                except (OSError, ValueError):
                    continue
                n += len(rows)
                f += sum(1 for r in rows if not r.get("success"))
    return n, f


def _run(builder, line_name, line_values, fixed, combos, path, sweep_kw, jobs, client, bar,
         done, names, parts, meta, points):
    """Run the lines not finished in ``done``; rows of every line (grid rows, unordered)."""
    from lisfem.studies.line_sweep import _append
    results = list(done)
    todo = []
    for k, combo in enumerate(combos):
        have = [_find(done, names, dict(combo, **{line_name: v})) for v in line_values]
        if all(h is not None for h in have):
            continue
        todo.append((k, combo))
    n_done = len(results)
    n_fail = sum(1 for r in results if not r.get("success"))
    bar(n_done, n_fail)

    def finish(rows):
        nonlocal n_done, n_fail
        for r in rows:
            key = {n: r[n] for n in names}
            if _find(results, names, key) is not None:
                continue      # already in the CSV (a resumed line): never twice
            results.append(r)
            n_done += 1
            n_fail += 0 if r.get("success") else 1
            if path is not None:
                _append(path, r, results, meta)
        bar(n_done, n_fail)

    def part_of(k):
        return None if parts is None else os.path.join(parts, f"line-{k}.csv")

    if client is not None:
        futs = {client.submit(run_line_on_worker, builder, line_name, line_values, fixed, combo, None,
                              sweep_kw, retries=2, pure=False): k for k, combo in todo}
        from distributed import as_completed
        for fut in as_completed(list(futs)):
            finish(fut.result())
        return results
    if jobs <= 1 or len(todo) <= 1:
        for k, combo in todo:
            finish(run_line(builder, line_name, line_values, fixed, combo, part_of(k),
                            sweep_kw))
            _remove(part_of(k))
        return results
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
                    finish(f.result())
                    _remove(part_of(futs[f]))
                if pending and bar.enabled:
                    extra, extra_f = _count_parts(parts)
                    bar(n_done + extra, n_fail + extra_f)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return results


def _remove(p):
    if p:
        for q in (p, p + ".lock"):
            try:
                os.remove(q)
            except FileNotFoundError:
                pass


def sweep(builder, parameter, values=None, *, jobs=1, client=None, progress=False, **kw):
    """``lisfem.sweep``: a grid when ``parameter`` is a mapping ``{name: values}`` (one
    parameter with ``method="arclength"`` goes to the one-parameter path), else
    :func:`lisfem.studies.line_sweep.sweep`."""
    from lisfem.studies.line_sweep import sweep as sweep_line
    if isinstance(parameter, Mapping):
        if values is not None:
            raise ValueError("a grid sweep takes its values in the mapping, not in values")
        if len(parameter) == 1 and kw.get("method") == "arclength":
            (parameter, values), = parameter.items()
        else:
            if kw.pop("method", "natural") != "natural":
                raise ValueError("a grid of several parameters is swept by natural "
                                 "continuation along its lines (method='natural')")
            fixed = kw.pop("fixed", None)
            opts = {k: kw.pop(k) for k in ("csv", "resume", "force", "settings") if k in kw}
            return sweep_grid(builder, parameter, fixed=fixed, jobs=jobs, client=client,
                              progress=progress, **opts, **kw)
    return sweep_line(builder, parameter, values, **kw)
