"""Problem kinds: the hooks a layer on top of the core fills for the scenes it knows.

The core (scene, assembly, solver, mesh, extrapolation, sweeps) names no body, landmark or
interface. A layer that does (``lisfem.lis`` for droplets on liquid-infused surfaces) defines a
:class:`ProblemKind` (importing the layer registers nothing; see "Registration is explicit"
below); the core asks :func:`kind_of` for a scene's kind and calls its hooks:

``measure(solution)``      the measured quantities of a solution (a record with ``asdict()`` or
                           a mapping); used by ``solve_with_error(measure="auto")`` and sweeps
``diagnose(scene)``        texts naming conditions under which the scene has no equilibrium;
                           appended to a failed solve's message (:func:`lisfem.diagnose`)
``estimated``              measured names whose Richardson extrapolation gets sweep columns
``targeted``               measured names a relative accuracy target applies to (with the energy
                           and the pressures); None: the ``estimated`` names
``sweep_columns(row, scene)``  extra sweep columns computed from a finished row (a dict)
``report(scene, pressures, estimate)``  the kind's JSON block (a dict, or None), written under
                           ``report_key`` by ``lisfem run``
``summary_lines(block)``   the printed summary lines of that block
``degree_columns``         sweep columns shown in degrees: printed name -> column (radians)
``datafile_parameters(values, overrides)``  ``(metadata, problems)`` from a datafile's
                           PARAMETERs (name -> value as written): entries for ``scene.metadata``
                           and ``(parameter, message)`` for each bad value
``builder``                the kind's scene builder (keyword arguments), for front ends
``modules``                name -> module path of the kind's tools (the LIS figures and paper
                           checks of ``lisfem reproduce``; ``"sensitivity"``: the hooks of
                           :mod:`lisfem.solver.sensitivity`), see :meth:`module`
``check_fit(scene, data, free, builder)``  why a fit of ``free`` to ``data`` (name ->
                           ``(value, sigma)``, angles in radians) cannot succeed, or None;
                           asked by :func:`lisfem.studies.fitting.fit` after the first
                           equilibrium (``scene``), and the fit stops with the text as its error
``fit_note(scene, data)``  a text appended to the message of a fit whose data are out of reach
                           (as many data as free parameters, not matched), or None
``cost_columns``           measured name -> label: the estimated errors the printed "what
                           accuracy cost" table shows per level (an angle in degrees, by
                           :mod:`lisfem.model.units`); empty: the energy and two pressures
``plot_quantities``        measured names a sweep plot shows by default, the first the rows
                           have (:func:`lisfem.io.sweep_plot.plot_sweep`; then the energy)
``labels``                 quantity name -> its mathtext symbol (no ``$``) in figures, where
                           the name alone does not give it (:mod:`lisfem.io.labels`)
``scene_figure(scene)``    what a scene plot shows of this kind (:mod:`lisfem.io.scene_plot`):
                           a dict with any of ``title`` (what the scene is, mathtext allowed),
                           ``names`` (interface name -> the legend's display name) and ``zoom``
                           (boxes ``(x0, x1, y0, y1)`` in scene coordinates, each drawn as an
                           inset: where the physics of interest is too small to see)
``commands``               the ``lisfem`` subcommands that serve this kind (found with
                           :func:`for_command`): ``lisfem lis`` solves the ``builder``'s scene,
                           ``lisfem reproduce`` runs the kind's ``figures`` and ``paper`` modules
``command_defaults``       builder keyword -> default of the builder subcommand's option
                           (``--theta-o``), in command-line units: an angle-named keyword
                           (:mod:`lisfem.model.units`) in degrees, converted to radians for
                           the builder
``check_arguments(values)``  the builder subcommand's values (keyword -> number, command-line
                           units) checked before the build; raises ValueError naming the
                           argument (the Neumann sum in degrees, say)

Registration is explicit: :func:`register` adds a kind, and the package declares its own
layers' kinds in ``lisfem.PROBLEM_KINDS`` (kind name -> ``"module:attribute"``), which
:func:`registered` and :func:`kind_of` load on first use. So a scene built by hand gets its
kind's measurements without any import of the layer by the caller, and the core imports no
layer (the declaration is a name, resolved only when a kind is asked for).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import import_module
from typing import Callable, Mapping

__all__ = ["ProblemKind", "register", "kind_of", "registered", "get", "for_command"]


@dataclass(frozen=True)
class ProblemKind:
    """A kind of problem and its hooks (see the module docstring); every hook may be None.

    Parameters
    ----------
    name : str
        The kind's name (``"lis_droplet"``).
    matches : callable
        ``matches(scene) -> bool``: is the scene of this kind.
    measure : callable, optional
        ``measure(solution)``: the measured quantities.
    diagnose : callable, optional
        ``diagnose(scene)``: texts naming conditions under which there is no equilibrium.
    estimated : tuple of str, default ()
        Measured names whose Richardson extrapolation gets sweep columns.
    targeted : tuple of str, optional
        Measured names a relative accuracy target applies to, besides the energy and the
        pressures (:func:`lisfem.accuracy.loop.reported_names`); None: ``estimated``.
    sweep_columns : callable, optional
        ``sweep_columns(row, scene)``: extra sweep columns.
    report_key : str, optional
        The JSON key of ``report``'s block.
    report : callable, optional
        ``report(scene, pressures, estimate)``: the kind's JSON block.
    summary_lines : callable, optional
        ``summary_lines(block)``: the printed summary lines of that block.
    degree_columns : mapping, optional
        Sweep columns shown in degrees: printed name -> column (radians).
    datafile_parameters : callable, optional
        ``datafile_parameters(values, overrides)``: ``(metadata, problems)`` from a datafile's
        PARAMETERs.
    builder : callable, optional
        The kind's scene builder (keyword arguments), for front ends.
    modules : mapping, optional
        Name -> module path of the kind's tools (:meth:`module`).
    check_fit : callable, optional
        ``check_fit(scene, data, free, builder)``: why a fit cannot succeed, or None.
    fit_note : callable, optional
        ``fit_note(scene, data)``: a text for the message of a fit out of reach, or None.
    cost_columns : mapping, optional
        Measured name -> label of the "what accuracy cost" table's error columns.
    plot_quantities : tuple of str, default ()
        Measured names a sweep plot shows by default.
    labels : mapping, optional
        Quantity name -> mathtext symbol in figures.
    scene_figure : callable, optional
        ``scene_figure(scene) -> dict``: a scene plot's ``title``, ``names``, ``zoom``.
    commands : tuple of str, default ()
        The ``lisfem`` subcommands that serve this kind (:func:`for_command`).
    command_defaults : mapping, optional
        Builder keyword -> default of the builder subcommand's option, in command-line units.
    check_arguments : callable, optional
        ``check_arguments(values)``: checks the builder subcommand's values before the build,
        raising ValueError naming the argument.
    """

    name: str
    matches: Callable            # scene -> bool
    measure: Callable | None = None
    diagnose: Callable | None = None
    estimated: tuple = ()
    targeted: tuple | None = None
    sweep_columns: Callable | None = None
    report_key: str | None = None
    report: Callable | None = None
    summary_lines: Callable | None = None
    degree_columns: Mapping = field(default_factory=dict)
    datafile_parameters: Callable | None = None
    builder: Callable | None = None
    modules: Mapping = field(default_factory=dict)
    check_fit: Callable | None = None
    fit_note: Callable | None = None
    cost_columns: Mapping = field(default_factory=dict)
    plot_quantities: tuple = ()
    labels: Mapping = field(default_factory=dict)
    scene_figure: Callable | None = None
    commands: tuple = ()
    command_defaults: Mapping = field(default_factory=dict)
    check_arguments: Callable | None = None

    def module(self, name: str):
        """The kind's module ``name`` (``modules``: name -> module path, imported on first use;
        e.g. the LIS figures for ``lisfem reproduce``)."""
        try:
            return import_module(self.modules[name])
        except KeyError:
            raise KeyError(f"problem kind {self.name!r} has no module {name!r}; it has "
                           f"{sorted(self.modules)}") from None


_KINDS: dict = {}


def register(kind: ProblemKind) -> ProblemKind:
    """Add ``kind`` to the registry, replacing one of the same name.

    Parameters
    ----------
    kind : ProblemKind

    Returns
    -------
    ProblemKind
        ``kind`` itself.
    """
    _KINDS[kind.name] = kind
    return kind


def _load_declared() -> None:
    """Register the kinds the package declares (``lisfem.PROBLEM_KINDS``) not yet known."""
    import lisfem
    for name, where in getattr(lisfem, "PROBLEM_KINDS", {}).items():
        if name not in _KINDS:
            module, _, attr = where.partition(":")
            register(getattr(import_module(module), attr))


def registered() -> tuple:
    """The registered kinds (the declared ones first loaded), in the order of registration."""
    _load_declared()
    return tuple(_KINDS.values())


def get(name: str) -> ProblemKind:
    """The kind called ``name`` (``KeyError`` naming the known ones otherwise)."""
    _load_declared()
    try:
        return _KINDS[name]
    except KeyError:
        raise KeyError(f"no problem kind {name!r}; known: {sorted(_KINDS)}") from None


def kind_of(scene) -> ProblemKind | None:
    """The first registered kind whose ``matches(scene)`` is true (None if none is).

    The kinds already registered are asked first, then the declared ones not yet loaded, one
    at a time in their declared order, and the search stops at the first match: the same kind
    as loading them all first (those would be registered after the present ones, in that
    order), without importing the modules of kinds the scene is not (the first sensitivity
    call on an LIS scene imported the exact scenes' measures, ~20% of its time in a second
    process, docs/benchmarks.md)."""
    for kind in list(_KINDS.values()):
        if kind.matches(scene):
            return kind
    import lisfem
    for name, where in getattr(lisfem, "PROBLEM_KINDS", {}).items():
        if name in _KINDS:
            continue
        module, _, attr = where.partition(":")
        kind = register(getattr(import_module(module), attr))
        if kind.matches(scene):
            return kind
    return None


def for_command(command: str) -> ProblemKind:
    """The registered kind that lists ``command`` (a ``lisfem`` subcommand) in its ``commands``
    (``KeyError`` naming the subcommands the kinds serve otherwise)."""
    for kind in registered():
        if command in kind.commands:
            return kind
    served = sorted(c for k in _KINDS.values() for c in k.commands)
    raise KeyError(f"no problem kind serves the subcommand {command!r}; the kinds serve "
                   f"{served}")


def report_with_errors(m: dict, estimate, angles=(), skip=()) -> dict:
    """A kind's ``report`` block from its measured values ``m`` (a dict, changed in place and
    returned): with an :class:`~lisfem.accuracy.ErrorEstimate`, every quantity it estimates
    (but those in ``skip``) gets its value from it, the best estimate with an accuracy target
    (``estimate.best``), else the finest level's (``estimate.value``), and a sibling
    ``<key>_error`` (same unit); each of ``angles`` in ``m`` (radians) also gets ``<key>_deg``
    and, if estimated, ``<key>_deg_error`` (degrees)."""
    import math
    errors = {}
    if estimate is not None:
        target = estimate.accuracy is not None
        have = estimate.best_values if target else estimate.estimates
        for k in list(m):
            if k in have and m[k] is not None and k not in skip:
                m[k] = estimate.best(k) if target else estimate.value(k)
                errors[k] = estimate.error(k) if target else estimate.finest_error(k)
    for k in list(m):
        if k in errors:
            m[k + "_error"] = errors[k]
    for k in angles:
        if k in m:
            m[k + "_deg"] = None if m[k] is None else math.degrees(m[k])
            if k in errors:
                m[k + "_deg_error"] = math.degrees(errors[k])
    return m
