"""The sweep CSV: its settings header, its rows, the lock against two writers, resume.

A sweep CSV opens with a comment block that only lisfem writes (:data:`MARKER`, then the
settings as JSON), then the CSV header and one row per value, each appended, flushed and synced
as soon as it is finished (:func:`append_row`; :func:`write_rows` rewrites the file). Resume
(:func:`rows_to_resume`) reuses rows only when the settings match (values matched to a relative
:data:`MATCH_RTOL`, :func:`same_value`); a partial last row is dropped. :class:`CSVLock` keeps
two processes from writing one file. Used by the sweep loop (:mod:`lisfem.studies.line_sweep`),
the grids (:mod:`lisfem.studies.grid`) and the arclength branches
(:mod:`lisfem.studies.arclength`).
"""

from __future__ import annotations

import csv as _csv
import json
import logging
import math
import os
from typing import Mapping

import numpy as np

from lisfem.model.units import angle_units, json_units
from lisfem.model.validation import InputError

log = logging.getLogger(__name__)


# --- CSV ----------------------------------------------------------------------------------------
#
# A sweep CSV opens with a comment block that only lisfem writes:
#
#     # lisfem sweep CSV
#     # settings: {"builder": ..., "fixed": {...}, "lisfem_version": ..., "parameter": ...}
#     # units: {"columns": {"theta_app": "radian", ...}, "settings": {"fixed.theta_o": ...}}
#
# then the CSV header and one row per value. Resume reuses rows only when the settings match.
# The units line names the unit of every angle-valued column (lisfem.model.units: radians unless the
# name has ``_deg``; other columns are in the problem's own units); resume ignores it.

MARKER = "# lisfem sweep CSV"
#: the start of the header line naming the angle columns' units (JSON: column -> unit)
UNITS = "# units: "


class SweepCSVError(InputError):
    """A sweep CSV that cannot be resumed or overwritten (a ValueError)."""


