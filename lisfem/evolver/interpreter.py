"""The interpreter: runs parsed Surface Evolver commands against a session (an engine).

``execute(model_or_state, commands, engine, out=sys.stdout)``

``model_or_state``: a :class:`~lisfem.evolver.datafile.FeModel` (or any object with ``commands``,
``parameters`` and ``body_ids``, or with a ``.model`` attribute holding one). ``commands``: command
text, or a list of AST nodes from :func:`~lisfem.evolver.commands.parse_commands`. ``engine`` provides

    iterate(n)            SE ``g n`` (lisfem runs its Newton solver; see the engine's docs)
    hessian()             one Newton step
    hessian_seek([s])     Newton direction with a line search (``s`` only if given)
    refine()              ``r``
    refine_long(length)   ``l length``
    delete_short(length)  ``t length``
    average()             ``V``
    total_energy          attribute, property or method
    volume(body), pressure(body), target(body), set_target(body, value)
    optional: toggle(name, state), set_parameter(name, value), equiangulate() (``u``),
              recalc(), and any attribute named in an expression (``total_length`` ...);
              a surface engine (:mod:`lisfem.evolver.surface_engine`) also
              refine_edges_on_constraint(key) (``refine edges where on_constraint N``) and
              remove_thin(area) (``w area``), refused on the string model's engine

Body arguments are lisfem body names ("body1"), mapped from SE numbers through ``body_ids``.
Output (``print``, ``printf``, ``v``) goes to ``out``; toggles without meaning in lisfem are noted
through ``logging`` at INFO level. A command outside the subset that is *run* raises
:class:`FeError` naming it and its line. Returns True when a ``quit`` was executed.
"""

from __future__ import annotations

import logging
import re
import sys

from lisfem.evolver import commands as C
from lisfem.evolver.errors import FeError
from lisfem.evolver.expr import Attr, Index, Name, Node, Str, const_eval

log = logging.getLogger(__name__)

#: what some of Surface Evolver's commands lisfem refuses do (named in the refusal)
UNSUPPORTED_WHAT = {
    "o": "vertex popping", "O": "edge popping", "n": "notching ridges and valleys",
    "w": "weeding small elements", "j": "jiggling", "m": "a fixed motion scale",
    "K": "skinny-triangle refinement", "e": "extrapolation", "pop": "vertex popping",
    "pop_edge": "edge popping", "pop_vertex": "vertex popping",
}
#: Surface Evolver commands with an argument that the parser reads as a call ``name N``
UNSUPPORTED_RUN = {"lagrange": "Lagrange elements of higher order"}
MAX_REPEAT = 10_000_000
MAX_CALL_DEPTH = 100


class _Quit(Exception):
    pass


