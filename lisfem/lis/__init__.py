"""Droplets on liquid-infused surfaces (LIS): the layer of lisfem that knows the paper.

On top of the general core it holds the builder :func:`lis_droplet`, the measurements
:func:`measure_lis` / :class:`LISMeasures`, the no-equilibrium diagnosis, the JSON/summary block
and the sweep columns (:mod:`lisfem.lis.report`), and the names of interfaces, landmarks, bodies
and angles (:mod:`lisfem.lis.names`). Importing it registers the ``lis_droplet`` problem kind
with the core (:mod:`lisfem.kinds`): any scene with the LIS interfaces and landmarks is then
measured, diagnosed and swept as an LIS droplet.
"""

from lisfem import kinds, sensitivity
from lisfem.lis.diagnosis import diagnose_lis
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.measure import LISMeasures, body_names, measure_lis
from lisfem.lis.names import ANGLE_NAMES, KIND, is_lis_scene
from lisfem.lis.report import ESTIMATED, lis_block, summary_lines, sweep_columns

PROBLEM_KIND = kinds.register(kinds.ProblemKind(
    name=KIND, matches=is_lis_scene, measure=measure_lis, diagnose=diagnose_lis,
    estimated=ESTIMATED, sweep_columns=sweep_columns))
# the exact derivatives of the LIS quantities (lisfem.sensitivity), loaded on first use
sensitivity.register(KIND, "lisfem.lis.differentiable")

__all__ = ["lis_droplet", "measure_lis", "LISMeasures", "body_names", "diagnose_lis",
           "lis_block", "summary_lines", "sweep_columns", "ANGLE_NAMES", "KIND", "is_lis_scene",
           "PROBLEM_KIND"]
