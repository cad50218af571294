"""Surface Evolver ``.fe`` datafiles: the front end, one module per step.

Loading a file (:func:`load_fe`, :mod:`lisfem.evolver.datafile`): ``lexer`` (tokens, ``#define``,
``#include``) -> ``reader`` (the grammar, to the typed ``declarations``; ``plane``: a 3D
file's plane) -> ``checks`` (semantic checks) -> ``projection`` (vertices onto their constraints) ->
``builder`` (the ``Scene`` and the ``FeModel``; named quantities: ``quantities``,
``quantity_terms``); formulas are ``expr`` (parser and compiler to JAX). Running it: ``commands``
(the command language, parsed to an AST) -> ``interpreter`` (runs the AST on a session) ->
``session`` (:class:`Engine`, Surface Evolver's session as lisfem operations); ``solve_file``
is what ``lisfem run``/``sweep`` do with a file (``run_file``, ``prepare_scene``).

``load_datafile(path_or_text, parameters=None)`` reads either model: an ``FeModel``, or for a
SOAPFILM file or dump (``soapfilm_sections``, ``soapfilm``) a ``SurfaceFile`` holding a
:class:`~lisfem.model.surface.Surface` (not solved yet).
``load_fe(path_or_text, parameters=None) -> FeModel`` reads a STRING-model datafile (see
:mod:`lisfem.evolver.datafile` for the supported subset, the lisfem ``AXISYMMETRIC`` extension and
the sign conventions checked against Surface Evolver 2.70); ``parse_commands(text)`` parses
command text; ``execute(model, commands, engine, out)`` runs it against an engine
(:mod:`lisfem.evolver.interpreter`). Every malformed input raises :class:`FeError` (``file:line:col: ...``).
JAX is imported only when a compiled formula is first called.
"""

from lisfem.evolver.errors import FeError
from lisfem.evolver.datafile import FeModel, load_datafile, load_fe
from lisfem.evolver.soapfilm import SurfaceFile
from lisfem.evolver.commands import parse_commands
from lisfem.evolver.interpreter import execute

__all__ = ["FeError", "FeModel", "SurfaceFile", "load_fe", "load_datafile", "parse_commands",
           "execute"]
