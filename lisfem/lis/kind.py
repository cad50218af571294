"""The ``lis_droplet`` problem kind: the hooks the core and the front ends call for LIS scenes
(:mod:`lisfem.model.kinds`). Declared in ``lisfem.PROBLEM_KINDS`` and loaded by the registry on
first use; importing this module registers nothing by itself."""

from __future__ import annotations

from lisfem.model import kinds
from lisfem.lis.diagnosis import diagnose_lis
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.fitting import check_fit, fit_note
from lisfem.lis.measure import measure_lis
from lisfem.lis.scene_figure import LABELS, scene_figure
from lisfem.lis.names import KIND, is_lis_scene
from lisfem.lis.report import (COST_COLUMNS, ESTIMATED, PLOT_QUANTITIES, SWEEP_DEGREE_COLUMNS,
                               lis_block, summary_lines, sweep_columns)
from lisfem.lis.validation import check_arguments, datafile_parameters

#: the ``lisfem lis`` options: the paper's symmetric case (angles in degrees; volumes as
#: :func:`lisfem.lis.lis_droplet` takes them)
COMMAND_DEFAULTS = dict(theta_o=40.0, theta_w=160.0, theta_g=160.0, theta_ow_cb=15.0,
                        theta_og_cb=15.0, droplet_volume=1.0, oil_volume=0.002)


PROBLEM_KIND = kinds.ProblemKind(
    name=KIND, matches=is_lis_scene, measure=measure_lis, diagnose=diagnose_lis,
    estimated=ESTIMATED, sweep_columns=sweep_columns, report_key="lis", report=lis_block,
    summary_lines=summary_lines, degree_columns=SWEEP_DEGREE_COLUMNS,
    datafile_parameters=datafile_parameters, builder=lis_droplet,
    modules={"figures": "lisfem.lis.figures", "paper": "lisfem.lis.paper",
             "sensitivity": "lisfem.lis.differentiable"},
    check_fit=check_fit, fit_note=fit_note, cost_columns=COST_COLUMNS,
    plot_quantities=PLOT_QUANTITIES, labels=LABELS, scene_figure=scene_figure, commands=("lis", "reproduce"),
    command_defaults=COMMAND_DEFAULTS, check_arguments=check_arguments)
