"""The datafile's grammar: tokens (:mod:`lisfem.evolver.lexer`) -> typed declarations
(:mod:`lisfem.evolver.declarations`). One concept, the file's grammar, in one module (over 600
lines: one method per declaration and element section).

:class:`Reader` reads the top section (``PARAMETER``, ``CONSTRAINT``, ``DEFINE``, the model
keywords), the element sections (``VERTICES``, ``EDGES``, ``FACES``, ``BODIES``) and hands the
``READ`` section to the command parser (:mod:`lisfem.evolver.commands`). It checks what the grammar
alone can say (a number where one is expected, elements referring to defined elements, faces
whose edges chain, duplicate numbers); the checks that need the values of several declarations
are :mod:`lisfem.evolver.checks`. The supported subset is listed in :mod:`lisfem.evolver.datafile`.
"""

from __future__ import annotations

import math
import re
from typing import Mapping

from lisfem.model import validation
from lisfem.evolver import commands as C
from lisfem.evolver import quantities
from lisfem.evolver import soapfilm_sections
from lisfem.evolver.declarations import (BodyDecl, BoundaryDecl, ConstraintDecl, Declarations,
                                         EdgeDecl, FaceDecl, VertexDecl)
from lisfem.evolver.errors import FeError
from lisfem.evolver.expr import (COORDS_2D, COORDS_3D, Stream, compile_formula, const_eval,
                                 parse_expr)
from lisfem.evolver.lexer import tokenize
from lisfem.evolver.plane import settle


UNSUPPORTED_TOP = {
    "quadratic": "QUADRATIC (curved) edges without length_method_name "
                 "\"circular_arc_length\" (lisfem's arc element is SE's circular-arc model)",
    "lagrange": "the Lagrange model", "lagrange_order": "the Lagrange model",
    "simplex_representation": "the simplex model",
    "torus": "the TORUS model", "torus_filled": "the TORUS model",
    "periodic": "PERIODIC boundary conditions", "symmetry_group": "SYMMETRY_GROUP",
    "metric": "a background METRIC", "conformal_metric": "a CONFORMAL_METRIC",
    "klein_metric": "the Klein metric",
    "pressure": "the ideal-gas model (top-level PRESSURE)",
    "phasefile": "PHASEFILE (phase-dependent tensions)",
    "length_method_name": "LENGTH_METHOD_NAME", "area_method_name": "AREA_METHOD_NAME",
    "volume_method_name": "VOLUME_METHOD_NAME",
    "mobility": "MOBILITY", "mobility_tensor": "MOBILITY_TENSOR",
    "surface_energy": "SURFACE_ENERGY", "optimizing_parameter_function": "this declaration",
    "view_transforms": "VIEW_TRANSFORMS", "view_transform_generators": "view transforms",
    "functions": "user FUNCTION declarations", "procedures": "PROCEDURE declarations",
    "function": "user FUNCTION declarations", "procedure": "PROCEDURE declarations",
    "autopop": None, "autochop": None,
    "wulff": "WULFF (a crystalline integrand: energy by Wulff vectors)",
}
_IGNORED_FLAGS = {"keep_originals", "linear", "effective_area", "conj_grad", "check_increase",
                  "runge_kutta", "approximate_curvature", "hessian_normal", "hessian_quiet",
                  "ysmp", "autopop", "autochop", "clip_view", "total_time", "jiggle",
                  "symmetric_content", "string", "spring_constant"}
_VALUE_DECLS = {"scale_limit", "constraint_tolerance", "target_tolerance", "scale",
                "temperature", "gap_constant", "spring_constant", "diffusion",
                "hessian_epsilon", "autochop_length", "jiggle_temperature"}
_TOP_KEYWORDS = ("STRING, SPACE_DIMENSION, SURFACE_DIMENSION, PARAMETER, CONSTRAINT, "
                 "GRAVITY_CONSTANT, DEFINE, AXISYMMETRIC, VERTICES")


def _expected_top():
    return f"a top-section declaration ({_TOP_KEYWORDS}, ...)"