class _Context:
    def __init__(self, model, engine, out, path):
        self.model = model
        self.engine = engine
        self.out = out
        self.path = path
        self.vars = {k.lower(): float(v) for k, v in dict(getattr(model, "parameters", {})
                                                           or {}).items()}
        self.user = dict(getattr(model, "commands", {}) or {})
        self.body_ids = dict(getattr(model, "body_ids", {}) or {})
        self.depth = 0

    # -- values ----------------------------------------------------------------------------
    def body_name(self, node: Node, index: Node) -> str:
        n = self.eval(index)
        if not float(n).is_integer() or int(n) not in self.body_ids:
            raise FeError(f"body[{n:g}] does not exist: expected one of "
                          f"{sorted(self.body_ids) or 'no bodies'}", self.path, node.line,
                          node.col)
        return self.body_ids[int(n)]

    def engine_value(self, name: str, node: Node):
        if not hasattr(self.engine, name):
            raise FeError(f"unknown name {name!r}: expected a parameter, a variable, "
                          f"total_energy or body[n].volume/pressure/target", self.path,
                          node.line, node.col)
        v = getattr(self.engine, name)
        return v() if callable(v) else v

    def quantity(self, name: str, node: Node) -> dict:
        q = getattr(self.engine, "quantities", None)
        values = q() if callable(q) else {}
        if name not in values:
            raise FeError(f"quantity {name!r} does not exist: expected one of "
                          f"{sorted(values) or 'no quantities'}", self.path, node.line,
                          node.col)
        return values[name]

    def lookup(self, node: Node):
        if isinstance(node, Name):
            return self.engine_value(node.key, node)
        if isinstance(node, Attr) and isinstance(node.obj, Name) and \
                node.name in ("value", "pressure", "target", "modulus"):
            v = self.quantity(node.obj.key, node)[node.name]
            if v is None:
                raise FeError(f"quantity {node.obj.name!r} has no {node.name} (a "
                              f"{self.quantity(node.obj.key, node)['kind']} quantity)",
                              self.path, node.line, node.col)
            return v
        if isinstance(node, Attr) and isinstance(node.obj, Index) and node.obj.base in (
                "body", "bodies"):
            body = self.body_name(node, node.obj.index)
            if node.name in ("volume", "pressure", "target"):
                return getattr(self.engine, node.name)(body)
            raise FeError(f"body attribute {node.name!r} is not supported: expected volume, "
                          f"pressure or target", self.path, node.line, node.col)
        raise FeError("expected a number, a variable, total_energy or body[n].attribute",
                      self.path, node.line, node.col)

    def eval(self, node: Node) -> float:
        return const_eval(node, self.vars, self.path, self.lookup)

    def count(self, node: Node | None, default: int = 1) -> int:
        if node is None:
            return default
        v = self.eval(node)
        if not float(v).is_integer() or v < 0 or v > MAX_REPEAT:
            raise FeError(f"expected a non-negative whole repetition count, found {v:g}",
                          self.path, node.line, node.col)
        return int(v)

    # -- commands --------------------------------------------------------------------------
    def run_list(self, cmds):
        for c in cmds:
            self.run(c)

    def run(self, c):
        e = self.engine
        if isinstance(c, C.Block):
            for _ in range(self.count(c.count)):
                self.run_list(c.commands)
        elif isinstance(c, C.Define):
            self.user[c.name] = c.body
        elif isinstance(c, C.Run):
            body = self.user.get(c.name)
            if body is None and c.name in UNSUPPORTED_RUN:
                raise FeError(f"command {c.name!r} ({UNSUPPORTED_RUN[c.name]}) is not supported "
                              f"by lisfem", self.path, c.line, c.col)
            if body is None:
                raise FeError(f"unknown command {c.name!r}: expected a built-in command or a "
                              f"user command defined with {c.name} := {{ ... }}", self.path,
                              c.line, c.col)
            if self.depth > MAX_CALL_DEPTH:
                raise FeError(f"user command {c.name!r} calls itself too deeply", self.path,
                              c.line, c.col)
            self.depth += 1
            path = self.path
            if body is (getattr(self.model, "commands", None) or {}).get(c.name):
                # a procedure of the file: its lines are the file's
                self.path = getattr(self.model, "source", path)
            try:
                for _ in range(self.count(c.count)):
                    self.run(body)
            finally:
                self.depth -= 1
                self.path = path
        elif isinstance(c, C.Builtin):
            self.builtin(c)
        elif isinstance(c, C.Assign):
            v = self.eval(c.value)
            old = self.vars.get(c.name, 0.0)
            v = {":=": v, "+=": old + v, "-=": old - v, "*=": old * v,
                 "/=": old / v if v else float("inf")}[c.op]
            self.vars[c.name] = v
            if hasattr(e, "set_parameter"):
                e.set_parameter(c.name, v)
        elif isinstance(c, C.Print):
            if isinstance(c.value, Str):
                print(c.value.value, file=self.out)
            else:
                print(format_number(self.eval(c.value)), file=self.out)
        elif isinstance(c, C.Printf):
            self.out.write(self.printf(c))
        elif isinstance(c, C.SetAttr):
            e.set_target(self.body_name(c, c.index), self.eval(c.value))
        elif isinstance(c, C.SetQuantity):
            if self.quantity(c.name, c)["kind"] != "fixed":
                raise FeError(f"quantity {c.name!r} is not FIXED: only a FIXED quantity has a "
                              f"target", self.path, c.line, c.col)
            e.set_quantity_target(c.name, self.eval(c.value))
        elif isinstance(c, C.ListQuantities):
            self.report_quantities()
        elif isinstance(c, C.Toggle):
            if hasattr(e, "toggle"):
                e.toggle(c.name, c.state)
            else:
                log.info("line %d: toggle %s %s has no effect in lisfem", c.line, c.name,
                         "on" if c.state else "off")
        elif isinstance(c, C.If):
            if self.eval(c.test):
                self.run(c.then)
            elif c.other is not None:
                self.run(c.other)
        elif isinstance(c, C.Unsupported) and self.surface_command(c):
            pass
        elif isinstance(c, C.Unsupported):
            what = UNSUPPORTED_WHAT.get(c.name)
            raise FeError(f"command {c.name!r}{f' ({what})' if what else ''} is not "
                          f"supported by lisfem", c.path or self.path, c.line, c.col)
        else:
            raise FeError(f"cannot run {type(c).__name__}", self.path, c.line, c.col)

    def surface_command(self, c: C.Unsupported) -> bool:
        """The commands only a surface engine runs (:mod:`lisfem.evolver.surface_engine`):
        ``refine edges where on_constraint N``, ``w AREA``, ``G VALUE`` (the gravity constant)
        and ``U`` (the conjugate-gradient toggle of Surface Evolver's gradient method: no
        effect on lisfem's Newton, noted); True if run."""
        e = self.engine
        if c.name == "refine" and hasattr(e, "refine_edges_on_constraint"):
            from lisfem.evolver.surface_engine import REFINE_ON_CONSTRAINT
            m = REFINE_ON_CONSTRAINT.match(c.text or "")
            if m:
                key = m.group(1)
                try:
                    key = int(float(key))
                except ValueError:
                    pass
                e.refine_edges_on_constraint(key, c.line, c.col)
                return True
        if c.name == "G" and hasattr(e, "set_gravity"):
            try:
                value = float((c.text or "").replace(" ", ""))
            except ValueError:
                raise FeError(f"'G' needs a gravity constant, e.g. 'G 5', not {c.text!r}",
                              c.path or self.path, c.line, c.col) from None
            e.set_gravity(value)
            return True
        if c.name == "U" and hasattr(e, "conjugate_gradient_toggle"):
            e.conjugate_gradient_toggle(c.line)
            return True
        if c.name == "w" and hasattr(e, "remove_thin"):
            try:
                area = float(c.text)
            except (TypeError, ValueError):
                raise FeError(f"'w' needs a facet area, e.g. 'w 0.001', not {c.text!r}",
                              c.path or self.path, c.line, c.col) from None
            e.remove_thin(area)
            return True
        return False

    def builtin(self, c: C.Builtin):
        e = self.engine
        n = c.name
        if n == "quit":
            raise _Quit()
        if n == "g":
            e.iterate(self.count(c.arg, 1))
            return
        if n in ("l", "t"):
            if c.arg is None:
                raise FeError(f"'{n}' needs a length (SE would prompt for it): expected "
                              f"'{n} 0.1'", self.path, c.line, c.col)
            length = self.eval(c.arg)
            (e.refine_long if n == "l" else e.delete_short)(length)
            return
        if n == "hessian":
            e.hessian()
            return
        if n == "hessian_seek":
            if c.arg is None:
                e.hessian_seek()
            else:
                e.hessian_seek(self.eval(c.arg))
            return
        if n == "recalc":
            if hasattr(e, "recalc"):
                e.recalc()
            return
        for _ in range(self.count(c.count)):
            if n == "r":
                e.refine()
            elif n == "V":
                e.average()
            elif n == "u":
                if hasattr(e, "equiangulate"):
                    e.equiangulate()
                # otherwise a no-op: SE's 'u' is inoperative in the string model
            elif n == "v":
                self.report_volumes()
            else:
                raise FeError(f"command {n!r} is not supported by lisfem", self.path,
                              c.line, c.col)

    def report_volumes(self):
        e = self.engine
        print("Body          target volume           actual volume          pressure",
              file=self.out)
        for num, name in sorted(self.body_ids.items()):
            t = e.target(name)
            target = f"{t:22.15g}" if t is not None else f"{'------------':>22}"
            print(f"{num:3d}  {target}  {e.volume(name):22.15g}  "
                  f"{e.pressure(name):17.15g}", file=self.out)
        if getattr(e, "quantities", None) is not None and e.quantities():
            self.report_quantities()

    def report_quantities(self):
        """``list quantities`` (and after ``v``): every named quantity's kind, value, target
        and pressure (Lagrange multiplier of a FIXED one)."""
        q = getattr(self.engine, "quantities", None)
        values = q() if callable(q) else {}
        print("Quantity            kind                   value                target"
              "              pressure", file=self.out)
        for name, v in values.items():
            tgt = f"{v['target']:21.15g}" if v["target"] is not None else f"{'-':>21}"
            prs = f"{v['pressure']:21.15g}" if v["pressure"] is not None else f"{'-':>21}"
            print(f"{name:18s}  {v['kind']:9s}  {v['value']:21.15g} {tgt} {prs}",
                  file=self.out)

    def printf(self, c: C.Printf) -> str:
        if not isinstance(c.fmt, Str):
            raise FeError("printf needs a quoted format string first", self.path,
                          c.fmt.line, c.fmt.col)
        vals = [a.value if isinstance(a, Str) else self.eval(a) for a in c.args]
        return c_format(c.fmt.value, vals, self.path, c.line, c.col)


