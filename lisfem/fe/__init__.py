"""Surface Evolver ``.fe`` datafiles: reader, command-language parser and executor.

``load_fe(path_or_text, parameters=None) -> FeModel`` reads a STRING-model datafile (see
:mod:`lisfem.fe.datafile` for the supported subset, the lisfem ``AXISYMMETRIC`` extension and
the sign conventions checked against Surface Evolver 2.70); ``parse_commands(text)`` parses
command text; ``execute(model, commands, engine, out)`` runs it against an engine
(:mod:`lisfem.fe.run`). Every malformed input raises :class:`FeError` (``file:line:col: ...``).
JAX is imported only when a compiled formula is first called.
"""

from .errors import FeError
from .datafile import FeModel, load_fe
from .commands import parse_commands
from .run import execute

__all__ = ["FeError", "FeModel", "load_fe", "parse_commands", "execute"]