class Reader:
    """The grammar of a datafile: tokens -> :class:`Declarations` (``self.d``)."""

    def __init__(self, text: str, path: str, parameters: Mapping | None):
        self.path = path
        self.toks = tokenize(text, path, "data")
        self.s = Stream(self.toks, path)
        self.d = Declarations(path, _overrides(parameters, path))

    # -- small helpers --------------------------------------------------------------------
    def err(self, msg, tok=None):
        tok = tok or self.s.peek()
        return FeError(msg, tok.path or self.path, tok.line, tok.col)

    def expected(self, what, tok=None):
        tok = tok or self.s.peek()
        return self.err(f"expected {what}, found {tok.describe()}", tok)

    def skip_nl(self):
        self.s.skip_nl()

    def const(self, what="a constant expression"):
        t = self.s.peek()
        if t.kind in ("nl", "eof") or (t.kind == "op" and t.value not in ("-", "+", "(", "!")):
            raise self.expected(what)
        node = parse_expr(self.s)
        self.d.const_nodes.append((what, node, t))    # for the parameter laws (fe.laws)
        self.last_node = node
        return const_eval(node, self.d.env, self.path)

    def integer(self, what, signed=False):
        t = self.s.peek()
        sign = 1
        if signed and t.is_op("-", "+"):
            sign = -1 if t.value == "-" else 1
            self.s.next()
            t2 = self.s.peek()
            if t2.kind != "num":
                raise self.expected(what, t2)
            t = t2
        if t.kind != "num" or not float(t.value).is_integer():
            raise self.expected(what, t)
        self.s.next()
        return sign * int(t.value), t

    def formula(self, what):
        self.skip_nl()
        t = self.s.peek()
        if t.kind == "eof" or (t.kind == "op" and t.value not in ("-", "+", "(", "!")) \
                or (t.kind == "ident" and t.lower in _SECTION_WORDS):
            raise self.expected(f"a {what}")
        node = parse_expr(self.s)
        env = self.d.env
        if not self.declared_string():     # SOAPFILM: G is the gravity constant (sphere.fe)
            env = {**env, "g": self.d.gravity}
        return self.compiled(node, env, self.coords(), what), node

    def compiled(self, node, env, coords, what):
        """:func:`~lisfem.evolver.expr.compile_formula`, with a name the file DEFINEs as an
        element attribute (addload_example.fe's ``angle`` in a constraint's ENERGY) refused as
        that, not as an undefined parameter."""
        try:
            return compile_formula(node, env, self.path, coords, what=what)
        except FeError as exc:
            m = re.match(r"undefined parameter '([^']*)'", exc.message)
            kinds = [k for k, names in self.d.attributes.items()
                     if m and m.group(1).lower() in names]
            if not kinds:
                raise
            raise FeError(f"{m.group(1)!r} in a {what} is the {kinds[0]} attribute the file "
                          f"DEFINEs: element attributes in formulas and integrands are not "
                          "supported by lisfem (a PARAMETER is)", exc.path, exc.line,
                          exc.column) from None

    def coords(self):
        """The coordinate names a formula may use so far: ``x y`` in a plane file, ``x y z`` in
        a (maybe planar) 3D one; :func:`lisfem.evolver.plane.settle` recompiles the formulas once
        the vertices say which (:data:`COORDS_3D`)."""
        if self.d.space_dimension == 2 or self.d.model not in ("string", "soapfilm"):
            return COORDS_2D
        return COORDS_3D

    def declared_string(self):
        """True once the file has said it is a curve problem (``STRING``, ``SURFACE_DIMENSION
        1``, ``SPACE_DIMENSION 2`` or lisfem's ``AXISYMMETRIC``)."""
        d = self.d
        return d.string_seen or d.model == "axisymmetric" or d.space_dimension == 2

    def soapfilm(self):
        """Surface Evolver's rule: a file is in the SOAPFILM model unless it declares a
        curve problem (:meth:`declared_string`)."""
        return self.d.model == "soapfilm" or not self.declared_string()

    def refuse_soapfilm_features(self):
        """A curve file declared after its first declarations (``STRING`` below a constraint):
        what was read as SOAPFILM while the model was open is refused as the string model
        refuses it (CONVEX, a boundary's X3, ``G`` in a formula, integrands on a wall)."""
        d = self.d
        for c in d.constraints:
            if c.convex_tok is not None:
                raise self.err("CONVEX constraints (gap energy) are not supported by lisfem",
                               c.convex_tok)
            if c.side and c.components:
                raise self.err(f"constraint {c.key}: ENERGY or CONTENT integrands on a "
                               "one-sided constraint are not supported by lisfem (a vertex "
                               "would count only while it touches the wall); declare the "
                               "integrands on a separate two-sided constraint", c.tok)
            nodes = list(c.nodes.values()) + [(n, "constraint integrand") for comps in
                                              c.components.values() for n, _ in comps.values()]
            for node, what in nodes:
                self.compiled(node, d.env, COORDS_3D, what)
        for b in d.boundaries:
            if b.z is not None:
                raise self.err("a BOUNDARY with an x3 formula (a space curve) is not supported "
                               "by lisfem: boundaries are plane curves (x1, x2)", b.tok)
            if d.space_dimension == 3:
                raise self.err("BOUNDARY curves in a SPACE_DIMENSION 3 file are not supported "
                               "by lisfem: write the plane problem in 2D (x1, x2)", b.tok)

    # -- top level ------------------------------------------------------------------------
    def read(self):
        s = self.s
        while True:
            self.skip_nl()
            t = s.peek()
            if t.kind == "eof":
                break
            if t.kind != "ident":
                raise self.expected(_expected_top(), t)
            w = t.lower
            if w in ("vertices", "edges", "faces", "facets", "bodies", "read"):
                break
            s.next()
            self.top(w, t)
        quantities.check_integrands(self)
        if self.soapfilm():
            self.d.model = "soapfilm"
            return soapfilm_sections.read_sections(self)
        self.refuse_soapfilm_features()
        while True:
            self.skip_nl()
            t = s.peek()
            if t.kind == "eof":
                break
            w = t.lower if t.kind == "ident" else ""
            order = ["vertices", "edges", "faces", "bodies", "read"]
            if w == "facets":
                w = "faces"
            if w not in order:
                raise self.expected("a section keyword (VERTICES, EDGES, FACES, BODIES, READ)", t)
            s.next()
            if w == "read":
                self.read_section()
                break
            getattr(self, "section_" + w)(t)
        settle(self.d)
        return self.d

    def top(self, w, t):
        s = self.s
        if w in ("string",):
            if self.d.model == "soapfilm":
                raise self.err("STRING in a file that declared SOAPFILM: expected one model", t)
            self.d.string_seen = True
            return
        if w == "soapfilm" or (w == "surface_dimension" and s.peek().kind == "num"
                               and s.peek().value == 2 and not self.declared_string()):
            if w == "surface_dimension":
                s.next()
            if self.declared_string():
                raise self.err(f"{t.value.upper()} in a file that declared a curve problem "
                               f"(STRING, SURFACE_DIMENSION 1, SPACE_DIMENSION 2 or "
                               f"AXISYMMETRIC): expected one model", t)
            self.d.model = "soapfilm"
            self.d.soapfilm_tok = t
            return
        if w in soapfilm_sections.DUMP_HEADER_WORDS and not self.declared_string():
            return soapfilm_sections.dump_header_word(self, w, t)
        if w == "axisymmetric":
            self.d.model = "axisymmetric"
            self.d.axisym_tok = t
            return
        if w == "element":         # lisfem extension: ELEMENT linear|arc
            nt = s.next()
            if nt.kind != "ident":
                raise self.expected("an element name after ELEMENT (linear or arc)", nt)
            self.d.element_tok = nt
            return
        if w == "quadratic":       # with the circular-arc methods: lisfem's arc element
            self.d.quadratic_tok = t
            return
        if w in ("length_method_name", "area_method_name"):
            nt = s.next()
            if nt.kind != "str":
                raise self.expected(f"a quoted method name after {w.upper()}", nt)
            want = "circular_arc_length" if w == "length_method_name" else "circular_arc_area"
            if nt.value.lower() != want:
                raise self.err(f"{w.upper()} {nt.value!r} is not supported by lisfem (only "
                               f"\"{want}\", the circular-arc element)", nt)
            self.d.arc_methods[w] = nt
            return
        if w in ("surface_dimension", "space_dimension"):
            n, nt = self.integer(f"an integer after {w.upper()}")
            want = 1 if w == "surface_dimension" else 2
            if w == "space_dimension" and n == 3 and self.d.model in ("string", "soapfilm"):
                want = 3           # a planar 3D file runs in its plane (lisfem.evolver.plane)
            if w == "space_dimension" and n == 2 and self.d.model == "soapfilm":
                raise self.err("SPACE_DIMENSION 2 in the SOAPFILM model is not supported by "
                               "lisfem: expected SPACE_DIMENSION 3 (surfaces in space)", nt)
            if w == "surface_dimension" and n == 1:
                if self.d.model == "soapfilm":
                    raise self.err("SURFACE_DIMENSION 1 in a file that declared SOAPFILM: "
                                   "expected one model", nt)
                self.d.string_seen = True
            if n != want and w == "space_dimension" and n not in (2, 3):
                raise self.err(f"SPACE_DIMENSION {n} is not supported: lisfem reads curves in "
                               "the plane (SPACE_DIMENSION 2, or 3 in one coordinate plane) and "
                               "surfaces in space (SPACE_DIMENSION 3)", nt)
            if n != want:
                raise self.err(f"{w.upper()} {n} is not supported: lisfem reads the 2D string "
                               f"model ({w.upper()} {want})", nt)
            if w == "space_dimension":
                self.d.space_dimension, self.d.space_dimension_tok = n, nt
            return
        if w in ("parameter", "optimizing_parameter", "optimising_parameter"):
            nt = s.peek()
            if nt.kind != "ident":
                raise self.expected("a parameter name", nt)
            s.next()
            name = nt.lower
            if s.peek().is_op("="):
                s.next()
                value = self.const("a constant value for the parameter")
            elif s.peek().is_op(":="):
                s.next()
                value = self.const("a constant value for the parameter")
            else:
                value = 0.0
            while s.peek().is_word("pdelta", "pscale", "on_assign_call"):
                kw = s.next()
                if kw.lower == "on_assign_call":
                    s.next()
                else:
                    if s.peek().is_op("="):
                        s.next()
                    self.const()
            self.d.env[name] = self.d.overrides.get(name, value)
            self.d.param_toks[name] = nt
            if not math.isfinite(self.d.env[name]):
                raise self.err(f"parameter {name} = {self.d.env[name]!r}"
                               f"{given(name, self.d.overrides)} is not a finite number", nt)
            return
        if w == "constraint":
            return self.constraint(t)
        if w == "boundary":
            return self.boundary(t)
        if w == "interp_bdry_param":    # lisfem always interpolates (the mean parameter)
            return
        if w == "quantity":
            return quantities.parse_quantity(self, t)
        if w == "method_instance":
            return quantities.parse_method_instance(self, t)
        if w in ("integral_order_1d", "integral_order", "integral_order_2d"):
            n, nt = self.integer(f"an integer after {w.upper()}")
            if n < 1:
                raise self.err(f"{w.upper()} {n}: expected a positive integer", nt)
            if w != "integral_order_2d":
                self.d.integral_order_1d = n
            if w != "integral_order_1d":      # the SOAPFILM facet quantities' cubature degree
                self.d.metadata["integral_order_2d"] = n
            return
        if w == "gravity_constant":
            self.d.gravity = self.const("a value after GRAVITY_CONSTANT")
            self.d.gravity_node = self.last_node
            return
        if w == "define":
            return self.define(t)
        if w == "evolver_version":
            if s.peek().kind == "str":
                s.next()
            return
        if w in _VALUE_DECLS:
            if s.peek().is_op("="):
                s.next()
            self.d.metadata[w] = self.const(f"a value after {w.upper()}")
            return
        if w == "view_matrix":
            while s.peek().kind == "num" or s.peek().kind == "nl" or s.peek().is_op("-"):
                s.next()
            return
        if w in UNSUPPORTED_TOP and UNSUPPORTED_TOP[w]:
            raise self.err(f"{UNSUPPORTED_TOP[w]} is not supported by lisfem", t)
        if w in _IGNORED_FLAGS:
            if w == "symmetric_content":      # the string model ignores it; SOAPFILM uses it
                self.d.symmetric_content_tok = t
            self.d.notes.append(f"{t.line}: {w} ignored")
            return
        raise self.err(f"unknown keyword {t.value!r}: expected {_expected_top()[2:]}", t)

    def boundary(self, t):
        """``BOUNDARY n PARAMETERS 1 X1: f(p1) X2: g(p1)``: a plane parametric curve
        (:mod:`lisfem.model.boundary`). Surfaces (``PARAMETERS 2``), space curves (``X3``), CONVEX
        and boundary ENERGY/CONTENT integrands are refused at their token."""
        s = self.s
        num, nt = self.integer("a boundary number")
        if num in self.d.boundary_ids:
            raise self.err(f"boundary {num} is defined twice: expected a new boundary number",
                           nt)
        if self.d.space_dimension == 3 and self.declared_string():
            raise self.err("BOUNDARY curves in a SPACE_DIMENSION 3 file are not supported by "
                           "lisfem: write the plane problem in 2D (x1, x2)", t)
        kt = s.peek()
        if not kt.is_word("parameters", "parameter"):
            raise self.expected("PARAMETERS 1 after the boundary number", kt)
        s.next()
        k, kt = self.integer("the number of boundary parameters")
        if k != 1:
            raise self.err(f"BOUNDARY with PARAMETERS {k} (a parametric surface) is not "
                           f"supported by lisfem: expected PARAMETERS 1 (a plane curve)", kt)
        self.skip_nl()
        if s.peek().is_word("convex"):
            raise self.err("CONVEX boundaries (gap energy) are not supported by lisfem",
                           s.peek())
        forms = {}
        while True:
            self.skip_nl()
            ft = s.peek()
            if ft.kind == "ident" and ft.lower in ("x1", "x2", "x3"):     # (the lexer drops ':')
                if ft.lower == "x3" and self.declared_string():
                    raise self.err("a BOUNDARY with an x3 formula (a space curve) is not "
                                   "supported by lisfem: boundaries are plane curves (x1, x2)",
                                   ft)
                s.next()
                node = parse_expr_checked(self, "boundary formula")
                forms[ft.lower] = compile_formula(node, self.d.env, self.path, ("p1",),
                                                  what=f"boundary {num} {ft.lower} formula")
                continue
            if ft.is_word("energy", "content"):
                raise self.err(f"{ft.lower.upper()} integrands on a BOUNDARY are not "
                               f"supported by lisfem", ft)
            if ft.is_word("convex"):
                raise self.err("CONVEX boundaries (gap energy) are not supported by lisfem",
                               ft)
            break
        for c in ("x1", "x2"):
            if c not in forms:
                raise self.expected(f"the {c.upper()}: formula of boundary {num}", s.peek())
        self.d.boundary_ids[num] = len(self.d.boundaries)
        self.d.boundaries.append(BoundaryDecl(num, forms["x1"], forms["x2"], t,
                                              z=forms.get("x3")))

    def define(self, t):
        s = self.s
        kind = s.peek()
        k = {"vertex": "vertex", "vertices": "vertex", "edge": "edge", "edges": "edge",
             "facet": "facet", "facets": "facet", "face": "facet", "body": "body",
             "bodies": "body"}.get(kind.lower)
        if k is None:
            raise self.err("DEFINE of a variable or function is not supported: expected "
                           "DEFINE vertex|edge|facet|body ATTRIBUTE name REAL|INTEGER", kind)
        s.next()
        if not s.peek().is_word("attribute"):
            raise self.expected("ATTRIBUTE")
        s.next()
        nt = s.peek()
        if nt.kind != "ident":
            raise self.expected("an attribute name", nt)
        s.next()
        typ = s.peek()
        if not typ.is_word("real", "integer"):
            raise self.expected("REAL or INTEGER", typ)
        s.next()
        size = 1
        while s.peek().is_op("["):
            s.next()
            n, _ = self.integer("an array size")
            s.expect_op("]")
            size *= max(n, 0)
        self.d.attributes[k][nt.lower] = size

    def constraint(self, t):
        s = self.s
        nt = s.peek()
        if nt.kind == "num":
            num, _ = self.integer("a constraint number")
            key = num
        elif nt.kind == "ident" and nt.lower not in ("formula", "function", "equation"):
            s.next()
            key = nt.lower
        else:
            raise self.expected("a constraint number or name", nt)
        if key in self.d.constraint_ids:
            raise self.err(f"constraint {key} is defined twice: expected a new constraint "
                           f"number", nt)
        glob = False
        side, side_tok = 0, None
        convex_tok = None
        self.skip_nl()
        while s.peek().kind == "ident" and s.peek().lower in (
                "global", "nonwall", "convex", "nonnegative", "nonpositive", "content_rank"):
            f = s.next()
            if f.lower == "global":
                glob = True
            elif f.lower in ("convex",):
                if self.declared_string():
                    raise self.err("CONVEX constraints (gap energy) are not supported by "
                                   "lisfem", f)
                convex_tok = f             # SOAPFILM: the gap energy (lisfem.evolver.soapfilm)
            elif f.lower in ("nonnegative", "nonpositive"):
                side, side_tok = (1 if f.lower == "nonnegative" else -1), f
            elif f.lower == "content_rank":
                self.const()
            self.skip_nl()
        ft = s.peek()
        if not ft.is_word("formula", "function", "equation"):
            raise self.expected("FORMULA after the constraint number", ft)
        s.next()
        formula, node = self.formula("constraint formula")
        nodes = {"formula": (node, "constraint formula")}
        energy = content = None
        f_tok: dict = {}
        components: dict = {}     # "energy"/"content" -> {1|2|3: (AST, token)} (SOAPFILM)
        while True:
            self.skip_nl()
            kt = s.peek()
            if kt.is_word("energy", "content"):
                s.next()
                which = kt.lower
                self.skip_nl()
                comp = s.peek()
                prefix = "e" if which == "energy" else "c"
                if not (comp.kind == "ident" and comp.lower in (prefix + "1", prefix + "2",
                                                                 prefix + "3")):
                    raise self.expected(f"{prefix.upper()}1 after {which.upper()}", comp)
                while comp.kind == "ident" and comp.lower in (prefix + "1", prefix + "2",
                                                               prefix + "3"):
                    s.next()
                    f, node = self.formula(f"constraint {which} integrand")
                    components.setdefault(which, {})[int(comp.lower[1])] = (node, comp)
                    if comp.lower == prefix + "1":
                        f_tok[which] = comp
                        nodes[which] = (node, f"constraint {which} integrand")
                        if which == "energy":
                            energy = f
                        else:
                            content = f
                    else:
                        self.d.notes.append(f"{comp.line}: {comp.value} ignored (the string model "
                                          f"uses only the first component)")
                    self.skip_nl()
                    comp = s.peek()
                continue
            break
        if side and (energy is not None or content is not None or components) and \
                self.declared_string():
            raise self.err(f"constraint {key}: ENERGY or CONTENT integrands on a one-sided "
                           f"({side_tok.value.upper()}) constraint are not supported by lisfem "
                           f"(a vertex would count only while it touches the wall); declare "
                           f"the integrands on a separate two-sided constraint", side_tok)
        if side and glob and components:
            # SOAPFILM: a wall's integrands count on the edges listed with it, on it or not
            # (Surface Evolver 2.70, measured); a GLOBAL wall's count on none there, but
            # lisfem puts a GLOBAL wall on every edge (refinement hands it on)
            raise self.err(f"constraint {key}: ENERGY or CONTENT integrands on a GLOBAL "
                           f"one-sided ({side_tok.value.upper()}) constraint are not supported "
                           f"by lisfem (Surface Evolver 2.70 counts them on no edge, measured); "
                           f"declare the wall without GLOBAL on its contact edges, or the "
                           f"integrands on a separate constraint", side_tok)
        self.d.constraint_ids[key] = len(self.d.constraints)
        self.d.constraints.append(ConstraintDecl(key, f"constraint{key}", formula, energy,
                                                 content, glob, side, nt, f_tok, nodes,
                                                 components, convex_tok))

    # -- element sections -----------------------------------------------------------------
    def element_lines(self):
        """Yield the first token of each element line (an integer) until the next section."""
        s = self.s
        while True:
            self.skip_nl()
            t = s.peek()
            if t.kind == "num":
                yield t
                e = s.peek()
                if e.kind not in ("nl", "eof"):
                    raise self.expected("the end of the line", e)
                continue
            if t.kind == "eof" or (t.kind == "ident" and t.lower in _SECTION_WORDS):
                return
            raise self.expected("an element number at the start of the line, or the next "
                                "section (EDGES, FACES, BODIES, READ)", t)

    def element_id(self, table, kind):
        n, t = self.integer(f"a {kind} number")
        if n in table:
            raise self.err(f"duplicate {kind} number {n}: expected a new {kind} number", t)
        if n <= 0:
            raise self.err(f"{kind} number {n}: expected a positive integer", t)
        return n, t

    def coordinate(self, which):
        t = self.s.peek()
        if t.kind in ("nl", "eof") or t.kind == "str" or (
                t.kind == "op" and t.value not in ("-", "+", "(")) or (
                t.kind == "ident" and t.lower in _VERTEX_WORDS):
            raise self.expected(f"the {which} coordinate (a number)", t)
        node = parse_expr(self.s)
        try:
            v = const_eval(node, self.d.env, self.path)
        except FeError as exc:
            if exc.message.startswith("undefined parameter"):
                raise FeError(f"non-numeric {which} coordinate: {exc.message}",
                              exc.path, exc.line, exc.column) from None
            raise
        if not math.isfinite(v):
            raise self.err(f"the {which} coordinate is not finite", t)
        self.last_coordinate = (node, t)       # (both readers' fixed vertices' data)
        return v

    def attr_values(self, kind, name):
        vals = []
        for _ in range(self.d.attributes[kind][name]):
            vals.append(self.const(f"a value of the {name} attribute"))
        return vals

    def constraint_list(self, signed=False):
        out = []
        s = self.s
        first = True
        while True:
            t = s.peek()
            if t.kind == "num" or (signed and t.is_op("-") and s.peek(1).kind == "num"):
                n, nt = self.integer("a constraint number", signed=True)
                key = abs(n)
            elif t.kind == "ident" and t.lower in self.d.constraint_ids:
                s.next()
                key, nt = t.lower, t
            else:
                if first:
                    raise self.expected("a constraint number", t)
                return out
            if key not in self.d.constraint_ids:
                known = ", ".join(sorted(map(str, self.d.constraint_ids))) or \
                    "none (declare CONSTRAINT n in the top section)"
                raise self.err(f"constraint {key} is not defined: expected one of {known}", nt)
            out.append(self.d.constraint_ids[key])
            first = False

    def attribute_words(self, expected):
        """The attribute words to the end of an element's line, each as ``(token, lower-case
        word)`` once read; anything but a word is an error naming what was ``expected``."""
        s = self.s
        while True:
            k = s.peek()
            if k.kind in ("nl", "eof"):
                return
            if k.kind != "ident":
                raise self.expected(expected, k)
            s.next()
            yield k, k.lower

    def name_word(self, what):
        """The word after a naming attribute (``NAME``, ``LANDMARK``, ``INTERFACE``): its token."""
        nt = self.s.peek()
        if nt.kind != "ident":
            raise self.expected(what, nt)
        self.s.next()
        return nt

    def signed_refs(self, table, kind, section, owner):
        """The signed element numbers after an element's own (a face's edges, a body's faces):
        ``[(index, +1 or -1, token)]``, ``-`` for the opposite orientation; a number not in
        ``table`` is an error naming ``owner`` (``"face 3"``) and the ``section`` it belongs to."""
        s, out = self.s, []
        while s.peek().kind == "num" or (s.peek().is_op("-", "+") and s.peek(1).kind == "num"):
            n, nt = self.integer(f"a {kind} number", signed=True)
            if abs(n) not in table:
                raise self.err(f"{owner}: {kind} {abs(n)} is not defined: expected a {kind} "
                               f"number from the {section} section", nt)
            out.append((table[abs(n)], 1 if n > 0 else -1, nt))
        return out

    def check_edge_chain(self, fid, refs, closed):
        """Each oriented edge of face ``fid`` starts where the one before it ends (and, if
        ``closed``, the first where the last ends: a SOAPFILM face is a closed loop)."""
        d = self.d
        pairs = list(zip(refs, refs[1:] + (refs[:1] if closed else [])))
        for n, ((i, si, ti), (j, sj, tj)) in enumerate(pairs):
            head = d.edges[i].head if si > 0 else d.edges[i].tail
            tail = d.edges[j].tail if sj > 0 else d.edges[j].head
            if head == tail:
                continue
            last = closed and n == len(pairs) - 1
            where = ("the loop does not close: its last edge" if last
                     else "edges do not chain: edge")
            expect = "a closed loop, each edge" if closed else "an edge"
            raise self.err(f"face {fid}: {where} {si * d.edges[i].id} ends at vertex "
                           f"{d.vertices[head].id} but edge {sj * d.edges[j].id} starts at "
                           f"vertex {d.vertices[tail].id}; expected {expect} starting where "
                           f"the previous one ends", ti if last else tj)

    def section_vertices(self, t0):
        s = self.s
        for t in self.element_lines():
            vid, vt = self.element_id(self.d.vertex_ids, "vertex")
            xt = s.peek()
            x = self.coordinate("x" if self.d.model == "string" else "r (x)")
            coords = [("the parameter" if s.peek().is_word("boundary") else
                       "the x coordinate", self.last_coordinate)]
            if s.peek().is_word("boundary"):          # k p1 BOUNDARY b: a curve parameter
                v = VertexDecl(vid, [0.0, 0.0], vt)
                bt = s.next()
                v.boundary, v.boundary_tok = self.boundary_ref(), bt
                v.parameter = x
            else:
                y = self.coordinate("y" if self.d.model == "string" else "z (y)")
                coords.append(("the y coordinate", self.last_coordinate))
                v = VertexDecl(vid, [x, y], vt)
                self.third_coordinate(v, x, y)
            for a, w in self.attribute_words("a vertex attribute (FIXED, CONSTRAINT n, ...) "
                                             "— vertices have 2 coordinates in "
                                             "SPACE_DIMENSION 2"):
                if w == "fixed":
                    v.fixed = True
                elif w in ("constraint", "constraints"):
                    v.cons += self.constraint_list()
                elif w == "bare":
                    pass
                elif w == "landmark":
                    v.landmark = self.name_word("a landmark name").value
                elif w in ("original", "color"):
                    self.const()
                elif w in self.d.attributes["vertex"]:
                    v.attrs[w] = self.attr_values("vertex", w)
                elif w in self.d.quantities or w in self.d.instances:
                    v.quantities.append(self.attachment(w, a))
                elif w == "boundary":
                    raise self.err("BOUNDARY must follow the vertex's parameter value "
                                   "(k p1 BOUNDARY b)", a)
                else:
                    raise self.err(f"unknown vertex attribute {a.value!r}: expected FIXED, "
                                   f"CONSTRAINT n or an attribute declared with DEFINE", a)
            if v.fixed:    # a fixed vertex's place is data (a free one's is a start): no law
                for what, (node, tok) in coords:
                    self.d.const_nodes.append((f"{what} of fixed vertex {vid}", node, tok))
            if self.d.model == "axisymmetric" and v.xy[0] < 0:
                raise self.err(f"axisymmetric vertex {vid} has a negative radius "
                               f"{v.xy[0]:g}: expected r >= 0", xt)
            self.d.vertex_ids[vid] = len(self.d.vertices)
            self.d.vertices.append(v)

    def third_coordinate(self, v, x, y):
        """A vertex's z in a 3D string file (declared ``SPACE_DIMENSION 3``, or Surface
        Evolver's default when undeclared): recorded in ``d.xyz``; the plane is chosen once
        all vertices are read (:mod:`lisfem.evolver.plane`). Every vertex has as many coordinates
        as the first."""
        d, a = self.d, self.s.peek()
        has_z = a.kind not in ("nl", "eof", "ident")
        if d.model != "string" or d.space_dimension == 2:
            return
        if has_z and d.vertices and not d.xyz:
            raise self.err(f"vertex {v.id} has 3 coordinates but vertex {d.vertices[0].id} has "
                           f"2: expected the same number for every vertex", a)
        if not has_z:
            if d.space_dimension == 3 or d.xyz:
                raise self.err(f"vertex {v.id} has 2 coordinates: expected 3 (x y z) in a "
                               f"SPACE_DIMENSION 3 file", a)
            return
        d.xyz.append((x, y, self.coordinate("z")))

    def boundary_ref(self):
        """The index of the boundary whose number follows ``BOUNDARY``."""
        n, t = self.integer("a boundary number")
        if n not in self.d.boundary_ids:
            known = ", ".join(map(str, sorted(self.d.boundary_ids))) or \
                "none (declare BOUNDARY n PARAMETERS 1 in the top section)"
            raise self.err(f"boundary {n} is not defined: expected one of {known}", t)
        return self.d.boundary_ids[n]

    def attachment(self, name, tok):
        """An element naming a quantity or method instance: ``(name, sign, tok)``, sign -1 for
        ``name-`` (the opposite orientation)."""
        nxt = self.s.peek()
        if nxt.is_op("-") and not nxt.ws_before:
            self.s.next()
            return name, -1, tok
        return name, 1, tok

    def vertex_ref(self):
        n, t = self.integer("a vertex number")
        if n not in self.d.vertex_ids:
            raise self.err(f"vertex {n} is not defined: expected a vertex number from the "
                           f"VERTICES section", t)
        return self.d.vertex_ids[n], t

    def section_edges(self, t0):
        for t in self.element_lines():
            eid, et = self.element_id(self.d.edge_ids, "edge")
            a, at = self.vertex_ref()
            b, bt = self.vertex_ref()
            if a == b:
                raise self.err(f"edge {eid} joins vertex to itself: expected two different "
                               f"vertices", bt)
            e = EdgeDecl(eid, a, b, et)
            for k, w in self.attribute_words("an edge attribute (TENSION, FIXED, "
                                             "CONSTRAINT n, ...)"):
                if w in ("tension", "density"):
                    e.tension = self.const("a tension value")
                    e.tension_node = self.last_node
                elif w == "fixed":
                    e.fixed = True
                elif w in ("constraint", "constraints"):
                    e.cons += self.constraint_list(signed=True)
                elif w in ("color", "original"):
                    self.const()
                elif w == "no_refine":
                    e.no_refine = True
                elif w == "boundary":
                    e.boundary, e.boundary_tok = self.boundary_ref(), k
                elif w in ("bare", "nodisplay"):
                    pass
                elif w == "interface":
                    e.interface = self.name_word("an interface name").value
                elif w in self.d.attributes["edge"]:
                    e.attrs[w] = self.attr_values("edge", w)
                elif w in self.d.quantities or w in self.d.instances:
                    e.quantities.append(self.attachment(w, k))
                else:
                    raise self.err(f"unknown edge attribute {k.value!r}: expected TENSION, "
                                   f"FIXED, CONSTRAINT n, COLOR n, NO_REFINE or BARE", k)
            self.d.edge_ids[eid] = len(self.d.edges)
            self.d.edges.append(e)

    def section_faces(self, t0):
        s = self.s
        for t in self.element_lines():
            fid, ft = self.element_id(self.d.face_ids, "face")
            lst = self.signed_refs(self.d.edge_ids, "edge", "EDGES", f"face {fid}")
            if not lst:
                raise self.expected("the face's oriented edge numbers", s.peek())
            self.check_edge_chain(fid, lst, closed=False)
            for k, w in self.attribute_words("a face attribute"):
                if w in ("tension", "density", "color", "frontcolor", "backcolor", "phase",
                         "original", "opacity"):
                    self.const()
                    if w == "phase":
                        self.d.notes.append(f"{k.line}: face PHASE ignored")
                elif w in ("fixed", "nodisplay", "no_refine"):
                    pass
                elif w in ("constraint", "constraints"):
                    self.constraint_list()
                elif w in self.d.attributes["facet"]:
                    self.attr_values("facet", w)
                else:
                    raise self.err(f"unknown face attribute {k.value!r}", k)
            self.d.face_ids[fid] = len(self.d.faces)
            self.d.faces.append(FaceDecl(fid, [(i, sg) for i, sg, _ in lst], ft))

    def section_bodies(self, t0):
        s = self.s
        for t in self.element_lines():
            bid, bt = self.element_id(self.d.body_ids, "body")
            faces = [(i, sg) for i, sg, _ in
                     self.signed_refs(self.d.face_ids, "face", "FACES", f"body {bid}")]
            if not faces:
                raise self.expected(f"the face numbers of body {bid} (a body needs a face)",
                                    s.peek())
            b = BodyDecl(bid, faces, bt)
            for k, w in self.attribute_words("a body attribute (VOLUME, DENSITY, ...)"):
                if w == "volume":
                    b.volume = self.const("a volume value")
                    b.nodes["target"] = self.last_node
                elif w == "density":
                    b.density = self.const("a density value")
                    b.nodes["density"] = self.last_node
                elif w == "volconst":
                    b.volconst = self.const("a VOLCONST value")
                elif w in ("lagrange_multiplier",):
                    b.lagrange_multiplier = self.const()
                elif w in ("actual_volume", "phase"):
                    self.const()
                    self.d.notes.append(f"{k.line}: body {w.upper()} ignored")
                elif w == "pressure":
                    b.pressure = self.const("a pressure value")
                    b.nodes["pressure"] = self.last_node
                    b.pressure_tok = k
                elif w == "name":
                    nt = self.name_word("a body name")
                    if any(o.name == nt.value for o in self.d.bodies):
                        raise self.err(f"duplicate body name {nt.value!r}: expected a new "
                                       f"name", nt)
                    b.name = nt.value
                elif w in self.d.attributes["body"]:
                    self.attr_values("body", w)
                else:
                    raise self.err(f"unknown body attribute {k.value!r}: expected VOLUME, "
                                   f"DENSITY or VOLCONST", k)
            if b.volume is None and b.pressure is None:
                raise self.err(f"body {bid} has neither VOLUME nor PRESSURE: lisfem needs a "
                               f"prescribed volume or pressure (free bodies are not supported)",
                               bt)
            if b.volume is not None and b.pressure is not None:
                raise self.err(f"body {bid} has both VOLUME and PRESSURE: expected one of them "
                               f"(a prescribed pressure replaces the volume constraint)",
                               b.pressure_tok)
            self.d.body_ids[bid] = len(self.d.bodies)
            self.d.bodies.append(b)

    def read_section(self):
        rest = self.toks[self.s.i:]
        self.d.read_cmds = C.parse_commands(rest, self.path)


def _overrides(parameters, path) -> dict:
    out = {}
    for k, v in (parameters or {}).items():
        try:
            out[str(k).lower()] = validation.number(f"parameter {k}", v)
        except TypeError as exc:
            raise FeError(str(exc), path, 0, 0) from None
        except ValueError:
            out[str(k).lower()] = float(v)     # nan/inf: reported at the declaration
    return out


def parse_expr_checked(reader, what):
    """An expression after ``X1:``: refuses an empty one."""
    t = reader.s.peek()
    if t.kind in ("nl", "eof") or (t.kind == "op" and t.value not in ("-", "+", "(", "!")):
        raise reader.expected(f"a {what}", t)
    return parse_expr(reader.s)


def given(name, overrides) -> str:
    return " (given by --set)" if name in overrides else ""


_SECTION_WORDS = frozenset({"vertices", "edges", "faces", "facets", "bodies", "read"})
_VERTEX_WORDS = frozenset({"fixed", "constraint", "constraints", "bare", "landmark", "boundary"})
