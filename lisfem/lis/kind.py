"""The ``lis_droplet`` problem kind: the hooks the core and the front ends call for LIS scenes
(:mod:`lisfem.model.kinds`). Declared in ``lisfem.PROBLEM_KINDS`` and loaded by the registry on
first use; importing this module registers nothing by itself."""

from __future__ import annotations

import math

from lisfem.model import kinds, validation
from lisfem.lis.diagnosis import diagnose_lis
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.measure import measure_lis
from lisfem.lis.names import ANGLE_NAMES, KIND, NEUMANN_ANGLES, is_lis_scene
from lisfem.lis.report import (ESTIMATED, SWEEP_DEGREE_COLUMNS, lis_block, summary_lines,
                               sweep_columns)


def datafile_parameters(values, overrides=()):
    """A datafile's LIS angles (degrees, as PARAMETERs): ``(metadata, problems)``, the angles in
    radians for ``scene.metadata`` and ``(parameter name, message)`` for each bad value."""
    meta, problems = {}, []
    for k in ANGLE_NAMES:
        if k in values:
            try:
                validation.open_angle(k, values[k], degrees=True)
                meta[k] = math.radians(values[k])
            except ValueError as exc:
                problems.append((k, exc))
    if all(k in values for k in NEUMANN_ANGLES):
        try:
            validation.neumann(*(values[k] for k in NEUMANN_ANGLES), degrees=True)
        except ValueError as exc:
            problems.append((next((k for k in NEUMANN_ANGLES if k in overrides), "theta_o"), exc))
    return meta, problems


PROBLEM_KIND = kinds.ProblemKind(
    name=KIND, matches=is_lis_scene, measure=measure_lis, diagnose=diagnose_lis,
    estimated=ESTIMATED, sweep_columns=sweep_columns, report_key="lis", report=lis_block,
    summary_lines=summary_lines, degree_columns=SWEEP_DEGREE_COLUMNS,
    datafile_parameters=datafile_parameters, builder=lis_droplet,
    modules={"figures": "lisfem.lis.figures", "paper": "lisfem.lis.paper",
             "sensitivity": "lisfem.lis.differentiable"})
