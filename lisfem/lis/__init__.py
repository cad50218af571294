"""Droplets on liquid-infused surfaces (LIS): the layer of lisfem that knows the paper.

On top of the general core it holds the builder :func:`lis_droplet`, the measurements
:func:`measure_lis` / :class:`LISMeasures`, the no-equilibrium diagnosis, the JSON/summary block
and the sweep columns (:mod:`lisfem.lis.report`), the input checks (:mod:`lisfem.lis.validation`)
and a fit's checks (:mod:`lisfem.lis.fitting`), the names of interfaces, landmarks, bodies and
angles (:mod:`lisfem.lis.names`), and the exact references the tests compare with
(:mod:`lisfem.lis.reference`, never on a solve path). The ``lis_droplet`` problem kind (:mod:`lisfem.lis.kind`)
is declared in ``lisfem.PROBLEM_KINDS`` and registered by the core's registry on first use
(:mod:`lisfem.model.kinds`), not by importing this package: any scene with the LIS interfaces and
landmarks is measured, diagnosed and swept as an LIS droplet.
"""

from lisfem.lis.diagnosis import diagnose_lis
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.measure import LISMeasures, body_names, measure_lis
from lisfem.lis.names import ANGLE_NAMES, KIND, is_lis_scene
from lisfem.lis.report import lis_block, summary_lines, sweep_columns

from lisfem.lis.kind import PROBLEM_KIND

__all__ = ["lis_droplet", "measure_lis", "LISMeasures", "body_names", "diagnose_lis",
           "lis_block", "summary_lines", "sweep_columns", "ANGLE_NAMES", "KIND", "is_lis_scene",
           "PROBLEM_KIND"]
