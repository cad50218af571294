"""Read Surface Evolver STRING-model datafiles (``.fe``) into a :class:`lisfem.model.scene.Scene`;
:func:`load_datafile` also reads SOAPFILM files and dumps (Surface Evolver's default model) into a
:class:`~lisfem.evolver.soapfilm.SurfaceFile` (:mod:`lisfem.evolver.soapfilm_sections`, the
subset; :mod:`lisfem.evolver.soapfilm`, the building; docs/datafiles.md).

:func:`load_fe` runs the steps in order: the grammar (:mod:`lisfem.evolver.reader`, tokens -> typed
declarations, :mod:`lisfem.evolver.declarations`), the semantic checks (:mod:`lisfem.evolver.checks`),
the projection onto the constraints (:mod:`lisfem.evolver.projection`) and the scene building
(:mod:`lisfem.evolver.builder`). This docstring is the reference of the supported subset.

Supported subset (2D string model)
----------------------------------
Top section: ``STRING`` / ``SURFACE_DIMENSION 1``, ``SPACE_DIMENSION 2`` (or 3), ``PARAMETER name =
constexpr`` (and ``OPTIMIZING_PARAMETER``; values overridable with ``load_fe(...,
parameters=)``), ``CONSTRAINT n [GLOBAL] [NONWALL] [NONNEGATIVE|NONPOSITIVE] FORMULA expr [ENERGY e1: expr]
[CONTENT c1: expr]`` (a one-sided constraint is a wall, ``LevelSet(side=+1/-1)``), ``GRAVITY_CONSTANT`` (default 1, as in SE), ``DEFINE vertex|edge|facet|body ATTRIBUTE
name REAL|INTEGER [[n]]`` (vertex and edge values are read into the scene's
``vertex_attributes`` / ``edge_attributes``),
``SCALE_LIMIT``, ``CONSTRAINT_TOLERANCE``, ``TARGET_TOLERANCE`` (recorded), ``LINEAR``,
``KEEP_ORIGINALS``, ``EVOLVER_VERSION "..."``, ``#define``, ``#include``; ``QUADRATIC`` with
``LENGTH_METHOD_NAME "circular_arc_length"`` (and ``AREA_METHOD_NAME "circular_arc_area"``): the
circular-arc element (``Scene.element = "arc"``, straight arcs at load).

Elements: ``VERTICES`` (``FIXED``, ``CONSTRAINT(S) n ...``, ``BARE``), ``EDGES``
(``TENSION``/``DENSITY``, ``FIXED``, ``CONSTRAINT(S)``, ``COLOR``, ``NO_REFINE``, ``BARE``),
``FACES``/``FACETS`` (signed edge lists; consecutive edges must chain head to tail, the loop need
not close where a constraint bounds it), ``BODIES`` (``VOLUME``, ``DENSITY``, ``VOLCONST``,
``LAGRANGE_MULTIPLIER``), then ``READ`` (commands, see :mod:`lisfem.evolver.commands`).

lisfem extensions (not Surface Evolver keywords)
------------------------------------------------
``ELEMENT linear|arc`` (top section)
    The element the default solve (``lisfem run``) uses for every curve: straight edges or
    circular arcs (in the axisymmetric model arc generating curves); ``--element`` overrides it.
    Without it an accuracy target chooses the cheapest element (:mod:`lisfem.accuracy.element_choice`).
    The scene as loaded keeps straight edges (or SE's circular-arc model, ``QUADRATIC``).
``AXISYMMETRIC`` (top section)
    The string is the generating curve of a surface of revolution: coordinates are ``(r, z)``
    (``x`` = radius, ``y`` = height), the axis is ``r = 0``, edge tensions are energies per unit
    *area* of the swept surface, body volumes are volumes of revolution, and constraint
    ``ENERGY``/``CONTENT`` integrands are the full (already revolved) vertex values, e.g. a wetted
    disc ``e1: -cos(theta)*pi*x^2``. A vertex with a negative radius is an error.
``INTERFACE name`` (edge attribute)
    Names the interface an edge belongs to (``Scene.interface_names``/``edge_interface``).
``LANDMARK name`` (vertex attribute)
    Names a vertex (``Scene.landmarks``), e.g. ``landmark triple``.
``NAME name`` (body attribute)
    Names a body (default ``body1``, ``body2``, ... by SE number), e.g. ``name droplet``;
    ``FeModel.body_ids`` maps SE numbers to these names.
LIS angle parameters (a naming convention)
    PARAMETERs named ``theta_o``, ``theta_w``, ``theta_g``, ``theta_ow_cb``, ``theta_og_cb``
    are taken as the LIS droplet's Neumann and Cassie-Baxter angles in **degrees** and copied
    into ``scene.metadata`` in **radians** (the Python API's unit), so
    :func:`lisfem.lis.measure_lis` can evaluate the paper's predictions (Eq. 13); the names
    are :data:`lisfem.lis.names.ANGLE_NAMES`.

Conventions, determined by running Surface Evolver 2.70 on small files (tests/fe_files)
-------------------------------------------------------------------------------------
* Vertices on constraints are projected onto them when the file is loaded (Newton steps along
  the constraint gradients, as SE does; fixed vertices too).
* Constraint ``ENERGY e1`` (string model): ``e1(x, y)`` is added once for *every* vertex on the
  constraint, with weight +1, whatever the orientation of its edges, whether it is fixed, and even
  if it is on no edge. -> a :class:`PointTerm` with ``body=None`` and unit weights.
* Constraint ``CONTENT c1``: for every edge of a body's facet, oriented as the body uses it
  (edge sign x facet sign x body sign), ``+c1`` at its head and ``-c1`` at its tail, for the end
  vertices on the constraint (fixed or not). Interior vertices of a chain cancel; only the free
  ends of a facet's chain count. -> a content :class:`PointTerm` per body and constraint.
* Body volume = signed area ``-integral y dx`` of its oriented edges plus the content terms.
* Gravity: ``GRAVITY_CONSTANT`` default 1; a body's ``DENSITY`` gives energy
  ``G * density * integral y dA`` (SE's string-model gravity).

Named quantities (``QUANTITY``, ``METHOD_INSTANCE``, ``INTEGRAL_ORDER_1D``, element attachments):
:mod:`lisfem.evolver.quantities`. Three coordinates per vertex (``SPACE_DIMENSION 3``, SE's default):
a file in one coordinate plane is a plane problem (:mod:`lisfem.evolver.plane`).

Not supported (an FeError naming the keyword and its line; the table in docs/datafiles.md):
solving SOAPFILM files (``load_fe`` refuses them; :func:`load_datafile` reads them), space curves (a 3D file in no coordinate plane), knot
energies, QUADRATIC without the circular-arc methods, TORUS/PERIODIC, SYMMETRY_GROUP, METRIC,
BOUNDARY surfaces, space curves and integrands (plane curves ``BOUNDARY n PARAMETERS 1`` are
read: :mod:`lisfem.model.boundary`), CONVEX constraints, ENERGY/CONTENT on a one-sided constraint, bodies
with neither ``VOLUME`` nor ``PRESSURE`` (or both), top-level ``PRESSURE`` (ideal gas),
PHASEFILE / PHASE tensions.
A body ``PRESSURE p`` is a prescribed-pressure body (``Body.pressure``: energy ``-p V``, no
volume constraint), as in Surface Evolver.
"""

