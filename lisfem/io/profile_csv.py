"""Measured profile points from a CSV file, for fits (:class:`lisfem.studies.fitting.Profile`).

The file: a header line naming the columns, then one point a line.

    # a comment line (anywhere; blank lines too are skipped)
    x, y, sigma
    0.0, -0.5942, 0.002
    0.1, -0.5893, 0.002

- ``x`` and ``y`` are the point's coordinates in the scene's frame and length unit (the
  axisymmetric model: ``x`` the radius ``r``, ``y`` the height ``z``); ``sigma`` (optional) the
  1-sigma uncertainty of the point's distance to the interface, in the same unit. Column names
  are matched without regard to case or surrounding spaces; other columns are ignored; the
  separator is a comma.
- Every value must be a finite number and every sigma positive. A bad row, a missing column,
  a NaN or an infinity is an :class:`ProfileFileError` (an ``InputError``) naming the file, the
  line (1-based) and what is wrong.

Read with the standard library's ``csv`` module (quoting and spaces as spreadsheets write them):
no dependency for a few columns of numbers.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from lisfem.model.validation import InputError

#: the columns a profile file must have, and the optional one
REQUIRED = ("x", "y")
OPTIONAL = ("sigma",)


class ProfileFileError(InputError):
    """A profile CSV file that cannot be read (the message names file and line)."""


@dataclass(frozen=True)
class ProfilePoints:
    """The points of a profile file.

    points : (k, 2) array of float, in the file's order
    sigma  : (k,) array of float, or None when the file has no ``sigma`` column
    path   : the file read
    lines  : (k,) the 1-based line of each point in the file
    """

    points: np.ndarray
    sigma: np.ndarray | None
    path: str
    lines: tuple


def read_profile_csv(path) -> ProfilePoints:
    """The points (and sigmas, if the file has them) of the profile file ``path`` (module
    docstring); :class:`ProfileFileError` naming file and line for anything wrong."""
    path = str(path)
    try:
        fh = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise ProfileFileError(f"{path}: cannot read the profile file: "
                               f"{exc.strerror or exc}") from None
    with fh:
        try:
            rows = [(i + 1, row) for i, row in enumerate(csv.reader(fh))]
        except (csv.Error, UnicodeDecodeError) as exc:
            raise ProfileFileError(f"{path}: not a CSV file: {exc}") from None
    rows = [(n, [c.strip() for c in r]) for n, r in rows
            if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ProfileFileError(f"{path}: no header line: the first line must name the columns "
                               f"(x, y and optionally sigma)")
    head_line, header = rows[0]
    names = [c.lower() for c in header]
    for c in names:
        try:
            float(c)
        except ValueError:
            continue
        raise ProfileFileError(f"{path}:{head_line}: the first line must name the columns "
                               f"(x, y and optionally sigma), not hold numbers ({', '.join(header)})")
    dup = sorted({c for c in names if c and names.count(c) > 1})
    if dup:
        raise ProfileFileError(f"{path}:{head_line}: column {', '.join(dup)} named twice")
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise ProfileFileError(f"{path}:{head_line}: no column {' or '.join(missing)} (the "
                               f"header names {', '.join(header)}; needed: x, y, optionally "
                               f"sigma)")
    cols = [c for c in (*REQUIRED, *OPTIONAL) if c in names]
    index = {c: names.index(c) for c in cols}
    values, lines = [], []
    for n, row in rows[1:]:
        if len(row) != len(header):
            raise ProfileFileError(f"{path}:{n}: {len(row)} fields, but the header names "
                                   f"{len(header)} ({', '.join(header)})")
        point = []
        for c in cols:
            text = row[index[c]]
            try:
                v = float(text)
            except ValueError:
                raise ProfileFileError(f"{path}:{n}: column {c}: {text!r} is not a number") \
                    from None
            if not math.isfinite(v):
                raise ProfileFileError(f"{path}:{n}: column {c} is {text}: every value must be "
                                       f"a finite number")
            if c == "sigma" and not v > 0:
                raise ProfileFileError(f"{path}:{n}: sigma = {text}: a sigma must be positive")
            point.append(v)
        values.append(point)
        lines.append(n)
    if not values:
        raise ProfileFileError(f"{path}: no points after the header (line {head_line})")
    arr = np.array(values, dtype=float)
    sigma = arr[:, 2].copy() if "sigma" in cols else None
    return ProfilePoints(points=arr[:, :2].copy(), sigma=sigma, path=path, lines=tuple(lines))


def write_profile_csv(path, points, sigma=None, comment: str | None = None, digits: int = 9):
    """Write ``points`` ((k, 2)) and ``sigma`` (a number or (k,), optional) as a profile file
    that :func:`read_profile_csv` reads, with ``comment`` lines (``#``) first; numbers to
    ``digits`` significant digits."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    sig = None if sigma is None else np.broadcast_to(np.asarray(sigma, float), (len(pts),))
    with open(path, "w", encoding="utf-8", newline="") as fh:
        for line in (comment or "").splitlines():
            fh.write(f"# {line}".rstrip() + "\n")
        fh.write("x,y,sigma\n" if sig is not None else "x,y\n")
        for i, (x, y) in enumerate(pts):
            cells = [f"{x:.{digits}g}", f"{y:.{digits}g}"]
            if sig is not None:
                cells.append(f"{sig[i]:.{digits}g}")
            fh.write(",".join(cells) + "\n")