def plain_value(v):
    """A JSON/CSV-ready plain value: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, np.ndarray):
        return [plain_value(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [plain_value(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): plain_value(x) for k, x in v.items()}
    if v is None or isinstance(v, str):
        return v
    if callable(v):
        return f"{getattr(v, '__module__', '?')}.{getattr(v, '__qualname__', repr(v))}"
    return repr(v)


def column_names(rows) -> list:
    """Every key of ``rows``, in order of first appearance (the CSV's header)."""
    cols: list = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    return cols


def _header_text(settings, columns=()) -> str:
    text = MARKER + "\n"
    if settings is not None:
        text += "# settings: " + json.dumps(plain_value(settings), sort_keys=True) + "\n"
    units = units_block(settings, columns)
    if units["columns"] or units["settings"]:
        text += UNITS + json.dumps(units) + "\n"
    return text


def units_block(settings, columns) -> dict:
    """The ``# units:`` line's record: ``{"columns": {column: unit}, "settings": {key path:
    unit}}`` for the angle-valued columns and settings entries (:mod:`lisfem.model.units`). The
    caller's ``settings={"units": {name: unit}}`` (a column, or a settings path such as
    ``settings.parameters.theta_young``, where the rule found an angle) overrides the rule (``lisfem sweep`` names so a
    datafile PARAMETER whose unit only the file knows)."""
    own = settings.get("settings") if isinstance(settings, Mapping) else None
    over = (own or {}).get("units") if isinstance(own, Mapping) else None
    over = dict(over) if isinstance(over, Mapping) else {}
    cols = angle_units(columns)
    cols.update({k: v for k, v in over.items() if k in columns})
    sets = json_units(plain_value(settings)) if isinstance(settings, Mapping) else {}
    sets.update({k: v for k, v in over.items() if k in sets})
    return dict(columns=cols, settings=sets)


def write_rows(path, rows, settings=None) -> None:
    """Write the whole CSV (header block with ``settings``, then ``rows``) atomically: to
    ``<path>.tmp``, synced, then renamed over ``path``."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as fh:
        cols = column_names(rows)
        fh.write(_header_text(settings, cols))
        w = _csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(v) for k, v in r.items()})
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _fmt(v):
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))        # a plain number, never ``np.float64(1e-05)``
    if isinstance(v, np.integer):
        return str(int(v))
    return v


def _parse(v):
    if v is None:
        return None
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    if v.startswith("np.float64(") and v.endswith(")"):    # written by lisfem <= 0.1.0
        v = v[len("np.float64("):-1]
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if v.lstrip("-").isdigit() else f


def read_csv_with_settings(path):
    """``(settings, rows, complete, ours)`` of a sweep CSV: the settings block (``None`` if there
    is none), the rows (numbers as floats/ints, ``True``/``False`` as bools), and
    whether every row was whole (a last row cut short by an interrupted write, or a row with
    missing fields, is dropped and ``complete`` is False), and whether the file opens with the
    lisfem header (``ours``)."""
    with open(os.fspath(path), newline="") as fh:
        text = fh.read()
    lines = text.splitlines(keepends=True)
    settings, marker, k = None, False, 0
    while k < len(lines) and lines[k].startswith("#"):
        line = lines[k].rstrip("\r\n")
        if line == MARKER:
            marker = True
        elif line.startswith("# settings: "):
            try:
                settings = json.loads(line[len("# settings: "):])
            except ValueError:
                settings = None
        k += 1
    body = lines[k:]
    complete = True
    if body and not body[-1].endswith("\n"):       # the last write was cut short
        body = body[:-1]
        complete = False
    rows = []
    reader = _csv.DictReader(body)
    for row in reader:
        if None in row or any(v is None for v in row.values()):   # too many / too few fields
            complete = False
            continue
        rows.append({k2: _parse(v) for k2, v in row.items()})
    return (settings if marker else None), rows, complete, marker


def read_units(path) -> dict:
    """The ``# units:`` block of a sweep CSV (:func:`units_block`: ``columns`` and
    ``settings``, each name -> ``"radian"``/``"degree"`` for the angle-valued ones), ``{}``
    when it has none (written before lisfem had it, or without angles)."""
    with open(os.fspath(path), newline="") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            if line.startswith(UNITS):
                return json.loads(line[len(UNITS):])
    return {}


def read_csv(path) -> list:
    """Rows of a sweep CSV.

    Parameters
    ----------
    path : path
        A CSV written by a lisfem sweep.

    Returns
    -------
    list of dict
        One dict per row: numbers as floats or ints, ``True``/``False`` as bools.

    Raises
    ------
    OSError
        The file cannot be read.
    """
    return read_csv_with_settings(path)[1]


def append_row(path, row, rows_so_far, settings=None) -> None:
    """Append ``row``; rewrite the file (atomically) if it brings new columns."""
    path = os.fspath(path)
    header = None
    if os.path.exists(path) and os.path.getsize(path) > 0:
        with open(path, newline="") as fh:
            for line in fh:
                if not line.startswith("#"):
                    header = next(_csv.reader([line]), None)
                    break
    if header is None or not set(row) <= set(header):
        write_rows(path, rows_so_far, settings)
        return
    with open(path, "a", newline="") as fh:
        w = _csv.DictWriter(fh, fieldnames=header, restval="")
        w.writerow({k: _fmt(v) for k, v in row.items()})
        fh.flush()
        os.fsync(fh.fileno())


def _differences(old, new, prefix="") -> list:
    """``key: old vs new`` for every setting that differs (floats with a relative tolerance)."""
    out = []
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            if k not in old:
                out.append(f"{prefix}{k}: (absent) vs {new[k]!r}")
            elif k not in new:
                out.append(f"{prefix}{k}: {old[k]!r} vs (absent)")
            else:
                out += _differences(old[k], new[k], f"{prefix}{k}.")
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new)):
            out += _differences(a, b, f"{prefix}{i}.")
        return out
    if not same_value(old, new):
        out.append(f"{prefix.rstrip('.')}: {old!r} vs {new!r}")
    return out


class CSVLock:
    """``<csv>.lock`` (O_EXCL): one writer per sweep CSV; a lock left by a dead process on this
    host is taken over."""

    def __init__(self, path):
        self.path = os.fspath(path) + ".lock"
        self.fd = None

    def __enter__(self):
        import socket
        me = f"{socket.gethostname()} {os.getpid()}"
        for _ in range(2):
            try:
                self.fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                os.write(self.fd, me.encode())
                return self
            except FileExistsError:
                try:
                    with open(self.path) as fh:
                        host, pid = fh.read().split()
                    pid = int(pid)
                except (OSError, ValueError):
                    host, pid = "?", -1
                if host == socket.gethostname() and pid > 0 and not _alive(pid):
                    log.warning("removing the stale lock %s (process %d is gone)", self.path, pid)
                    try:
                        os.remove(self.path)
                    except FileNotFoundError:
                        pass
                    continue
                raise SweepCSVError(
                    f"{self.path[:-5]}: another sweep (process {pid} on {host}) is writing this "
                    f"CSV; wait for it, or delete {self.path} if that process is not running"
                ) from None
        raise SweepCSVError(f"cannot lock {self.path[:-5]}")   # pragma: no cover

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
            try:
                os.remove(self.path)
            except FileNotFoundError:
                pass
        return False


def _alive(pid) -> bool:
    """Whether process ``pid`` still runs. A zombie (killed, not yet reaped by its parent: in a
    container whose first process reaps nothing, a SIGKILLed sweep's workers stay so) holds no
    lock, so on Linux it counts as gone (its state in ``/proc/<pid>/stat``)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def rows_to_resume(csv, settings, parameter, resume, force):
    """Rows to reuse from ``csv`` (``resume``/``force`` as in
    :func:`lisfem.studies.line_sweep.sweep_line`), after the checks: a CSV lisfem did not write
    raises :class:`SweepCSVError`, and so, when resuming, does one without a settings block or
    made with other settings."""
    path = os.fspath(csv)
    if not os.path.exists(path) or os.path.getsize(path) == 0:
        return []
    old, rows, complete, ours = read_csv_with_settings(path)
    if not ours:
        raise SweepCSVError(
            f"{path}: this CSV was not written by a lisfem sweep (no '{MARKER}' header); "
            f"lisfem will not overwrite it: choose another file name, or delete it")
    if force or not resume:
        return []
    if old is None:
        raise SweepCSVError(f"{path}: the CSV has no settings block, so its rows cannot be "
                            f"matched to this sweep; use --force (force=True) to start anew")
    diff = _differences(old, plain_value(settings))
    if diff:
        raise SweepCSVError(
            f"{path} was made with other settings ({'; '.join(diff[:6])}"
            f"{'; ...' if len(diff) > 6 else ''}: in the file vs now); its rows are not answers "
            f"for this sweep. Use --force (force=True) to start a new file, or another --csv")
    if not complete:
        log.warning("%s: a partial row (an interrupted write) is dropped and recomputed", path)
    return [r for r in rows if parameter in r]


#: relative tolerance of matching swept values (and settings) with those in a CSV
MATCH_RTOL = 1e-9


def same_value(a, b) -> bool:
    """Whether two swept values (or settings) match: numbers to a relative :data:`MATCH_RTOL`,
    anything else (and booleans, None) exactly."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a == b
    try:
        return math.isclose(float(a), float(b), rel_tol=MATCH_RTOL, abs_tol=0.0)
    except (TypeError, ValueError):
        return a == b