from __future__ import annotations

import os
from typing import Mapping

from lisfem.evolver import checks
from lisfem.evolver.builder import FeModel, build_model, build_scene, with_pressure_body_volumes
from lisfem.evolver.errors import FeError
from lisfem.evolver.projection import project
from lisfem.evolver.reader import Reader
from lisfem.evolver.soapfilm import UNSUPPORTED_MESSAGE, SurfaceFile, build_surface

__all__ = ["FeModel", "SurfaceFile", "load_fe", "load_datafile"]


def load_fe(path_or_text, parameters: Mapping | None = None) -> FeModel:
    """Read a STRING-model ``.fe`` file (a SOAPFILM file is refused: :func:`load_datafile`
    reads both).

    Parameters
    ----------
    path_or_text : str or path
        A path, or the datafile text itself.
    parameters : mapping, optional
        Overrides of PARAMETER values by (case-insensitive) name.

    Returns
    -------
    FeModel
        The scene and everything Surface Evolver's command language refers to
        (:class:`lisfem.evolver.builder.FeModel`).

    Raises
    ------
    FeError
        ``file:line:col: what was expected``, for any malformed or unsupported input.
    """
    model = load_datafile(path_or_text, parameters)
    if isinstance(model, SurfaceFile):
        raise FeError(f"a SOAPFILM (surface model) datafile: {UNSUPPORTED_MESSAGE}",
                      model.source, *model.model_at)
    return model


def load_datafile(path_or_text, parameters: Mapping | None = None):
    """Read a ``.fe`` file of either model: a :class:`FeModel` (STRING, and lisfem's
    AXISYMMETRIC) or a :class:`~lisfem.evolver.soapfilm.SurfaceFile` (SOAPFILM, Surface
    Evolver's default model when a file declares none; its dumps too). Arguments and errors as
    :func:`load_fe`."""
    if isinstance(path_or_text, os.PathLike) or (
            isinstance(path_or_text, str) and "\n" not in path_or_text
            and (os.path.exists(path_or_text) or path_or_text.lower().endswith((".fe", ".dmp")))):
        path = os.fspath(path_or_text)
        try:
            with open(path, encoding="utf-8", errors="replace") as fh:
                text = fh.read()
        except OSError as exc:
            raise FeError(f"cannot read file ({exc.strerror})", path, 0, 0) from None
    else:
        path, text = "<string>", str(path_or_text)
    try:
        d = Reader(text, path, parameters).read()
        if d.model == "soapfilm":
            return build_surface(d, text)
        checks.check_overrides(d)
        checks.check_parameters(d)
        project(d)
        scene = build_scene(d, checks.element_type(d))
        checks.check_values(d, scene)
        return build_model(d, with_pressure_body_volumes(scene))
    except RecursionError:
        raise FeError("input nested too deeply", path, 0, 0) from None
