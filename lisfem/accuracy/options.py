"""The accuracy loop's options, one frozen record (as :class:`lisfem.solver.SolverOptions` is
the solver's).

:func:`lisfem.solve_with_error` and the sweeps (:func:`lisfem.sweep`) take
``options=AccuracyOptions(...)`` next to ``solver=SolverOptions(...)``. The old keywords
(``accuracy=``, ``max_edges=``, ``coarse=``, ... and the solver's ``tol=``, ``spacing=``, ...)
still work: :func:`split_options` maps them onto the two records, in this one place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Mapping

import numpy as np

__all__ = ["AccuracyOptions", "DEFAULT_MAX_EDGES", "split_options"]

#: the largest number of edges per interface :func:`lisfem.solve_with_error` refines to for an
#: accuracy target (a cap; the result says when it stopped there)
DEFAULT_MAX_EDGES = 8192

#: edges per interface of the first (coarsest) level
DEFAULT_COARSE = 8


def check_accuracy(accuracy) -> None:
    """Raise ``ValueError`` unless ``accuracy`` is None, a positive finite number, or a
    mapping name -> positive finite absolute tolerance."""
    if accuracy is None:
        return
    vals = accuracy.values() if isinstance(accuracy, Mapping) else [accuracy]
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) \
                or not math.isfinite(v) or not v > 0:
            raise ValueError(f"accuracy must be a positive number (or a mapping name -> "
                             f"positive absolute tolerance), got {accuracy!r}")


def absolute_tolerances(accuracy, names, best) -> dict:
    """name -> absolute tolerance: ``accuracy`` relative to ``|best[name]|`` for each of
    ``names``, or a mapping of absolute tolerances (checked against ``best``'s names)."""
    if isinstance(accuracy, Mapping):
        out = {}
        for n, t in accuracy.items():
            if n not in best:
                raise ValueError(f"accuracy names {n!r}, which is not measured here; known: "
                                 f"{', '.join(sorted(best))}")
            out[n] = float(t)
        return out
    return {n: float(accuracy) * abs(best[n]) for n in names if n in best}


def missed_targets(targets, errors) -> dict:
    """name -> ``(estimated error, tolerance)`` of each target whose error is above its
    tolerance (or missing or NaN: not estimated counts as missed)."""
    return {n: (errors.get(n, math.inf), t) for n, t in targets.items()
            if not errors.get(n, math.inf) <= t}


def _whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _positive(value) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value) and value > 0)


