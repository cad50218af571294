"""Values with their errors as numbers of the ``uncertainties`` package, to propagate onward.

``to_uncertainties(result)`` turns a lisfem result into ``uncertainties`` numbers (the optional
extra ``pip install 'lisfem[uncertainties]'``):

- :class:`~lisfem.accuracy.loop.ErrorEstimate`: ``{name: ufloat(best(name), error(name))}`` for
  every estimated quantity (energy, ``pressure_<body>``, the problem kind's measures). The errors
  are the estimator's discretisation errors, treated as independent standard deviations.
- :class:`~lisfem.studies.fitting.FitResult`: ``{parameter: value}`` *correlated* by the fit's
  covariance (``uncertainties.correlated_values``), so a function of several fitted parameters
  gets the right error.
- :class:`~lisfem.solver.sensitivity.Sensitivities`: ``{quantity: {parameter: ufloat}}``, the
  derivatives with their estimated errors (nan where none was estimated).
- :class:`~lisfem.studies.line_sweep.SweepResult`: ``{quantity: uarray}``, one array per
  estimated column, in row order (the best estimate with an accuracy target, else the finest
  value; a failed row is nan ± nan).
- a mapping (a JSON record of ``lisfem run --json``, a sweep row, the LIS block): every numeric
  ``<key>`` that has a ``<key>_error`` sibling, nested mappings kept as nested dicts.

A quantity without an error estimate is left out, never given a zero error. Each number's
``tag`` is its name. ``names=`` keeps only those names (an unknown one is a ``KeyError``).
Uses the well-kept ``uncertainties`` package (linear error propagation with correlations)
rather than a hand-written one; imported only when called.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

EXTRA = "uncertainties"


def _package():
    try:
        import uncertainties
        from uncertainties import unumpy
    except ImportError:
        raise ImportError("lisfem.io.uncertain needs the uncertainties package, which is not "
                          f"installed: pip install 'lisfem[{EXTRA}]' (or pip install "
                          "uncertainties)") from None
    return uncertainties, unumpy


def _ufloat(u, name, value, error):
    value, error = float(value), float(error)
    if error < 0:
        raise ValueError(f"{name}: a negative error ({error!r}) is not a standard deviation")
    return u.ufloat(value, error, tag=name)


def _select(out: dict, names, what: str) -> dict:
    if names is None:
        return out
    missing = [n for n in names if n not in out]
    if missing:
        raise KeyError(f"{what} has no value with an error named {', '.join(map(repr, missing))}"
                       f"; known: {', '.join(out) or '(none)'}")
    return {n: out[n] for n in names}


def _from_mapping(u, data: Mapping) -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            sub = _from_mapping(u, value)
            if sub:
                out[key] = sub
            continue
        err = data.get(f"{key}_error")
        if err is None or isinstance(value, (bool, str)) or isinstance(err, (bool, str)):
            continue
        if isinstance(value, (int, float, np.integer, np.floating)):
            out[key] = _ufloat(u, key, value, err)
    return out


def to_uncertainties(result, names=None) -> dict:
    """Values of ``result`` with their errors as ``uncertainties`` numbers (module docstring).

    Parameters
    ----------
    result : ErrorEstimate, FitResult, Sensitivities, SweepResult or mapping
        What to export: the estimated quantities, the fitted parameters (correlated by the fit's
        covariance), the derivatives, a sweep's estimated columns, or a record whose numeric
        ``<key>`` has a ``<key>_error`` sibling.
    names : iterable of str, optional
        Keep only these names (an unknown one is a ``KeyError`` listing the known ones).

    Returns
    -------
    dict
        Name -> ``uncertainties`` number (``ufloat``; a ``uarray`` per sweep column; a dict per
        quantity for sensitivities and for nested mappings), each tagged with its name, in the
        unit of the value it comes from.

    Raises
    ------
    ImportError
        ``uncertainties`` is not installed (the message names the extra).
    TypeError
        A result it does not know.
    ValueError
        A negative error, or a fit whose covariance is not finite.
    """
    from lisfem.accuracy.loop import ErrorEstimate
    from lisfem.solver.sensitivity import Sensitivities
    from lisfem.studies.fitting import FitResult
    from lisfem.studies.line_sweep import SweepResult
    u, unumpy = _package()
    if isinstance(result, ErrorEstimate):
        out = {n: _ufloat(u, n, result.best(n), result.error(n)) for n in result.best_values}
        return _select(out, names, "the ErrorEstimate")
    if isinstance(result, FitResult):
        cov = np.asarray(result.covariance, dtype=float)
        if not np.all(np.isfinite(cov)):
            raise ValueError(f"the fit's covariance is not finite ({result.message}): its "
                             "parameters have no errors to export")
        values = [float(result.params[n]) for n in result.names]
        out = dict(zip(result.names, u.correlated_values(values, cov, tags=list(result.names))))
        return _select(out, names, "the FitResult")
    if isinstance(result, Sensitivities):
        out = {q: {p: _ufloat(u, f"d{q}/d{p}", v, result.error(q, p)) for p, v in d.items()}
               for q, d in result.items()}
        return _select(out, names, "the Sensitivities")
    if isinstance(result, SweepResult):
        out = {}
        for col in result.estimated_columns():
            best = f"{col}_best" if any(f"{col}_best" in r for r in result.rows) else col
            v, e = result.column(best), result.column(f"{best}_error")
            v[~result.success] = math.nan
            e[~result.success | ~np.isfinite(v)] = math.nan
            if np.any(e < 0):
                raise ValueError(f"{best}: a negative error is not a standard deviation")
            out[col] = unumpy.uarray(v, e)
        return _select(out, names, "the SweepResult")
    if isinstance(result, Mapping):
        return _select(_from_mapping(u, result), names, "the mapping")
    raise TypeError(f"to_uncertainties takes an ErrorEstimate, FitResult, Sensitivities, "
                    f"SweepResult or a mapping with <key>_error entries, not "
                    f"{type(result).__name__}")

