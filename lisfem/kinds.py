"""Problem kinds: the hooks a layer on top of the core fills for the scenes it knows.

The core (scene, assembly, solver, mesh, extrapolation, sweeps) names no body, landmark or
interface. A layer that does (``lisfem.lis`` for droplets on liquid-infused surfaces) registers a
:class:`ProblemKind` when it is imported; the core asks :func:`kind_of` for a scene's kind and
calls its hooks:

``measure(solution)``      the measured quantities of a solution (a record with ``asdict()`` or
                           a mapping); used by ``solve_with_error(measure="auto")`` and sweeps
``diagnose(scene)``        texts naming conditions under which the scene has no equilibrium;
                           appended to a failed solve's message (:func:`lisfem.diagnose`)
``estimated``              measured names whose Richardson extrapolation gets sweep columns
``sweep_columns(row, scene)``  extra sweep columns computed from a finished row (a dict)

The core never imports a layer: a kind is known once its layer has been imported (``lisfem.lis``
is imported by its builders, by ``lisfem.measure_lis`` and by the datafile reader).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["ProblemKind", "register", "kind_of", "registered"]


@dataclass(frozen=True)
class ProblemKind:
    """A kind of problem and its hooks (see the module docstring); every hook may be None."""

    name: str
    matches: Callable            # scene -> bool
    measure: Callable | None = None
    diagnose: Callable | None = None
    estimated: tuple = ()
    sweep_columns: Callable | None = None


_KINDS: dict = {}


def register(kind: ProblemKind) -> ProblemKind:
    """Add ``kind`` (replacing one of the same name); returns it."""
    _KINDS[kind.name] = kind
    return kind


def registered() -> tuple:
    """The registered kinds, in the order of registration."""
    return tuple(_KINDS.values())


def kind_of(scene) -> ProblemKind | None:
    """The first registered kind whose ``matches(scene)`` is true (None if none is)."""
    for kind in _KINDS.values():
        if kind.matches(scene):
            return kind
    return None
