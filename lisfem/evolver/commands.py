"""Surface Evolver's command language (READ section, ``--commands``): a parser into an AST.

Only parsing lives here; :mod:`lisfem.evolver.interpreter` executes the tree. Supported commands::

    gogo := { r; { g 10; V } 40 }      user command definition (a Define node)
    { g 10; V } 40                     compound command with a repetition count
    g 10   g10   g                     iterate (Builtin "g", arg)
    r  V  u  v  l 0.2  t 0.01  q       refine, average, equiangulate (no-op), volumes, long/short
    hessian   hessian_seek [expr]
    print expr   printf "fmt", e1, e2 ...
    set body[1] target expr            (SetAttr)
    set quantity q target expr         (SetQuantity; also q.target := expr)
    list quantities                    (ListQuantities)
    name := expr   name += expr ...    (Assign)
    hessian_normal off                 toggles (Toggle)
    if expr then cmd [else cmd]
    quit / q / bye [expr]
    gogo  gogo 3                       run a user command (Run)

Anything else that is recognisably a command (a keyword or single letter lisfem does not know,
``foreach``, ``refine edge where ...``, redirections ``>> "file"``...) becomes an
:class:`Unsupported` node spanning up to the next ``;`` or line end at the same brace depth, so a
file that merely *defines* such commands loads; running one raises :class:`FeError` naming the
command and its line.

Separators: ``;`` and line ends; inside braces line ends separate commands too.
"""

from __future__ import annotations

from dataclasses import dataclass

from lisfem.evolver.errors import FeError
from lisfem.evolver.expr import Name, Node, Num, Stream, parse_expr
from lisfem.evolver.lexer import Token, tokenize


@dataclass(frozen=True)
class Cmd:
    line: int
    col: int


@dataclass(frozen=True)
class Builtin(Cmd):
    name: str                  # "g", "r", "V", "u", "v", "l", "t", "hessian", "hessian_seek",
    arg: Node | None = None    # "recalc", "quit"
    count: Node | None = None


@dataclass(frozen=True)
class Block(Cmd):
    commands: tuple
    count: Node | None = None


@dataclass(frozen=True)
class Define(Cmd):
    name: str
    body: Block


@dataclass(frozen=True)
class Run(Cmd):
    name: str
    count: Node | None = None


@dataclass(frozen=True)
class Assign(Cmd):
    name: str
    op: str                    # ":=", "+=", "-=", "*=", "/="
    value: Node


@dataclass(frozen=True)
class Print(Cmd):
    value: Node


@dataclass(frozen=True)
class Printf(Cmd):
    fmt: Node
    args: tuple


@dataclass(frozen=True)
class SetAttr(Cmd):
    element: str               # "body"
    index: Node
    attr: str                  # "target"
    value: Node


@dataclass(frozen=True)
class SetQuantity(Cmd):
    name: str                  # the quantity's lower-case name (resolved when run)
    attr: str                  # "target"
    value: Node


@dataclass(frozen=True)
class ListQuantities(Cmd):
    pass


@dataclass(frozen=True)
class Toggle(Cmd):
    name: str
    state: bool


@dataclass(frozen=True)
class If(Cmd):
    test: Node
    then: Cmd
    other: Cmd | None = None


@dataclass(frozen=True)
class Unsupported(Cmd):
    name: str
    text: str = ""
    path: str = ""


TOGGLES = frozenset("""
ambient_pressure approximate_curvature area_normalization assume_oriented augmented_hessian
autochop autodisplay autopop autopop_quartic autorecalc backcull bezier_basis big_endian blas_flag
boundary_curvature break_after_warning break_on_warning check_increase circular_arc_draw
clip_view clipped colormap conf_edge conj_grad connected convert_to_quantities debug
detorus_sticky deturck diffusion dirichlet_mode effective_area estimate facet_colors
force_deletion force_edgeswap full_bounding_box gravity gv_binary hessian_diff hessian_normal
hessian_normal_one hessian_normal_perp hessian_quiet hessian_special_normal homothety
immediate_autopop interp_bdry_param interp_normals itdebug iteration jiggle k_altitude_mode
kusner laplacian_mean_curvature linear_metric little_endian memdebug metis_factor metric_convert
function_quantity_sparse no_dump normal_motion old_area pinning pop_disjoin pop_enjoin post_project
pressure ps_cmykflag ps_colorflag ps_crossingflag ps_gridflag ps_labelflag quantities_only quiet
quietgo quietload raw_cells rgb_colors ribiere rotate_lights runge_kutta self_similar shading
show_all_edges show_all_quantities show_inner show_outer slice_view smooth_graph sobolev_mode
sparse_constraints squared_gradient star_finagling thicken torus_filled transforms verbose
view_transforms_use_unique_point visibility_test volgrads_every ysmp
""".split())

