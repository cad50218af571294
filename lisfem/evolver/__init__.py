"""Surface Evolver ``.fe`` datafiles: the front end, one module per step.

Loading a file (:func:`load_fe`, :mod:`lisfem.evolver.datafile`): ``lexer`` (tokens, ``#define``,
``#include``) -> ``reader`` (the grammar, to the typed ``declarations``; ``plane``: a 3D
file's plane) -> ``checks`` (semantic checks) -> ``projection`` (vertices onto their constraints) ->
``builder`` (the ``Scene`` and the ``FeModel``; named quantities: ``quantities``,
``quantity_terms``); formulas are ``expr`` (parser and compiler to JAX). Running it: ``commands``
(the command language, parsed to an AST) -> ``interpreter`` (runs the AST on a session) ->
``session`` (:class:`Engine`, Surface Evolver's session as lisfem operations); ``solve_file``
is what ``lisfem run``/``sweep`` do with a file (``run_file``, ``prepare_scene``).

``load_fe(path_or_text, parameters=None) -> FeModel`` reads a STRING-model datafile (see
:mod:`lisfem.evolver.datafile` for the supported subset, the lisfem ``AXISYMMETRIC`` extension and
the sign conventions checked against Surface Evolver 2.70); ``parse_commands(text)`` parses
command text; ``execute(model, commands, engine, out)`` runs it against an engine
(:mod:`lisfem.evolver.interpreter`). Every malformed input raises :class:`FeError` (``file:line:col: ...``).
JAX is imported only when a compiled formula is first called.
"""

from lisfem.evolver.errors import FeError
from lisfem.evolver.datafile import FeModel, load_fe
from lisfem.evolver.commands import parse_commands
from lisfem.evolver.interpreter import execute

__all__ = ["FeError", "FeModel", "load_fe", "parse_commands", "execute"]
