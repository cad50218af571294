"""The solver's options, one frozen record passed through every entry point.

``newton``, ``minimize``, ``solve_levels``, ``solve_with_error``, ``sweep`` and the datafile
``Engine`` take ``options=SolverOptions(...)``; each hands the same record down (replacing only
what it must, e.g. no stability check on the intermediate solves of a continuation), so an
option set once reaches every Newton iteration. The old keywords (``tol=``, ``spacing=``, ...)
still work: they override the record's fields (:meth:`SolverOptions.resolve`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

__all__ = ["SolverOptions"]


@dataclass(frozen=True)
class SolverOptions:
    """Options of the Newton/KKT solver.

    Parameters
    ----------
    tol : float, default 1e-10
        Convergence: the scaled KKT residual (dimensionless).
    vol_rtol : float, default 1e-12
        Convergence: volume (and constraint-term) error relative to the target.
    max_iter : int, default 50
        Newton iterations per mesh level.
    spacing : bool, default True
        Equal-edge rows on each chain (False: every coordinate free, Surface Evolver's
        ``hessian_normal off``).
    check_stability : bool, default True
        The saddle check on the reported solution (reduced Hessian eigenvalue).

    Raises
    ------
    ValueError
        A non-positive tolerance or a ``max_iter`` below 1.
    """

    tol: float = 1e-10
    vol_rtol: float = 1e-12
    max_iter: int = 50
    spacing: bool = True
    check_stability: bool = True

    def __post_init__(self):
        for name in ("tol", "vol_rtol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"SolverOptions.{name} must be a positive number, got {v!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ValueError(f"SolverOptions.max_iter must be a positive integer, got "
                             f"{self.max_iter!r}")

    def replace(self, **changes) -> "SolverOptions":
        return replace(self, **changes)

    @classmethod
    def names(cls) -> tuple:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def resolve(cls, options: "SolverOptions | None" = None, **keywords) -> "SolverOptions":
        """``options`` (default: the defaults) with the given keywords that are not ``None``
        put in (the compatibility path of the old keywords). Raises ``TypeError`` naming an
        unknown keyword."""
        unknown = set(keywords) - set(cls.names())
        if unknown:
            raise TypeError(f"unknown solver option(s) {sorted(unknown)}; SolverOptions has "
                            f"{list(cls.names())}")
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise TypeError(f"options must be a SolverOptions, got {type(base).__name__}")
        changes = {k: v for k, v in keywords.items() if v is not None}
        return base.replace(**changes) if changes else base