# single letters lisfem runs; every other letter is parsed as Unsupported
LETTERS_WITH_ARG = {"g": "count", "l": "length", "t": "length"}
LETTERS_PLAIN = {"r", "V", "u", "v"}
QUIT_WORDS = {"q", "quit", "bye", "exit"}
WORD_BUILTINS = {"hessian", "hessian_seek", "recalc"}
_SEPARATORS = (";",)


class _Parser:
    def __init__(self, tokens, path):
        self.s = Stream(tokens, path)
        self.path = path

    # -- helpers --------------------------------------------------------------------------
    def at_sep(self, tok: Token | None = None) -> bool:
        t = tok or self.s.peek()
        return t.kind in ("nl", "eof") or t.is_op(";", "}")

    def skip_seps(self):
        while self.s.peek().kind == "nl" or self.s.peek().is_op(";"):
            self.s.next()

    def optional_expr(self) -> Node | None:
        """An expression on the same line, if one follows."""
        if self.at_sep() or self.s.peek().is_op("{", ">>", ">>>", "|"):
            return None
        return parse_expr(self.s)

    def skip_unsupported(self, start: Token, name: str) -> Unsupported:
        depth = 0
        parts = []
        while True:
            t = self.s.peek()
            if t.kind == "eof":
                break
            if depth == 0 and (t.kind == "nl" or t.is_op(";", "}")):
                break
            if t.is_op("{", "(", "["):
                depth += 1
            elif t.is_op("}", ")", "]"):
                depth -= 1
            elif t.kind == "nl":
                pass
            parts.append(str(t.value) if t.kind != "str" else '"%s"' % t.value)
            self.s.next()
        return Unsupported(start.line, start.col, name, " ".join(parts), self.path)

    # -- grammar --------------------------------------------------------------------------
    def parse_list(self, closing: bool) -> list:
        out = []
        while True:
            self.skip_seps()
            t = self.s.peek()
            if t.kind == "eof":
                if closing:
                    raise self.s.error("'}' to close the command block")
                return out
            if t.is_op("}"):
                if not closing:
                    raise self.s.error("a command ('}' without a matching '{')")
                return out
            out.append(self.command())
            t = self.s.peek()
            if not (self.at_sep() or (closing and t.is_op("}"))):
                raise self.s.error("';' or a line end after the command")

    def block(self) -> Block:
        t = self.s.expect_op("{")
        cmds = self.parse_list(closing=True)
        self.s.expect_op("}")
        return Block(t.line, t.col, tuple(cmds), None)

    def command(self) -> Cmd:
        s = self.s
        t = s.peek()
        if t.is_op("{"):
            b = self.block()
            count = self.optional_expr()
            cmd: Cmd = Block(b.line, b.col, b.commands, count)
            return self._redirect(cmd, t)
        if t.kind != "ident":
            if t.kind == "num" or t.is_op("(", "-"):
                # a bare expression is printed by SE ("2+3" at the prompt)
                return Print(t.line, t.col, parse_expr(s))
            raise s.error("a command")
        word = t.value
        low = word.lower()
        nxt = s.peek(1)
        # assignments and definitions
        if nxt.is_op(":=", "+=", "-=", "*=", "/=") and len(word) > 1:
            s.next()
            op = s.next().value
            if op == ":=" and s.peek().is_op("{"):
                return Define(t.line, t.col, low, self.block())
            return Assign(t.line, t.col, low, op, parse_expr(s))
        if nxt.is_op("[") and low in ("body", "bodies") and not nxt.ws_before:
            # body[1].target := expr
            save = s.i
            e = parse_expr(s)
            if s.peek().is_op(":=") and getattr(e, "name", None) == "target":
                s.next()
                return SetAttr(t.line, t.col, "body", e.obj.index, "target", parse_expr(s))
            s.i = save
            return self.skip_unsupported(t, low)
        if nxt.is_op(".") and not nxt.ws_before and len(word) > 1:
            # quantity.target := expr
            save = s.i
            e = parse_expr(s)
            if s.peek().is_op(":=") and getattr(e, "name", None) == "target" and \
                    isinstance(getattr(e, "obj", None), Name):
                s.next()
                return SetQuantity(t.line, t.col, e.obj.key, "target", parse_expr(s))
            s.i = save
        if low == "list" and nxt.is_word("quantities", "quantity"):
            s.next()
            s.next()
            return self._redirect(ListQuantities(t.line, t.col), t)
        if low == "set":
            return self._set(t)
        if low in ("print",):
            s.next()
            if self.at_sep():
                raise s.error("an expression to print")
            return self._redirect(Print(t.line, t.col, parse_expr(s)), t)
        if low == "printf":
            s.next()
            fmt = parse_expr(s)
            args = []
            while s.peek().is_op(","):
                s.next()
                args.append(parse_expr(s))
            return self._redirect(Printf(t.line, t.col, fmt, tuple(args)), t)
        if low in QUIT_WORDS and (word != "Q"):
            s.next()
            return Builtin(t.line, t.col, "quit", self.optional_expr(), None)
        if low == "if":
            return self._if(t)
        if low in WORD_BUILTINS:
            s.next()
            arg = self.optional_expr() if low == "hessian_seek" else None
            return self._redirect(Builtin(t.line, t.col, low, arg, None), t)
        if low in TOGGLES:
            s.next()
            state = True
            if s.peek().is_word("on", "off"):
                state = s.next().lower == "on"
            elif not self.at_sep():
                return self.skip_unsupported(t, low)
            return Toggle(t.line, t.col, low, state)
        # single-letter commands, also glued to their argument: g10
        letter, glued = word[0], word[1:]
        if len(word) == 1 or (glued.isdigit() and letter in LETTERS_WITH_ARG or
                              glued.isdigit() and letter in LETTERS_PLAIN):
            if letter in LETTERS_WITH_ARG:
                s.next()
                arg = Num(t.line, t.col + 1, float(glued)) if glued else self.optional_expr()
                return self._redirect(Builtin(t.line, t.col, letter, arg, None), t)
            if letter in LETTERS_PLAIN:
                s.next()
                count = Num(t.line, t.col + 1, float(glued)) if glued else self.optional_expr()
                return self._redirect(Builtin(t.line, t.col, letter, None, count), t)
            if len(word) == 1:
                s.next()
                return self.skip_unsupported(t, word)
        if low in _UNSUPPORTED_WORDS or len(word) == 1:
            s.next()
            return self.skip_unsupported(t, low)
        # anything else: a user command (resolved when run), maybe with a repetition count
        s.next()
        count = None
        if not self.at_sep():
            if s.peek().kind == "num" or s.peek().is_op("("):
                count = parse_expr(s)
            else:
                return self.skip_unsupported(t, low)
        return self._redirect(Run(t.line, t.col, low, count), t)

    def _redirect(self, cmd: Cmd, start: Token) -> Cmd:
        t = self.s.peek()
        if t.is_op(">>", ">>>", "|"):
            u = self.skip_unsupported(start, f"output redirection '{t.value}'")
            return u
        return cmd

    def _set(self, t: Token) -> Cmd:
        s = self.s
        s.next()
        e = s.peek()
        if e.is_word("body") and s.peek(1).is_op("["):
            s.next()
            s.next()
            idx = parse_expr(s)
            s.expect_op("]")
            attr = s.peek()
            if attr.is_word("target", "volume"):
                s.next()
                return SetAttr(t.line, t.col, "body", idx, "target", parse_expr(s))
            return self.skip_unsupported(t, "set body " + (attr.lower or str(attr.value)))
        if e.is_word("quantity") and s.peek(1).kind == "ident":
            s.next()
            nt = s.next()
            attr = s.peek()
            if attr.is_word("target"):
                s.next()
                return SetQuantity(t.line, t.col, nt.lower, "target", parse_expr(s))
            return self.skip_unsupported(t, "set quantity " + (attr.lower or str(attr.value)))
        return self.skip_unsupported(t, "set " + (e.lower or str(e.value)))

    def _if(self, t: Token) -> Cmd:
        s = self.s
        s.next()
        test = parse_expr(s)
        s.skip_nl()
        if not s.peek().is_word("then"):
            raise s.error("THEN after the IF condition")
        s.next()
        s.skip_nl()
        then = self.command()
        other = None
        save = s.i
        s.skip_nl()
        if s.peek().is_word("else"):
            s.next()
            s.skip_nl()
            other = self.command()
        else:
            s.i = save
        return If(t.line, t.col, test, then, other)


_UNSUPPORTED_WORDS = frozenset("""
foreach while do for refine delete unset fix unfix list show dump read exec system
define procedure function return break continue saddle eigenprobe ritz lanczos histogram
loghistogram chop pop pop_edge pop_vertex edgeswap equiangulate vertex_average rawv rawestv
topinfo quantities help load replace_load permload shell history close_show postscript
geomview geompipe wrap_vertex reverse_orientation metis_factor burchard hessian_menu
""".split())


def parse_commands(text_or_tokens, path: str = "<commands>") -> list:
    """Parse command text (or cmd-mode tokens) into a list of :class:`Cmd` nodes."""
    if isinstance(text_or_tokens, str):
        toks = tokenize(text_or_tokens, path, "cmd", switch_on_read=False)
    else:
        toks = list(text_or_tokens)
    p = _Parser(toks, path)
    try:
        return p.parse_list(closing=False)
    except RecursionError:
        t = p.s.peek()
        raise FeError("commands nested too deeply", path, t.line, t.col) from None
