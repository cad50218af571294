"""The reader's one error type."""

from __future__ import annotations


class FeError(Exception):
    """A malformed or unsupported ``.fe`` input.

    ``str(err)`` is ``"path:line:col: message"``; the parts are also attributes.

    Parameters
    ----------
    message : str
        What is wrong.
    path : str, default "<string>"
        The file.
    line, column : int, default 0
        The position, 1-based (0: unknown).
    """

    def __init__(self, message: str, path: str = "<string>", line: int = 0, column: int = 0):
        self.message = message
        self.path = path
        self.line = line
        self.column = column
        super().__init__(f"{path}:{line}:{column}: {message}")

    @classmethod
    def at(cls, tok, message: str, path: str | None = None) -> "FeError":
        """An error located at a token (anything with ``line``, ``col`` and ``path``)."""
        return cls(message, path if path is not None else getattr(tok, "path", "<string>"),
                   getattr(tok, "line", 0), getattr(tok, "col", 0))
