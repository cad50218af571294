"""Surface Evolver expressions: a Pratt parser, a constant evaluator and a compiler to closures.

One concept, the expression language (over 600 lines: its parser and its three evaluations,
constant, compiled and dual-number, share the AST and must agree).

Grammar and precedence (syntax.htm, high to low)::

    ^ **                 left associative (so 2^3^2 = 64)
    unary -  +           (-x^2 = -(x^2))
    * / % IMOD IDIV      left
    + -                  left
    == != > < >= <=      comparison
    NOT !                prefix
    AND &&               left
    OR ||                left
    ? :                  conditional (the ':' is optional: it is white space in the datafile)
    =                    a low-precedence minus ("x^2 + y^2 = 4" means x^2 + y^2 - 4)

Atoms: numbers, ``pi``, coordinates ``x y z`` / ``x1 x2 x3 ...`` (in edge integrands ``x3 x4`` are
tangent components), parameters, function calls ``sqrt(x)`` (abs sqr sqrt sin cos tan asin acos
atan atan2 log exp sinh cosh tanh asinh acosh atanh pow ceil floor minimum maximum), element
attributes ``body[1].volume`` (commands only) and strings (``printf``).

"The longest legal expression is used": the parser stops at the first token that cannot continue
the expression, so consecutive coordinates need no separator. In the datafile a ``-`` glued to the
following token after white space starts a new expression (see :mod:`lisfem.evolver.lexer`).

Constant expressions are evaluated at read time with :func:`const_eval`; formulas are compiled by
:func:`compile_formula` into :class:`Formula` objects, callables ``f(x, y)`` built on
``jax.numpy`` the first time they are called (JAX is not imported before), differentiable with
``jax.grad``; ``Formula.numpy(x, y)`` evaluates the same expression with NumPy.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from lisfem.evolver.errors import FeError
from lisfem.evolver.lexer import Token


# --- AST ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Node:
    line: int
    col: int


@dataclass(frozen=True)
class Num(Node):
    value: float


@dataclass(frozen=True)
class Str(Node):
    value: str


@dataclass(frozen=True)
class Name(Node):
    name: str          # as written; compare with .key


    @property
    def key(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class Unary(Node):
    op: str            # "-", "+", "!"
    operand: Node


@dataclass(frozen=True)
class Binary(Node):
    op: str            # "+ - * / % ^ imod idiv == != < > <= >= && || ="
    left: Node
    right: Node


@dataclass(frozen=True)
class Cond(Node):
    test: Node
    then: Node
    other: Node


@dataclass(frozen=True)
class Call(Node):
    func: str          # lower case
    args: tuple


@dataclass(frozen=True)
class Index(Node):
    base: str          # lower case, e.g. "body"
    index: Node


@dataclass(frozen=True)
class Attr(Node):
    obj: Node
    name: str          # lower case, e.g. "volume"


FUNCTIONS = {  # name: arity
    "abs": 1, "sqr": 1, "sqrt": 1, "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1,
    "atan": 1, "atan2": 2, "log": 1, "exp": 1, "sinh": 1, "cosh": 1, "tanh": 1, "asinh": 1,
    "acosh": 1, "atanh": 1, "pow": 2, "ceil": 1, "floor": 1, "minimum": 2, "maximum": 2,
}
CONSTANTS = {"pi": math.pi}
KEYWORD_OPS = {"and": "&&", "or": "||", "imod": "imod", "idiv": "idiv"}

_INFIX = {  # op: (left binding power, right binding power)
    "=": (10, 11), "?": (20, 20), "||": (30, 31), "&&": (40, 41),
    "==": (60, 60), "!=": (60, 60), "<": (60, 60), ">": (60, 60), "<=": (60, 60),
    ">=": (60, 60), "+": (70, 71), "-": (70, 71), "*": (80, 81), "/": (80, 81),
    "%": (80, 81), "imod": (80, 81), "idiv": (80, 81), "^": (100, 101), "**": (100, 101),
}
_UNARY_BP = 90
_NOT_BP = 50
MAX_DEPTH = 200


# --- token stream and parser -----------------------------------------------------------------

class Stream:
    """A cursor over tokens, shared by the datafile and command parsers."""

    def __init__(self, tokens: list[Token], path: str = "<string>"):
        self.toks = tokens
        self.i = 0
        self.path = path

    def peek(self, k: int = 0) -> Token:
        j = min(self.i + k, len(self.toks) - 1)
        return self.toks[j]

    def next(self) -> Token:
        t = self.peek()
        if self.i < len(self.toks) - 1:
            self.i += 1
        return t

    def skip_nl(self):
        while self.peek().kind == "nl":
            self.i += 1

    def error(self, expected: str, tok: Token | None = None) -> FeError:
        tok = tok or self.peek()
        return FeError(f"expected {expected}, found {tok.describe()}", tok.path or self.path,
                       tok.line, tok.col)

    def expect_op(self, op: str, what: str | None = None) -> Token:
        t = self.peek()
        if not t.is_op(op):
            raise self.error(what or f"'{op}'")
        return self.next()


def parse_expr(s: Stream, min_bp: int = 0, *, depth: int = 0) -> Node:
    """Parse the longest legal expression starting at the cursor."""
    if depth > MAX_DEPTH:
        raise FeError("expression nested too deeply", s.path, s.peek().line, s.peek().col)
    left = _prefix(s, depth)
    while True:
        t = s.peek()
        op = None
        if t.kind == "op" and t.value in _INFIX:
            if t.value == "-" and t.signed and t.mode == "data":
                break                      # "-" glued to the next token starts a new expression
            op = t.value
        elif t.kind == "ident" and t.lower in KEYWORD_OPS:
            op = KEYWORD_OPS[t.lower]
        if op is None:
            break
        lbp, rbp = _INFIX[op]
        if lbp < min_bp or (lbp == min_bp and op in ("==", "!=", "<", ">", "<=", ">=")):
            break
        s.next()
        if op == "?":
            then = parse_expr(s, 0, depth=depth + 1)
            if s.peek().is_op(":"):
                s.next()
            other = parse_expr(s, 20, depth=depth + 1)
            left = Cond(t.line, t.col, left, then, other)
            continue
        right = parse_expr(s, rbp, depth=depth + 1)
        left = Binary(t.line, t.col, "^" if op == "**" else op, left, right)
    return left


def _prefix(s: Stream, depth: int) -> Node:
    t = s.peek()
    if t.kind == "num":
        s.next()
        return Num(t.line, t.col, float(t.value))
    if t.kind == "str":
        s.next()
        return Str(t.line, t.col, t.value)
    if t.is_op("-", "+"):
        s.next()
        return Unary(t.line, t.col, t.value, parse_expr(s, _UNARY_BP, depth=depth + 1))
    if t.is_op("!") or t.is_word("not"):
        s.next()
        return Unary(t.line, t.col, "!", parse_expr(s, _NOT_BP, depth=depth + 1))
    if t.is_op("("):
        s.next()
        s.skip_nl()
        e = parse_expr(s, 0, depth=depth + 1)
        s.skip_nl()
        s.expect_op(")", "')' to close the '(' at line %d, column %d" % (t.line, t.col))
        return e
    if t.kind == "ident" and t.lower not in ("and", "or", "imod", "idiv", "not"):
        s.next()
        name = t.value
        if s.peek().is_op("(") and name.lower() in FUNCTIONS:
            s.next()
            args = []
            if not s.peek().is_op(")"):
                while True:
                    args.append(parse_expr(s, 0, depth=depth + 1))
                    if s.peek().is_op(","):
                        s.next()
                        continue
                    if len(args) < FUNCTIONS[name.lower()] and not s.peek().is_op(")") \
                            and s.peek().kind not in ("nl", "eof"):
                        continue           # commas are white space in the datafile
                    break
            s.expect_op(")", "',' or ')' in the arguments of %s" % name)
            want = FUNCTIONS[name.lower()]
            if len(args) != want:
                raise FeError(f"{name} takes {want} argument{'s' if want > 1 else ''}, "
                              f"found {len(args)}", t.path, t.line, t.col)
            node: Node = Call(t.line, t.col, name.lower(), tuple(args))
        elif s.peek().is_op("(") and not s.peek().ws_before:
            raise FeError(f"unknown function {name!r}: expected one of "
                          f"{', '.join(sorted(FUNCTIONS))}", t.path, t.line, t.col)
        elif s.peek().is_op("[") and not s.peek().ws_before:
            s.next()
            idx = parse_expr(s, 0, depth=depth + 1)
            s.expect_op("]", "']'")
            node = Index(t.line, t.col, name.lower(), idx)
        else:
            node = Name(t.line, t.col, name)
        while s.peek().is_op(".") and not s.peek().ws_before:
            dot = s.next()
            a = s.peek()
            if a.kind != "ident":
                raise s.error("an attribute name after '.'")
            s.next()
            node = Attr(dot.line, dot.col, node, a.lower)
        return node
    raise s.error("an expression")


def parse_text(text: str, path: str = "<string>", mode: str = "data") -> Node:
    """Parse a whole string as one expression (convenience for tests and ``--set``)."""
    from lisfem.evolver.lexer import tokenize
    s = Stream([t for t in tokenize(text, path, mode, switch_on_read=False) if t.kind != "nl"],
               path)
    e = parse_expr(s)
    if s.peek().kind != "eof":
        raise s.error("end of expression")
    return e


# --- constant evaluation ---------------------------------------------------------------------

def names_in(node: Node) -> set:
    """Lower-case names an expression refers to (not function names)."""
    out = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, Name):
            out.add(n.key)
        elif isinstance(n, Unary):
            stack.append(n.operand)
        elif isinstance(n, Binary):
            stack += [n.left, n.right]
        elif isinstance(n, Cond):
            stack += [n.test, n.then, n.other]
        elif isinstance(n, Call):
            stack += list(n.args)
        elif isinstance(n, Index):
            stack.append(n.index)
            out.add(n.base)
        elif isinstance(n, Attr):
            stack.append(n.obj)
    return out


def _clip1(v):
    return min(1.0, max(-1.0, v))


_MATH = {
    "abs": abs, "sqr": lambda a: a * a, "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos,
    "tan": math.tan, "asin": lambda a: math.asin(_clip1(a)),
    "acos": lambda a: math.acos(_clip1(a)), "atan": math.atan, "atan2": math.atan2,
    "log": math.log, "exp": math.exp, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
    "asinh": math.asinh, "acosh": math.acosh, "atanh": math.atanh, "pow": math.pow,
    "ceil": lambda a: float(math.ceil(a)), "floor": lambda a: float(math.floor(a)),
    "minimum": min, "maximum": max,
}


def _binop_float(op, a, b):
    if op in ("+",):
        return a + b
    if op in ("-", "="):
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        return a / b
    if op == "%":
        return math.fmod(a, b)
    if op == "imod":
        return float(math.floor(a) % math.floor(b))
    if op == "idiv":
        return float(int(math.floor(a) / math.floor(b)))
    if op == "^":
        r = a ** b
        if isinstance(r, complex):
            raise ValueError("negative number to a fractional power")
        return float(r)
    if op == "==":
        return float(a == b)
    if op == "!=":
        return float(a != b)
    if op == "<":
        return float(a < b)
    if op == ">":
        return float(a > b)
    if op == "<=":
        return float(a <= b)
    if op == ">=":
        return float(a >= b)
    if op == "&&":
        return float(bool(a) and bool(b))
    if op == "||":
        return float(bool(a) or bool(b))
    raise ValueError(f"unknown operator {op}")


def const_eval(node: Node, env: dict, path: str = "<string>", lookup=None) -> float:
    """Evaluate an expression to a float. ``env`` maps lower-case names to numbers;
    ``lookup(node)`` (optional) resolves names/attributes not in ``env`` or raises FeError."""
    try:
        return _ceval(node, env, path, lookup)
    except FeError:
        raise
    except (ArithmeticError, ValueError, TypeError, RecursionError) as exc:
        raise FeError(f"cannot evaluate expression: {exc}", path, node.line, node.col) from None


def _ceval(n, env, path, lookup):
    if isinstance(n, Num):
        return n.value
    if isinstance(n, Name):
        k = n.key
        if k in env:
            return float(env[k])
        if k in CONSTANTS:
            return CONSTANTS[k]
        if lookup is not None:
            return float(lookup(n))
        raise FeError(f"undefined parameter {n.name!r}: expected a number, a PARAMETER "
                      f"declared before this line, or pi", path, n.line, n.col)
    if isinstance(n, Unary):
        v = _ceval(n.operand, env, path, lookup)
        return -v if n.op == "-" else (v if n.op == "+" else float(not v))
    if isinstance(n, Binary):
        a = _ceval(n.left, env, path, lookup)
        if n.op == "&&" and not a:
            return 0.0
        if n.op == "||" and a:
            return 1.0
        return _binop_float(n.op, a, _ceval(n.right, env, path, lookup))
    if isinstance(n, Cond):
        return (_ceval(n.then, env, path, lookup) if _ceval(n.test, env, path, lookup)
                else _ceval(n.other, env, path, lookup))
    if isinstance(n, Call):
        return float(_MATH[n.func](*[_ceval(a, env, path, lookup) for a in n.args]))
    if isinstance(n, (Index, Attr)) and lookup is not None:
        return float(lookup(n))
    if isinstance(n, Str):
        raise FeError("expected a number, found a string", path, n.line, n.col)
    raise FeError("expected a constant expression", path, n.line, n.col)


# --- compilation to closures ------------------------------------------------------------------

def array_functions(xp):
    """The datafile functions (``sqrt``, ``atan2``, ...) on array module ``xp`` (NumPy or
    jax.numpy); ``asin``/``acos`` clip their argument to [-1, 1]."""
    def clip1(a):
        return xp.clip(a, -1.0, 1.0)
    return {
        "abs": xp.abs, "sqr": lambda a: a * a, "sqrt": xp.sqrt, "sin": xp.sin, "cos": xp.cos,
        "tan": xp.tan, "asin": lambda a: xp.arcsin(clip1(a)),
        "acos": lambda a: xp.arccos(clip1(a)), "atan": xp.arctan, "atan2": xp.arctan2,
        "log": xp.log, "exp": xp.exp, "sinh": xp.sinh, "cosh": xp.cosh, "tanh": xp.tanh,
        "asinh": xp.arcsinh, "acosh": xp.arccosh, "atanh": xp.arctanh, "pow": xp.power,
        "ceil": xp.ceil, "floor": xp.floor, "minimum": xp.minimum, "maximum": xp.maximum,
    }


def compile_node(n, xp, funcs, coords, env):
    """A closure ``f(*coords) -> value`` for node ``n`` built on array module ``xp``."""
    if isinstance(n, Num):
        v = n.value
        return lambda *c: v
    if isinstance(n, Name):
        k = n.key
        if k in coords:
            j = coords[k]
            return lambda *c: c[j]
        v = env[k] if k in env else CONSTANTS[k]     # a parameter may be a JAX tracer
        return lambda *c: v
    if isinstance(n, Unary):
        f = compile_node(n.operand, xp, funcs, coords, env)
        if n.op == "-":
            return lambda *c: -f(*c)
        if n.op == "+":
            return f
        return lambda *c: xp.where(f(*c) != 0, 0.0, 1.0)
    if isinstance(n, Binary):
        a = compile_node(n.left, xp, funcs, coords, env)
        b = compile_node(n.right, xp, funcs, coords, env)
        op = n.op
        table = {
            "+": lambda *c: a(*c) + b(*c),
            "-": lambda *c: a(*c) - b(*c),
            "=": lambda *c: a(*c) - b(*c),
            "*": lambda *c: a(*c) * b(*c),
            "/": lambda *c: a(*c) / b(*c),
            "%": lambda *c: xp.fmod(a(*c), b(*c)),
            "imod": lambda *c: xp.mod(xp.floor(a(*c)), xp.floor(b(*c))),
            "idiv": lambda *c: xp.trunc(xp.floor(a(*c)) / xp.floor(b(*c))),
            "^": lambda *c: _power(xp, a(*c), b(*c)),
            "==": lambda *c: xp.where(a(*c) == b(*c), 1.0, 0.0),
            "!=": lambda *c: xp.where(a(*c) != b(*c), 1.0, 0.0),
            "<": lambda *c: xp.where(a(*c) < b(*c), 1.0, 0.0),
            ">": lambda *c: xp.where(a(*c) > b(*c), 1.0, 0.0),
            "<=": lambda *c: xp.where(a(*c) <= b(*c), 1.0, 0.0),
            ">=": lambda *c: xp.where(a(*c) >= b(*c), 1.0, 0.0),
            "&&": lambda *c: xp.where((a(*c) != 0) & (b(*c) != 0), 1.0, 0.0),
            "||": lambda *c: xp.where((a(*c) != 0) | (b(*c) != 0), 1.0, 0.0),
        }
        return table[op]
    if isinstance(n, Cond):
        t = compile_node(n.test, xp, funcs, coords, env)
        a = compile_node(n.then, xp, funcs, coords, env)
        b = compile_node(n.other, xp, funcs, coords, env)
        return lambda *c: xp.where(t(*c) != 0, a(*c), b(*c))
    if isinstance(n, Call):
        fn = funcs[n.func]
        args = [compile_node(a, xp, funcs, coords, env) for a in n.args]
        if len(args) == 1:
            g = args[0]
            return lambda *c: fn(g(*c))
        g, h = args
        return lambda *c: fn(g(*c), h(*c))
    raise TypeError(f"cannot compile {type(n).__name__}")


def _power(xp, a, b):
    # integer powers stay smooth for negative bases (x^2 with x < 0)
    if isinstance(b, float) and b.is_integer() and abs(b) <= 64:
        k = int(b)
        if k == 0:
            return a * 0 + 1.0
        r = a
        for _ in range(abs(k) - 1):
            r = r * a
        return r if k > 0 else 1.0 / r
    return xp.power(a, b)


_JAX_READY = False


def _jnp():
    global _JAX_READY
    import jax
    if not _JAX_READY:
        jax.config.update("jax_enable_x64", True)
        _JAX_READY = True
    import jax.numpy as jnp
    return jnp


class Formula:
    """A compiled expression ``f(x, y)`` (JAX on call; NumPy via :meth:`numpy`).

    ``source`` is the text form, ``node`` the AST, ``coords`` the coordinate names in argument
    order. Parameter values are bound at compile time.
    """

    def __init__(self, node: Node, env: dict, coords=("x", "y"), source: str = ""):
        self.node = node
        self.env = {k: float(v) for k, v in env.items()}
        self.coords = tuple(coords)
        self.source = source or to_text(node)
        self._jax = None
        self._np = None
        if "jax" in sys.modules:       # JAX already in use: make sure it computes in float64
            _jnp()

    def _identity(self):
        """What the function computes: its text, coordinates and the values of the parameters
        it uses. Equal formulas (the same datafile loaded again with another value of an
        unrelated parameter, as a sweep does) share compiled kernels and count as the same
        term for a continuation."""
        if getattr(self, "_key", None) is None:
            used = names_in(self.node)
            self._key = (self.source, self.coords,
                         tuple(sorted((k, v) for k, v in self.env.items() if k in used)))
        return self._key

    def __eq__(self, other):
        return isinstance(other, Formula) and self._identity() == other._identity()

    def __hash__(self):
        return hash(self._identity())

    def coordinate_map(self):
        """Coordinate name (each alias of ``coords``) -> argument index."""
        m = {}
        for j, c in enumerate(self.coords):
            for alias in c.split("|"):
                m[alias] = j
        return m

    def __call__(self, *args):
        if self._jax is None:
            jnp = _jnp()
            self._jax = compile_node(self.node, jnp, array_functions(jnp), self.coordinate_map(),
                                     self.env)
            self._jnp = jnp
        r = self._jax(*args)
        if isinstance(r, float):          # a constant formula: keep the argument's shape/type
            r = r + self._jnp.zeros_like(self._jnp.asarray(args[0], dtype=float))
        return r

    def numpy(self, *args):
        if self._np is None:
            import numpy as np
            self._np = compile_node(self.node, np, array_functions(np), self.coordinate_map(),
                                    self.env)
        import numpy as np
        args = [np.asarray(a, dtype=float) for a in args]
        with np.errstate(all="ignore"):
            return self._np(*args) + np.zeros_like(args[0])

    def __repr__(self):
        return f"Formula({self.source!r})"


COORDS_2D = ("x|x1", "y|x2")
COORDS_3D = ("x|x1", "y|x2", "z|x3")


def compile_formula(node: Node, env: dict, path: str = "<string>", coords=COORDS_2D,
                    what: str = "formula") -> Formula:
    """Check that every name is a coordinate, a parameter or ``pi`` and return a Formula."""
    allowed = set()
    for c in coords:
        allowed |= set(c.split("|"))
    _check(node, env, allowed, path, what)
    return Formula(node, env, coords)


def _check(n, env, allowed, path, what):
    stack = [n]
    while stack:
        m = stack.pop()
        if isinstance(m, Name):
            if m.key not in allowed and m.key not in env and m.key not in CONSTANTS:
                raise FeError(f"undefined parameter {m.name!r} in {what}: expected a coordinate "
                              f"({', '.join(sorted(allowed))}), a PARAMETER or pi",
                              path, m.line, m.col)
        elif isinstance(m, (Index, Attr, Str)):
            raise FeError(f"expected a {what} of the coordinates, found "
                          f"{'a string' if isinstance(m, Str) else 'an element attribute'}",
                          path, m.line, m.col)
        elif isinstance(m, Unary):
            stack.append(m.operand)
        elif isinstance(m, Binary):
            stack += [m.left, m.right]
        elif isinstance(m, Cond):
            stack += [m.test, m.then, m.other]
        elif isinstance(m, Call):
            stack += list(m.args)


def to_text(n: Node) -> str:
    """A fully parenthesised text form (for repr and error messages)."""
    if isinstance(n, Num):
        return repr(n.value)
    if isinstance(n, Str):
        return '"%s"' % n.value
    if isinstance(n, Name):
        return n.name
    if isinstance(n, Unary):
        return f"({n.op}{to_text(n.operand)})"
    if isinstance(n, Binary):
        op = "-" if n.op == "=" else n.op
        return f"({to_text(n.left)} {op} {to_text(n.right)})"
    if isinstance(n, Cond):
        return f"({to_text(n.test)} ? {to_text(n.then)} : {to_text(n.other)})"
    if isinstance(n, Call):
        return f"{n.func}({', '.join(to_text(a) for a in n.args)})"
    if isinstance(n, Index):
        return f"{n.base}[{to_text(n.index)}]"
    if isinstance(n, Attr):
        return f"{to_text(n.obj)}.{n.name}"
    return "?"


# --- forward-mode derivatives in plain Python (for projecting vertices at load time) ----------

def _d1(func, a):
    """(value, derivative) of a one-argument function at float ``a``."""
    if func == "abs":
        return abs(a), (1.0 if a >= 0 else -1.0)
    if func == "sqr":
        return a * a, 2 * a
    if func == "sqrt":
        r = math.sqrt(a)
        return r, (0.5 / r if r > 0 else math.inf)
    if func == "sin":
        return math.sin(a), math.cos(a)
    if func == "cos":
        return math.cos(a), -math.sin(a)
    if func == "tan":
        t = math.tan(a)
        return t, 1 + t * t
    if func == "asin":
        c = _clip1(a)
        return math.asin(c), (1 / math.sqrt(1 - c * c) if abs(c) < 1 else 0.0)
    if func == "acos":
        c = _clip1(a)
        return math.acos(c), (-1 / math.sqrt(1 - c * c) if abs(c) < 1 else 0.0)
    if func == "atan":
        return math.atan(a), 1 / (1 + a * a)
    if func == "log":
        return math.log(a), 1 / a
    if func == "exp":
        e = math.exp(a)
        return e, e
    if func == "sinh":
        return math.sinh(a), math.cosh(a)
    if func == "cosh":
        return math.cosh(a), math.sinh(a)
    if func == "tanh":
        t = math.tanh(a)
        return t, 1 - t * t
    if func == "asinh":
        return math.asinh(a), 1 / math.sqrt(a * a + 1)
    if func == "acosh":
        return math.acosh(a), 1 / math.sqrt(a * a - 1)
    if func == "atanh":
        return math.atanh(a), 1 / (1 - a * a)
    if func in ("ceil", "floor"):
        return _MATH[func](a), 0.0
    raise ValueError(func)


def dual_eval(n: Node, env: dict, coords: dict, point):
    """Value and gradient (a list) of a formula at ``point`` (floats), by forward mode."""
    k = len(point)
    zero = [0.0] * k
    if isinstance(n, Num):
        return n.value, zero
    if isinstance(n, Name):
        if n.key in coords:
            j = coords[n.key]
            g = list(zero)
            g[j] = 1.0
            return float(point[j]), g
        return (float(env[n.key]) if n.key in env else CONSTANTS[n.key]), zero
    if isinstance(n, Unary):
        v, g = dual_eval(n.operand, env, coords, point)
        if n.op == "-":
            return -v, [-a for a in g]
        if n.op == "+":
            return v, g
        return float(not v), zero
    if isinstance(n, Cond):
        t, _ = dual_eval(n.test, env, coords, point)
        return dual_eval(n.then if t else n.other, env, coords, point)
    if isinstance(n, Call):
        vals = [dual_eval(a, env, coords, point) for a in n.args]
        if len(vals) == 1:
            (a, ga), = vals
            v, d = _d1(n.func, a)
            return v, [d * x for x in ga]
        (a, ga), (b, gb) = vals
        if n.func == "atan2":    # atan2(a, b)
            r2 = a * a + b * b
            return math.atan2(a, b), [(b * p - a * q) / r2 for p, q in zip(ga, gb)]
        if n.func == "pow":
            return _dual_pow(a, ga, b, gb)
        if n.func == "minimum":
            return (a, ga) if a <= b else (b, gb)
        if n.func == "maximum":
            return (a, ga) if a >= b else (b, gb)
        raise ValueError(n.func)
    if isinstance(n, Binary):
        a, ga = dual_eval(n.left, env, coords, point)
        b, gb = dual_eval(n.right, env, coords, point)
        op = n.op
        if op == "+":
            return a + b, [p + q for p, q in zip(ga, gb)]
        if op in ("-", "="):
            return a - b, [p - q for p, q in zip(ga, gb)]
        if op == "*":
            return a * b, [p * b + a * q for p, q in zip(ga, gb)]
        if op == "/":
            return a / b, [(p * b - a * q) / (b * b) for p, q in zip(ga, gb)]
        if op == "^":
            return _dual_pow(a, ga, b, gb)
        if op == "%":
            return math.fmod(a, b), ga
        return _binop_float(op, a, b), zero
    raise ValueError(f"cannot differentiate {type(n).__name__}")


def _dual_pow(a, ga, b, gb):
    if all(q == 0 for q in gb):
        v = _binop_float("^", a, b)
        d = b * _binop_float("^", a, b - 1) if b != 0 else 0.0
        return v, [d * p for p in ga]
    v = a ** b
    if isinstance(v, complex):
        raise ValueError("negative number to a fractional power")
    la = math.log(a) if a > 0 else 0.0
    return v, [v * (q * la + (b * p / a if a != 0 else 0.0)) for p, q in zip(ga, gb)]


def _formula_value_and_grad(self, *point):
    """Value and gradient of the formula at a point (plain floats, no JAX)."""
    return dual_eval(self.node, self.env, self.coordinate_map(), [float(p) for p in point])


Formula.value_and_grad = _formula_value_and_grad
