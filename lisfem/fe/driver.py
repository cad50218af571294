"""The datafile driver: what ``lisfem run`` and ``lisfem sweep`` do with a ``.fe`` file, as
library functions.

:func:`run_file` loads a datafile, runs its READ section (as Surface Evolver does on load), then
either the given commands or lisfem's default solve (refine every free curve to the resolution,
minimise coarse to fine, starting from the file's own PARAMETER values when they were changed:
:func:`file_start`). :func:`prepare_scene` is the scene that solve starts from.
"""

from __future__ import annotations

import io
import logging
import sys
import time

from lisfem.fe.datafile import load_fe
from lisfem.fe.run import execute

log = logging.getLogger("lisfem.cli")

__all__ = ["load", "load_and_read", "solve_resolution", "run_file", "file_start",
           "prepare_scene"]


def load(path, sets=None):
    """The datafile at ``path`` with the PARAMETER values ``sets`` (name -> value) changed."""
    t0 = time.perf_counter()
    model = load_fe(path, parameters=sets or None)
    log.info("loaded %s in %.2f s: %s model, %d vertices, %d edges, %d bodies", path,
             time.perf_counter() - t0, model.scene.model, model.scene.n_vertices,
             model.scene.n_edges, len(model.scene.bodies))
    return model


def load_and_read(path, sets, out, progress=None):
    """Load the file and run its READ section, as Surface Evolver does on load.

    Returns ``(model, engine, quit)``, ``quit`` true if the READ section ran ``quit``."""
    from lisfem.engine import Engine
    model = load(path, sets)
    engine = Engine(model.scene, progress=progress)
    quit_ = execute(model, list(model.read_commands), engine, out)
    return model, engine, quit_


def solve_resolution(model, resolution):
    """``--resolution`` if given, else the file's ``PARAMETER resolution`` (None: own mesh)."""
    if resolution is None:
        r = model.parameters.get("resolution")
        resolution = int(r) if r else None
    return resolution


def run_file(path, sets=None, commands=None, resolution=None, out=None, progress=None):
    """Load, run the READ section, then ``commands`` or the default solve.

    Returns ``(model, engine)``; ``engine.solution`` is the last solve.
    """
    out = out if out is not None else sys.stdout
    model, engine, quit_ = load_and_read(path, sets, out, progress)
    if quit_:
        return model, engine
    if commands:
        log.info("running the commands %r", commands)
        execute(model, commands, engine, out)
    else:
        res = solve_resolution(model, resolution)
        log.info("default solve: %s", f"refine to {res} edges per curve ("
                 f"{'--resolution' if resolution else 'PARAMETER resolution'})" if res
                 else "on the file's own mesh (no --resolution, no PARAMETER resolution)")
        engine.solve(resolution=res, start=file_start(path, model, sets))
    return model, engine


def file_start(path, model, sets):
    """The datafile's scene at its own PARAMETER values, when ``sets`` changed any of them
    (None otherwise): the vertices are a guess for those values, so the solve starts there and
    walks the parameters to the requested ones (``minimize(..., start=)``)."""
    if not sets:
        return None
    from lisfem.engine import Engine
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
