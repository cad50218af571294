"""Solving a file: what ``lisfem run`` and ``lisfem sweep`` do with a ``.fe`` file, as
library functions.

:func:`run_file` loads a datafile, runs its READ section (as Surface Evolver does on load), then
either the given commands or lisfem's default solve, starting from the file's own PARAMETER
values when they were changed (:func:`file_start`). :func:`prepare_scene` is the scene that solve
starts from.

The default solve (:func:`solve_mode`):

* ``resolution`` given (``--resolution N``), or the file has ``PARAMETER resolution``: the mesh is
  pinned; every free curve is refined to that many edges and solved coarse to fine, and every
  reported value is the finest level's with its Richardson error estimate;
* ``accuracy`` given (``--accuracy A``, which overrides the file's ``resolution``), or neither a
  resolution nor an accuracy: the resolution keeps doubling until every reported quantity's
  estimated error is at most ``A`` relative (default :data:`DEFAULT_ACCURACY`); the reported
  values are the best estimates (extrapolated where the levels are asymptotic) with their
  errors (:func:`lisfem.accuracy.solve_with_error`, ``docs/accuracy.md``).
"""

from __future__ import annotations

import io
import logging
import sys
import time


from lisfem.evolver.datafile import load_datafile, load_fe
from lisfem.evolver.soapfilm import SurfaceFile
from lisfem.evolver.errors import FeError
from lisfem.evolver.interpreter import execute

log = logging.getLogger("lisfem.cli")

__all__ = ["load", "load_and_read", "solve_resolution", "solve_mode", "run_file", "file_start",
           "prepare_scene", "DEFAULT_ACCURACY"]

#: the accuracy target of ``lisfem run`` on a datafile without ``PARAMETER resolution`` (and
#: without ``--resolution``): relative, for the energy, every pressure and the problem kind's
#: quantities (LIS: theta_app, h, r, the pressure ratio). 1e-6 is met in about a second for the
#: bundled 2D files (64-256 edges per interface with extrapolation, see docs/accuracy.md) and is
#: well above the solver's noise floor (1e-10 relative at the default tolerance).
DEFAULT_ACCURACY = 1e-6


def load(path, sets=None, surface=False):
    """The datafile at ``path`` with the PARAMETER values ``sets`` (name -> value) changed.
    A SOAPFILM file is read only with ``surface`` (a
    :class:`~lisfem.evolver.soapfilm.SurfaceFile`, for ``lisfem check``); otherwise it is
    refused (:func:`lisfem.evolver.datafile.load_fe`: solving it is not yet supported)."""
    t0 = time.perf_counter()
    if surface:
        model = load_datafile(path, parameters=sets or None)
        if isinstance(model, SurfaceFile):
            s = model.surface
            log.info("loaded %s in %.2f s: surface model, %d vertices, %d edges, %d facets, "
                     "%d bodies", path, time.perf_counter() - t0, s.n_vertices, s.n_edges,
                     s.n_facets, len(s.bodies))
            return model
    else:
        model = load_fe(path, parameters=sets or None)
    log.info("loaded %s in %.2f s: %s model, %d vertices, %d edges, %d bodies", path,
             time.perf_counter() - t0, model.scene.model, model.scene.n_vertices,
             model.scene.n_edges, len(model.scene.bodies))
    return model


def load_and_read(path, sets, out, progress=None, model=None):
    """Load the file (unless ``model``, the string-model file already loaded) and run its READ
    section, as Surface Evolver does on load.

    Returns ``(model, engine, quit)``, ``quit`` true if the READ section ran ``quit``."""
    from lisfem.evolver.engine import Engine
    model = load(path, sets) if model is None else model
    engine = Engine(model.scene, progress=progress)
    quit_ = execute(model, list(model.read_commands), engine, out)
    return model, engine, quit_


def solve_resolution(model, resolution):
    """``--resolution`` if given, else the file's ``PARAMETER resolution`` (None: own mesh)."""
    if resolution is None:
        r = model.parameters.get("resolution")
        resolution = int(r) if r else None
    return resolution


def solve_mode(model, resolution=None, accuracy=None):
    """``(resolution, accuracy)`` of the default solve (see the module docstring): exactly one
    is not None."""
    if accuracy is not None:
        return None, accuracy
    res = solve_resolution(model, resolution)
    if res:
        return res, None
    return None, DEFAULT_ACCURACY