_SPEC = re.compile(r"%([-+ #0]*)(\*|\d+)?(?:\.(\*|\d+))?(?:hh|h|ll|l|L|q|j|z|t)?([diouxXeEfFgGcs%])")


def c_format(fmt: str, values, path="<commands>", line=0, col=0) -> str:
    """C-style printf formatting of floats and strings (SE's printf)."""
    out = []
    vals = list(values)
    pos = 0
    k = 0

    def take():
        nonlocal k
        if k >= len(vals):
            raise FeError(f"printf: the format {fmt!r} needs more values than the "
                          f"{len(vals)} given", path, line, col)
        v = vals[k]
        k += 1
        return v

    for m in _SPEC.finditer(fmt):
        out.append(fmt[pos:m.start()])
        pos = m.end()
        flags, width, prec, conv = m.groups()
        if conv == "%":
            out.append("%")
            continue
        if width == "*":
            width = str(int(take()))
        if prec == "*":
            prec = str(int(take()))
        spec = "%" + flags + (width or "") + ("." + prec if prec is not None else "")
        v = take()
        if conv == "s":
            out.append((spec + "s") % (v if isinstance(v, str) else format_number(v).strip()))
        elif isinstance(v, str):
            raise FeError(f"printf: %{conv} needs a number, found a string", path, line, col)
        elif conv in "diouxXc":
            iv = int(v) if v == v and abs(v) != float("inf") else 0
            out.append((spec + ("d" if conv in "iu" else conv)) % (iv if conv != "c" else
                                                                   chr(iv % 0x110000)))
        else:
            out.append((spec + conv) % v)
    out.append(fmt[pos:])
    return "".join(out)


def format_number(v: float) -> str:
    """How SE's ``print`` shows a number: 15 significant digits, right-aligned in 20."""
    if float(v).is_integer() and abs(v) < 1e15:
        return f"{int(v):20d}"
    return f"{v:20.15g}"


def execute(model_or_state, commands, engine, out=None) -> bool:
    """Run ``commands`` (text or AST list) against ``engine``; True if ``quit`` was run."""
    model = getattr(model_or_state, "model", None)
    if model is None or not hasattr(model, "commands"):
        model = model_or_state
    path = getattr(model, "source", "<commands>")
    if isinstance(commands, str):
        commands = C.parse_commands(commands, "<commands>")
        path = "<commands>"
    ctx = _Context(model, engine, out if out is not None else sys.stdout, path)
    try:
        ctx.run_list(commands)
    except _Quit:
        return True
    except RecursionError:
        raise FeError("commands nested too deeply", path, 0, 0) from None
    return False
