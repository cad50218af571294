"""Surface Evolver ``.fe`` datafiles: the front end, one module per step.

Loading a file (:func:`load_fe`, :mod:`lisfem.fe.datafile`): ``lexer`` (tokens, ``#define``,
``#include``) -> ``reader`` (the grammar, to the typed ``declarations``) -> ``checks`` (semantic
checks) -> ``projection`` (vertices onto their constraints) -> ``builder`` (the ``Scene`` and
the ``FeModel``); formulas are ``expr`` (parser and compiler to JAX). Running it: ``commands``
(the command language, parsed to an AST) -> ``interpreter`` (runs the AST on a session) ->
``session`` (:class:`Engine`, Surface Evolver's session as lisfem operations); ``solve_file``
is what ``lisfem run``/``sweep`` do with a file (``run_file``, ``prepare_scene``).

``load_fe(path_or_text, parameters=None) -> FeModel`` reads a STRING-model datafile (see
:mod:`lisfem.fe.datafile` for the supported subset, the lisfem ``AXISYMMETRIC`` extension and
the sign conventions checked against Surface Evolver 2.70); ``parse_commands(text)`` parses
command text; ``execute(model, commands, engine, out)`` runs it against an engine
(:mod:`lisfem.fe.interpreter`). Every malformed input raises :class:`FeError` (``file:line:col: ...``).
JAX is imported only when a compiled formula is first called.
"""

from .errors import FeError
from .datafile import FeModel, load_fe
from .commands import parse_commands
from .interpreter import execute

__all__ = ["FeError", "FeModel", "load_fe", "parse_commands", "execute"]