def run_file(path, sets=None, commands=None, resolution=None, out=None, progress=None,
             accuracy=None, element=None, refine=None, model=None, **limits):
    """Load, run the READ section, then ``commands`` or the default solve (:func:`solve_mode`;
    ``limits``: ``max_edges``, ``max_seconds`` of an accuracy target). ``element``
    (``--element``, else the file's ``ELEMENT`` line): the curves' element (converted after the
    READ section); None with an accuracy target: the cheapest for it
    (:mod:`lisfem.accuracy.element_choice`).

    Returns ``(model, engine)``; ``engine.solution`` is the last solve and, after the default
    solve, ``engine.estimate`` its :class:`~lisfem.accuracy.ErrorEstimate`.
    ``engine.by_commands`` is true when the final state is a command script's (``commands``,
    or a READ section that ran ``quit``); then ``engine.verdict`` says why its final state is
    not an equilibrium (None if it is; :meth:`~lisfem.evolver.engine.Engine.judge_final_state`)
    (docs/datafiles.md, "What a command script's exit code means").

    A SOAPFILM file (or a Surface Evolver dump) returns ``(model, run)`` instead: its
    :class:`~lisfem.evolver.soapfilm.SurfaceFile` and the
    :class:`~lisfem.evolver.solve_surface.SurfaceRun` of
    :func:`~lisfem.evolver.solve_surface.run_surface_file` (``refine``: its 1->4
    refinements; ``element`` is refused there: flat facets only). ``model``: the file already
    loaded by :func:`load` (``surface=True``) with ``sets``.
    """
    out = out if out is not None else sys.stdout
    if model is None:          # else the file loaded already (with ``sets``)
        model = load(path, sets, surface=True)
    if isinstance(model, SurfaceFile):
        from lisfem.evolver.solve_surface import run_surface_file
        if element:
            raise FeError(f"--element {element} applies to string-model curves; a SOAPFILM "
                          "file has flat triangular facets", path, *model.model_at)
        return model, run_surface_file(model, commands=commands, refine=refine, out=out,
                                       accuracy=accuracy, resolution=resolution,
                                       **{k: v for k, v in limits.items() if v is not None})
    if refine is not None:
        raise FeError("--refine applies to SOAPFILM (surface model) files; a string-model "
                      "file's mesh is set by --resolution or --accuracy", path, 0, 0)
    model, engine, quit_ = load_and_read(path, sets, out, progress, model=model)
    engine.by_commands = bool(quit_ or commands)
    if quit_:
        engine.judge_final_state()
        return model, engine
    element = element or getattr(model, "element", None)
    _check_element_on_boundaries(engine.scene, element, path)
    if commands:
        if element:
            engine.set_element(element)
        log.info("running the commands %r", commands)
        execute(model, commands, engine, out)
        engine.judge_final_state()
    else:
        _check_boundary_chains(engine.scene, path)
        res, acc = solve_mode(model, resolution, accuracy)
        log.info("default solve: %s", f"refine to {res} edges per curve ("
                 f"{'--resolution' if resolution else 'PARAMETER resolution'})" if res
                 else f"refine until the estimated errors are below {acc:g} relative")
        kw = {k: v for k, v in limits.items() if v is not None} if acc is not None else {}
        engine.solve_with_error(resolution=res, accuracy=acc, element=element,
                                start=file_start(path, model, sets), **kw)
    return model, engine


def _check_element_on_boundaries(scene, element, path):
    """Curved elements follow no parametric BOUNDARY curve: refuse them, by name, for a file
    with edges on one (the default solve's chains along a curve are straight edges)."""
    from lisfem.model.elements import element_for
    if element and (scene.edge_boundary >= 0).any() and element_for(scene.model,
                                                                      element).n_dofs:
        raise FeError(f"element {element!r} is not supported with edges ON a parametric "
                      f"BOUNDARY curve (a curved edge between two curve points does not follow "
                      f"the curve): use the default straight edges (element linear)",
                      str(path), 1, 1)


def _check_boundary_chains(scene, path):
    """The default solve rebuilds the chains along a BOUNDARY curve with new vertices at
    interpolated parameters: refuse, by name, a file whose parameters cannot be interpolated
    (they jump along the curve) before the solve meets it (a trial refinement raises)."""
    if not (scene.edge_boundary >= 0).any():
        return
    from lisfem.mesh.resampling import refine
    try:
        refine(scene)
    except ValueError as exc:
        raise FeError(f"the default solve cannot refine the edges on a BOUNDARY: {exc}",
                      str(path), 1, 1) from None


def file_start(path, model, sets):
    """The datafile's scene at its own PARAMETER values, when ``sets`` changed any of them
    (None otherwise): the vertices are a guess for those values, so the solve starts there and
    walks the parameters to the requested ones (``minimize(..., start=)``)."""
    if not sets:
        return None
    from lisfem.evolver.engine import Engine
    own = load(path, None)
    changed = {k for k, v in model.parameters.items() if own.parameters.get(k) != v}
    if not changed - {"resolution"}:
        return None
    eng = Engine(own.scene)
    if execute(own, list(own.read_commands), eng, io.StringIO()):
        return None
    return eng.scene


def prepare_scene(path, sets=None, resolution=None):
    """The scene ``lisfem run`` would solve: loaded, READ section run, refined to the
    resolution (``--resolution`` or the file's ``PARAMETER resolution``)."""
    model, engine, _ = load_and_read(path, sets, io.StringIO())
    resolution = solve_resolution(model, resolution)
    if resolution:
        engine.refine_to(resolution)
    return engine.scene
