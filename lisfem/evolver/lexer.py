"""Tokens of Surface Evolver's datafile and command language.

Lexical rules honoured (SE manual, syntax.htm / datafile.htm):

* ``/* ... */`` and ``// ...`` comments; a ``\\`` at the end of a line splices the next line on;
  CR, LF and CRLF line ends; CTRL-Z is white space.
* ``#define NAME rest-of-line`` macros (case-sensitive names; the body is re-scanned, so macros
  may use earlier macros; a macro is not expanded inside its own expansion) and
  ``#include "file"`` (relative to the including file).
* In the datafile, commas, colons and semicolons are white space (``:=`` stays an operator);
  after the ``READ`` keyword (first token of a line) the rest is the command language, where
  they are tokens.
* Numbers ``2 .5 23. 5e-10 0.7D2``, hexadecimal ``0x12Af``, binary ``11001b``. Signs are operators.
* A ``-`` that follows white space and is immediately followed by a non-blank character is marked
  ``signed``: in the datafile it starts a new expression (SE's lexer behaves this way: the
  vertex line ``1 2 -1`` has the two coordinates 2 and -1, while ``1 2 - 1 5`` has 1 and 5).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from lisfem.evolver.errors import FeError

_MULTI_OPS = (">>>", ":=", "+=", "-=", "*=", "/=", "==", "!=", ">=", "<=", "&&", "||", "**",
              ">>", "::")
_SINGLE_OPS = set("+-*/%^()[]{},;:?<>=!.|&@~")
_NUM_RE = re.compile(r"0[xX][0-9a-fA-F]+|[01]+[bB](?![A-Za-z0-9_])|"
                     r"(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?")
_IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
MAX_EXPANSIONS = 100_000


@dataclass(frozen=True)
class Token:
    kind: str          # "num", "ident", "str", "op", "nl", "eof"
    value: object      # float for num, text for ident/op/str
    line: int
    col: int
    path: str = "<string>"
    ws_before: bool = True
    ws_after: bool = True
    signed: bool = False   # a "-" glued to what follows, after white space
    mode: str = "data"

    @property
    def lower(self) -> str:
        return self.value.lower() if isinstance(self.value, str) else ""

    def is_op(self, *ops) -> bool:
        return self.kind == "op" and self.value in ops

    def is_word(self, *words) -> bool:
        return self.kind == "ident" and self.value.lower() in words

    def describe(self) -> str:
        if self.kind == "eof":
            return "end of file"
        if self.kind == "nl":
            return "end of line"
        if self.kind == "num":
            return f"number {self.value:g}"
        if self.kind == "str":
            return f'string "{self.value}"'
        return f"'{self.value}'"


def _parse_number(text: str) -> float:
    t = text.lower()
    if t.startswith("0x"):
        return float(int(t[2:], 16))
    if t.endswith("b") and set(t[:-1]) <= {"0", "1"}:
        return float(int(t[:-1], 2))
    return float(t.replace("d", "e"))


def tokenize(text: str, path: str = "<string>", mode: str = "data", *,
             switch_on_read: bool = True, _macros: dict | None = None,
             _depth: int = 0) -> list[Token]:
    """Split ``text`` into tokens (macros expanded); ends with one ``eof`` token.

    ``mode="data"`` for a datafile (switches to ``"cmd"`` after a line-initial ``READ`` when
    ``switch_on_read``), ``mode="cmd"`` for command text.
    """
    if _depth > 20:
        raise FeError("#include nested too deeply", path, 1, 1)
    macros = {} if _macros is None else _macros
    raw: list[Token] = []
    i, n = 0, len(text)
    line, col = 1, 1
    line_start = True          # no token yet on this line
    ws = True

    def emit(kind, value, l, c, signed=False):
        nonlocal line_start, ws
        raw.append(Token(kind, value, l, c, path, ws, True, signed, mode))
        if kind != "nl":
            line_start = False
        ws = False

    while i < n:
        ch = text[i]
        if ch == "\\":
            j = i + 1
            while j < n and text[j] in " \t\r\x1a":
                j += 1
            if j >= n or text[j] == "\n":
                i = j + 1
                line, col = line + 1, 1
                ws = True
                continue
            raise FeError("unexpected '\\' (a line splice must end its line)", path, line, col)
        if ch in " \t\x1a\f\v" or (ch == "\r" and not text.startswith("\r\n", i)):
            if ch == "\r":   # lone CR: a line end
                if not (raw and raw[-1].kind == "nl"):
                    emit("nl", "\n", line, col)
                line, col, i, line_start, ws = line + 1, 1, i + 1, True, True
                continue
            i, col, ws = i + 1, col + 1, True
            continue
        if ch == "\r" or ch == "\n":
            k = 2 if text.startswith("\r\n", i) else 1
            if not (raw and raw[-1].kind == "nl"):
                emit("nl", "\n", line, col)
            i += k
            line, col, line_start, ws = line + 1, 1, True, True
            continue
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            if j > i and text[j - 1:j] == "\r":
                j -= 1
            col += j - i
            i = j
            ws = True
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:
                raise FeError("unterminated /* comment: expected */", path, line, col)
            chunk = text[i:j + 2]
            nl = chunk.count("\n")
            if nl:
                line += nl
                col = len(chunk) - chunk.rfind("\n")
            else:
                col += len(chunk)
            i = j + 2
            ws = True
            continue
        if ch == "#" and line_start:
            j = text.find("\n", i)
            j = n if j < 0 else j
            directive = text[i:j].rstrip("\r")
            m = re.match(r"#\s*(define|include)\b\s*(.*)$", directive, re.S | re.I)
            if not m:
                raise FeError("expected #define or #include", path, line, col)
            if m.group(1).lower() == "define":
                mm = re.match(r"([A-Za-z_][A-Za-z0-9_]*)\s*(.*)$", m.group(2), re.S)
                if not mm:
                    raise FeError("#define: expected a macro name", path, line, col)
                body = re.sub(r"//.*$", "", mm.group(2)).strip()
                macros[mm.group(1)] = (body, line, col + (directive.find(mm.group(1))))
            else:
                mm = re.match(r'"([^"]*)"', m.group(2).strip())
                if not mm:
                    raise FeError('#include: expected "file"', path, line, col)
                base = os.path.dirname(path) if path not in ("<string>", "") else "."
                inc = os.path.join(base, mm.group(1))
                try:
                    with open(inc, encoding="utf-8", errors="replace") as fh:
                        inc_text = fh.read()
                except OSError as exc:
                    raise FeError(f"#include: cannot read {inc!r} ({exc.strerror})",
                                  path, line, col) from None
                sub = tokenize(inc_text, inc, mode, switch_on_read=False, _macros=macros,
                               _depth=_depth + 1)
                raw.extend(t for t in sub if t.kind != "eof")
            col += j - i
            i = j
            continue
        if ch == '"':
            j, buf = i + 1, []
            while j < n and text[j] != '"':
                if text[j] == "\n":
                    break
                if text[j] == "\\" and j + 1 < n:
                    buf.append({"n": "\n", "t": "\t", '"': '"', "\\": "\\"}.get(text[j + 1],
                                                                                 text[j + 1]))
                    j += 2
                    continue
                buf.append(text[j])
                j += 1
            if j >= n or text[j] != '"':
                raise FeError('unterminated string: expected a closing "', path, line, col)
            emit("str", "".join(buf), line, col)
            col += j + 1 - i
            i = j + 1
            continue
        if ch in "0123456789" or (ch == "." and i + 1 < n and text[i + 1] in "0123456789"):
            m = _NUM_RE.match(text, i)
            emit("num", _parse_number(m.group(0)), line, col)
            col += m.end() - i
            i = m.end()
            continue
        if ch.isascii() and (ch.isalpha() or ch == "_"):
            m = _IDENT_RE.match(text, i)
            word = m.group(0)
            emit("ident", word, line, col)
            col += m.end() - i
            i = m.end()
            if (switch_on_read and mode == "data" and word.lower() == "read"
                    and len(raw) >= 1 and (len(raw) == 1 or raw[-2].kind == "nl")):
                mode = "cmd"
            continue
        op = next((o for o in _MULTI_OPS if text.startswith(o, i)), None)
        if op is None and ch in _SINGLE_OPS:
            op = ch
        if op is None and ch == "'" and mode == "cmd" and text[i + 2:i + 3] == "'" \
                and text[i + 1:i + 2].isalpha():
            # Surface Evolver's quoted single-letter command ('r': the built-in r, inside a
            # redefinition of it, mylarcube.fe): a token no command parses, so its command is
            # left out with a note naming its line (never run as the redefined r)
            emit("quoted", text[i:i + 3], line, col)
            col += 3
            i += 3
            continue
        if op is None:
            raise FeError(f"unexpected character {ch!r}", path, line, col)
        if mode == "data" and op in (",", ";", ":", "::"):
            i += len(op)
            col += len(op)
            ws = True
            continue
        signed = (op == "-" and ws and i + 1 < n and text[i + 1] not in " \t\r\n")
        emit("op", op, line, col, signed)
        i += len(op)
        col += len(op)
    raw.append(Token("eof", None, line, col, path, ws, True, False, mode))

    # fix ws_after, expand macros
    out: list[Token] = []
    for k, t in enumerate(raw):
        nxt = raw[k + 1] if k + 1 < len(raw) else None
        if nxt is not None and not nxt.ws_before and t.kind != "nl":
            t = Token(t.kind, t.value, t.line, t.col, t.path, t.ws_before, False, t.signed,
                      t.mode)
        out.append(t)
    if macros:
        out = _expand(out, macros, path)
    return out


def _expand(tokens, macros, path, active=frozenset(), budget=None):
    budget = budget if budget is not None else [MAX_EXPANSIONS]
    res = []
    for t in tokens:
        if t.kind == "ident" and t.value in macros and t.value not in active:
            budget[0] -= 1
            if budget[0] < 0:
                raise FeError("macro expansion too large", path, t.line, t.col)
            body, _, _ = macros[t.value]
            sub = tokenize(body, path, t.mode, switch_on_read=False)[:-1]
            sub = [Token(s.kind, s.value, t.line, t.col, path,
                         t.ws_before if k == 0 else s.ws_before,
                         t.ws_after if k == len(sub) - 1 else s.ws_after, s.signed, t.mode)
                   for k, s in enumerate(sub) if s.kind != "nl"]
            res.extend(_expand(sub, macros, path, active | {t.value}, budget))
        else:
            res.append(t)
    return res
