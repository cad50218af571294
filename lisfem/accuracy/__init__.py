"""Error estimates from the coarse-to-fine levels: a facade over the modules that hold them.

- :mod:`lisfem.accuracy.extrapolation`: Richardson extrapolation (:func:`richardson`, :class:`Richardson`)
  and the best estimate with its error (:func:`best_estimate`, :func:`estimate_levels`,
  :func:`best_levels`);
- :mod:`lisfem.accuracy.noise`: the round-off noise floor (``NOISE_PER_RESIDUAL``, the Newton probe
  :func:`roundoff_noise`);
- :mod:`lisfem.accuracy.options`: the accuracy knobs as one record (:class:`AccuracyOptions`,
  ``DEFAULT_MAX_EDGES``);
- :mod:`lisfem.accuracy.loop`: the accuracy loop (:func:`solve_levels`, :func:`solve_with_error`,
  :class:`ErrorEstimate`).

This module re-exports their public names only (:data:`__all__`), so ``from lisfem.accuracy
import solve_with_error`` works; inside lisfem, and for anything not listed here, import from
the module that defines the name. Setting an attribute here does not reach the module that holds
it: patch that module instead.
"""

from lisfem.accuracy.extrapolation import (Richardson, best_estimate, best_levels, estimate_levels,
                                           richardson)
from lisfem.accuracy.noise import NOISE_PER_RESIDUAL, PROBE_SAFETY, PROBE_STEPS, roundoff_noise
from lisfem.accuracy.options import DEFAULT_MAX_EDGES, AccuracyOptions
from lisfem.accuracy.loop import (START_DOUBLINGS, ErrorEstimate, LevelsResult, reported_names,
                                  solve_levels, solve_with_error)

__all__ = [
    # extrapolation
    "Richardson", "best_estimate", "best_levels", "estimate_levels", "richardson",
    # noise
    "NOISE_PER_RESIDUAL", "PROBE_SAFETY", "PROBE_STEPS", "roundoff_noise",
    # the accuracy options
    "AccuracyOptions", "DEFAULT_MAX_EDGES",
    # the accuracy loop
    "START_DOUBLINGS", "ErrorEstimate", "LevelsResult", "reported_names",
    "solve_levels", "solve_with_error",
]
