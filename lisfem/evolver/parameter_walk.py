"""The walk of a SOAPFILM file from its own PARAMETER values to the ones ``--set`` asked for.

A datafile's vertices are a start for its own PARAMETER values. With others (``lisfem run
mound.fe --set angle=150``) the file's start can be too far from the answer for the levels to
converge: mound.fe's cube at 150 degrees fails at its second level, rescues included. The
string model always starts a changed file at its own values and walks the parameters to the
requested ones (:func:`lisfem.evolver.solve_file.file_start`); for a surface the walk is a
rescue, tried only when the solve from the file's start failed (:func:`walked_start`), so a
run that converges directly costs nothing more.

The walk: the file's mesh solved at its own values (refined once if that mesh holds no
minimum, as :mod:`lisfem.evolver.solve_surface` does), then each changed PARAMETER in turn
moved to its value in equal steps, every step a converged minimum of the coarsest mesh
(:func:`lisfem.solver.surface_driver.minimize` with no refinement) started from the last
(:func:`lisfem.studies.line_sweep.surface_warm_start`: by the laws, or a PARAMETER without one
by the re-read file's data); a step that fails is halved, at most :data:`MAX_STEPS` steps per
parameter. The last step's state, at the requested values, is the start of the levels: the
reported answer is a solve at exactly those values; only its start was walked to.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

log = logging.getLogger("lisfem.cli")

__all__ = ["walked_start", "changed_parameters", "FIRST_STEPS", "MAX_STEPS"]

#: equal steps per changed PARAMETER to begin with (mound.fe from 90 to 150 degrees needs 4)
FIRST_STEPS = 4
#: steps per PARAMETER after halving failed ones, beyond which the walk gives up
MAX_STEPS = 32


def changed_parameters(model) -> dict:
    """``name -> (file value, requested value)`` of the PARAMETERs ``model`` (a
    :class:`~lisfem.evolver.soapfilm.SurfaceFile` read with ``--set`` values) holds at other
    values than its file declares; empty for a dump or a string source."""
    from lisfem.evolver.datafile import load_datafile
    from lisfem.studies.sweep_csv import same_value
    if model.dump or not model.source or model.source == "<string>":
        return {}
    own = load_datafile(model.source)
    out = {}
    for name, value in model.parameters.items():
        if name in own.parameters and not same_value(own.parameters[name], value):
            out[name] = (float(own.parameters[name]), float(value))
    return out


def walked_start(model, refinements: int, prepare, options=None):
    """The file's Surface at ``model``'s PARAMETER values started from a walk (module
    docstring), with ``metadata["refinements"] = refinements``, and a note saying how it was
    reached; ``(None, why)`` when no PARAMETER was changed or the walk failed. ``prepare``
    makes a re-read file's Surface (:func:`lisfem.evolver.solve_surface.prepare_surface`,
    passed in by its module, which calls this one)."""
    from lisfem.evolver.datafile import load_datafile
    from lisfem.mesh.triangles import refine
    from lisfem.solver import surface_driver
    from lisfem.studies.line_sweep import surface_warm_start

    changed = changed_parameters(model)
    if not changed:
        return None, "no PARAMETER differs from the file's"
    values = {n: own for n, (own, _) in changed.items()}

    def build(vals):
        s, _ = prepare(load_datafile(model.source, parameters=dict(vals)))
        return replace(s, metadata={**s.metadata, "refinements": 0})

    def solve(start):
        return surface_driver.minimize(start, options=options, refinements=0)

    first = build(values)
    sol = solve(first)
    if not sol.success:
        sol = solve(refine(first))
        if not sol.success:
            return None, (f"the file's mesh at its own PARAMETER values did not converge "
                          f"({sol.message})")
    steps = []
    for name, (own, target) in changed.items():
        at, step = own, (target - own) / FIRST_STEPS
        n = 0
        while not np.isclose(at, target, rtol=0.0, atol=1e-12 * max(1.0, abs(target))):
            nxt = target if abs(target - at) <= abs(step) * (1 + 1e-9) else at + step
            trial = {**values, name: nxt}
            warm = surface_warm_start(sol, build(trial), name)
            if warm is None:
                return None, f"{name}: no continuation start (the meshes differ)"
            new = solve(warm)
            n += 1
            if new.success:
                sol, at, values = new, nxt, trial
                continue
            step /= 2.0
            if n >= MAX_STEPS:
                return None, (f"{name}: a step to {nxt:.6g} failed ({new.message}) after "
                              f"{n} steps")
        steps.append(f"{name} {own:.6g} -> {target:.6g} in {n} step(s)")
    fresh = build(values)
    start = surface_warm_start(sol, replace(fresh, metadata={**fresh.metadata,
                                                               "refinements": refinements}),
                               next(iter(changed)))
    if start is None:
        return None, "no continuation start at the requested values"
    note = ("the file was solved at its own PARAMETER values and walked to the --set ones ("
            + "; ".join(steps) + ", each step a converged minimum of the coarsest mesh)")
    return start, note
