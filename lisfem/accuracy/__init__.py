"""Error estimates from the coarse-to-fine levels: a facade over the modules that hold them.

- :mod:`lisfem.accuracy.extrapolation`: Richardson extrapolation (:func:`richardson`, :class:`Richardson`)
  and the best estimate with its error (:func:`best_estimate`, :func:`estimate_levels`,
  :func:`best_levels`);
- :mod:`lisfem.accuracy.noise`: the round-off noise floor (``NOISE_PER_RESIDUAL``, the Newton probe
  :func:`roundoff_noise`);
- :mod:`lisfem.accuracy.loop`: the accuracy loop (:func:`solve_levels`, :func:`solve_with_error`,
  :class:`ErrorEstimate`).

This module only re-exports their names (public and the private ones other modules and tests
use), so ``from lisfem.accuracy import solve_with_error`` keeps working. Setting an attribute
here does not reach the module that holds it: patch that module instead.
"""

from lisfem.accuracy.extrapolation import (Richardson, _observed_order, _relative_noise,
                                           best_estimate, best_levels, estimate_levels, richardson)  # noqa: F401
from lisfem.accuracy.noise import (NOISE_PER_RESIDUAL, PROBE_SAFETY, PROBE_STEPS, _EPS,
                                   _measure_dict, _noise, roundoff_noise)  # noqa: F401
from lisfem.accuracy.loop import (DEFAULT_MAX_EDGES, START_DOUBLINGS, ErrorEstimate, LevelsResult,
                                  _DEFAULT_COARSE, _check_accuracy, _default_measure,
                                  _merged_solution, _tolerances, _with_stability, reported_names,
                                  solve_levels, solve_with_error)  # noqa: F401