@dataclass(frozen=True)
class AccuracyOptions:
    """Options of the accuracy loop (:func:`lisfem.solve_with_error`).

    Parameters
    ----------
    accuracy : float or mapping or None, default None
        The target. A number ``A``: every reported quantity's estimated error at most
        ``A |best|`` (relative, dimensionless). A mapping ``{name: tol}``: absolute tolerances
        (in each quantity's unit) of the named quantities only. None: no target; the scene is
        solved coarse to fine up to its own mesh.
    max_edges : int or None, default 8192 (:data:`DEFAULT_MAX_EDGES`)
        With a target: never refine to more than this many edges on a curve. None: no cap.
    max_seconds : float or None, default None
        With a target: start no finer level after this many seconds of wall time.
        None: no limit.
    coarse : int, default 8
        Edges per interface of the first (coarsest) level.
    levels : int, default 3
        How many of the finest levels the Richardson estimates use (at least 2).
    order : float or None, default 2.0
        The convergence order the estimates assume (2 for straight edges, 4 for circular
        arcs: :attr:`lisfem.model.elements.Element.order`); None takes the observed order.

    Raises
    ------
    ValueError
        A field out of range, named in the message.
    """

    accuracy: object = None
    max_edges: int | None = DEFAULT_MAX_EDGES
    max_seconds: float | None = None
    coarse: int = DEFAULT_COARSE
    levels: int = 3
    order: float | None = 2.0

    def __post_init__(self):
        check_accuracy(self.accuracy)
        if isinstance(self.accuracy, Mapping):     # a private copy: the record stays as built
            object.__setattr__(self, "accuracy", dict(self.accuracy))
        if self.max_edges is not None and not (_whole(self.max_edges) and self.max_edges >= 1):
            raise ValueError(f"AccuracyOptions.max_edges must be a positive whole number or "
                             f"None, got {self.max_edges!r}")
        if self.max_seconds is not None and not _positive(self.max_seconds):
            raise ValueError(f"AccuracyOptions.max_seconds must be a positive number of "
                             f"seconds or None, got {self.max_seconds!r}")
        if not (_whole(self.coarse) and self.coarse >= 1):
            raise ValueError(f"AccuracyOptions.coarse must be a positive whole number of "
                             f"edges, got {self.coarse!r}")
        if not (_whole(self.levels) and self.levels >= 2):
            raise ValueError(f"AccuracyOptions.levels must be a whole number of at least 2, "
                             f"got {self.levels!r}")
        if self.order is not None and not _positive(self.order):
            raise ValueError(f"AccuracyOptions.order must be a positive number or None, got "
                             f"{self.order!r}")

    @classmethod
    def resolve(cls, options: "AccuracyOptions | None" = None,
                **keywords) -> "AccuracyOptions":
        """``options`` (default: the defaults) with ``keywords`` put in, ``None`` included
        (``max_edges=None`` means no cap). Raises ``TypeError`` naming an unknown keyword or
        an ``options`` that is not an AccuracyOptions."""
        if options is not None and not isinstance(options, cls):
            raise TypeError(f"options must be an AccuracyOptions, got "
                            f"{type(options).__name__}")
        unknown = sorted(set(keywords) - set(cls.names()))
        if unknown:
            raise TypeError(f"unknown accuracy option(s) {unknown}; AccuracyOptions has "
                            f"{list(cls.names())}")
        return (options or cls()).replace(**keywords)

    @classmethod
    def names(cls) -> tuple:
        """The field names, in order."""
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes) -> "AccuracyOptions":
        """A copy with ``changes`` (field name -> value), validated again."""
        return replace(self, **changes)


def split_options(options=None, solver=None, keywords: Mapping | None = None):
    """``(AccuracyOptions, SolverOptions)`` of an entry point's ``options``, ``solver`` and
    old keywords: the one place the compatibility keywords are mapped onto the records.

    Parameters
    ----------
    options : AccuracyOptions or SolverOptions or None
        The accuracy record. A SolverOptions here (the form before the accuracy record
        existed) is taken as ``solver``.
    solver : SolverOptions or None
        The solver record.
    keywords : mapping
        Old keywords: names of AccuracyOptions fields override ``options`` (``None``
        included), names of SolverOptions fields override ``solver`` (``None`` ignored).

    Returns
    -------
    tuple of (AccuracyOptions, SolverOptions)

    Raises
    ------
    TypeError
        An unknown keyword, a record of the wrong type, or a SolverOptions given both as
        ``options`` and as ``solver``.
    ValueError
        A value out of range (the records' own checks).
    """
    from lisfem.solver.options import SolverOptions
    keywords = dict(keywords or {})
    if isinstance(options, SolverOptions):
        if solver is not None:
            raise TypeError("options is a SolverOptions and solver is given too: pass the "
                            "AccuracyOptions as options and the SolverOptions as solver")
        options, solver = None, options
    acc_names, solver_names = set(AccuracyOptions.names()), set(SolverOptions.names())
    unknown = sorted(set(keywords) - acc_names - solver_names)
    if unknown:
        raise TypeError(f"unknown solver or accuracy option(s) {unknown}; AccuracyOptions "
                        f"has {list(AccuracyOptions.names())}, SolverOptions has "
                        f"{list(SolverOptions.names())}")
    acc = AccuracyOptions.resolve(options, **{k: v for k, v in keywords.items()
                                              if k in acc_names})
    opts = SolverOptions.resolve(solver, **{k: v for k, v in keywords.items()
                                            if k in solver_names})
    return acc, opts
