"""Read Surface Evolver STRING-model datafiles (``.fe``) into a :class:`lisfem.scene.Scene`.

Supported subset (2D string model)
----------------------------------
Top section: ``STRING`` / ``SURFACE_DIMENSION 1``, ``SPACE_DIMENSION 2``, ``PARAMETER name =
constexpr`` (and ``OPTIMIZING_PARAMETER``; values overridable with ``load_fe(...,
parameters=)``), ``CONSTRAINT n [GLOBAL] [NONWALL] [NONNEGATIVE|NONPOSITIVE] FORMULA expr [ENERGY e1: expr]
[CONTENT c1: expr]`` (a one-sided constraint is a wall, ``LevelSet(side=+1/-1)``), ``GRAVITY_CONSTANT`` (default 1, as in SE), ``DEFINE vertex|edge|facet|body ATTRIBUTE
name REAL|INTEGER [[n]]`` (vertex and edge values are read into the scene's
``vertex_attributes`` / ``edge_attributes``),
``SCALE_LIMIT``, ``CONSTRAINT_TOLERANCE``, ``TARGET_TOLERANCE`` (recorded), ``LINEAR``,
``KEEP_ORIGINALS``, ``EVOLVER_VERSION "..."``, ``#define``, ``#include``; ``QUADRATIC`` with
``LENGTH_METHOD_NAME "circular_arc_length"`` (and ``AREA_METHOD_NAME "circular_arc_area"``): the
circular-arc element (``Scene.element = "arc"``, straight arcs at load).

Elements: ``VERTICES`` (``FIXED``, ``CONSTRAINT(S) n ...``, ``BARE``), ``EDGES``
(``TENSION``/``DENSITY``, ``FIXED``, ``CONSTRAINT(S)``, ``COLOR``, ``NO_REFINE``, ``BARE``),
``FACES``/``FACETS`` (signed edge lists; consecutive edges must chain head to tail, the loop need
not close where a constraint bounds it), ``BODIES`` (``VOLUME``, ``DENSITY``, ``VOLCONST``,
``LAGRANGE_MULTIPLIER``), then ``READ`` (commands, see :mod:`lisfem.fe.commands`).

lisfem extensions (not Surface Evolver keywords)
------------------------------------------------
``ELEMENT linear|arc`` (top section)
    The element the default solve (``lisfem run``) uses for every curve: straight edges or
    circular arcs (in the axisymmetric model arc generating curves); ``--element`` overrides it.
    Without it an accuracy target chooses the cheapest element (:mod:`lisfem.element_choice`).
    The scene as loaded keeps straight edges (or SE's circular-arc model, ``QUADRATIC``).
``AXISYMMETRIC`` (top section)
    The string is the generating curve of a surface of revolution: coordinates are ``(r, z)``
    (``x`` = radius, ``y`` = height), the axis is ``r = 0``, edge tensions are energies per unit
    *area* of the swept surface, body volumes are volumes of revolution, and constraint
    ``ENERGY``/``CONTENT`` integrands are the full (already revolved) vertex values, e.g. a wetted
    disc ``e1: -cos(theta)*pi*x^2``. A vertex with a negative radius is an error.
``INTERFACE name`` (edge attribute)
    Names the interface an edge belongs to (``Scene.interface_names``/``edge_interface``).
``LANDMARK name`` (vertex attribute)
    Names a vertex (``Scene.landmarks``), e.g. ``landmark triple``.
``NAME name`` (body attribute)
    Names a body (default ``body1``, ``body2``, ... by SE number), e.g. ``name droplet``;
    ``FeModel.body_ids`` maps SE numbers to these names.
LIS angle parameters (a naming convention)
    PARAMETERs named ``theta_o``, ``theta_w``, ``theta_g``, ``theta_ow_cb``, ``theta_og_cb``
    are taken as the LIS droplet's Neumann and Cassie-Baxter angles in **degrees** and copied
    into ``scene.metadata`` in **radians** (the Python API's unit), so
    :func:`lisfem.lis.measure_lis` can evaluate the paper's predictions (Eq. 13); the names
    are :data:`lisfem.lis.names.ANGLE_NAMES`.

Conventions, determined by running Surface Evolver 2.70 on small files (tests/fe_files)
-------------------------------------------------------------------------------------
* Vertices on constraints are projected onto them when the file is loaded (Newton steps along
  the constraint gradients, as SE does; fixed vertices too).
* Constraint ``ENERGY e1`` (string model): ``e1(x, y)`` is added once for *every* vertex on the
  constraint, with weight +1, whatever the orientation of its edges, whether it is fixed, and even
  if it is on no edge. -> a :class:`PointTerm` with ``body=None`` and unit weights.
* Constraint ``CONTENT c1``: for every edge of a body's facet, oriented as the body uses it
  (edge sign x facet sign x body sign), ``+c1`` at its head and ``-c1`` at its tail, for the end
  vertices on the constraint (fixed or not). Interior vertices of a chain cancel; only the free
  ends of a facet's chain count. -> a content :class:`PointTerm` per body and constraint.
* Body volume = signed area ``-integral y dx`` of its oriented edges plus the content terms.
* Gravity: ``GRAVITY_CONSTANT`` default 1; a body's ``DENSITY`` gives energy
  ``G * density * integral y dA`` (SE's string-model gravity).

Not supported (an FeError naming the keyword): SOAPFILM / surface dimension 2, space dimension
3, QUADRATIC, TORUS/PERIODIC, SYMMETRY_GROUP, METRIC, BOUNDARY (parametric), CONVEX
constraints, ENERGY/CONTENT on a one-sided constraint, QUANTITY / METHOD_INSTANCE (named quantities;
use the AXISYMMETRIC extension for surfaces of revolution), bodies with neither ``VOLUME`` nor
``PRESSURE`` (or both), top-level ``PRESSURE`` (ideal gas), PHASEFILE / PHASE tensions.
A body ``PRESSURE p`` is a prescribed-pressure body (``Body.pressure``: energy ``-p V``, no
volume constraint), as in Surface Evolver.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .. import validation
from ..lis.names import ANGLE_NAMES as LIS_ANGLE_PARAMETERS, NEUMANN_ANGLES
from ..scene import Body, LevelSet, PointTerm, Scene
from . import commands as C
from .errors import FeError
from .expr import Stream, compile_formula, const_eval, parse_expr
from .lexer import tokenize


@dataclass(frozen=True, eq=False)
class FeModel:
    """A loaded datafile: the scene plus everything SE's command language can refer to.

    scene          the :class:`Scene` (vertices already projected onto their constraints)
    parameters     PARAMETER values (lower-case names; overrides applied)
    commands       user command definitions from the READ section: name -> :class:`Block`
    read_commands  the READ section's other top-level commands, in order (to run on load)
    source         file path or "<string>"
    body_ids       SE body number -> body name ("body1", ...)
    vertex_ids     SE vertex number -> vertex index;  edge_ids, face_ids likewise
    constraint_ids SE constraint number (or lower-case name) -> index into scene.constraints
    notes          things accepted but without effect in lisfem (for verbose output)
    """

    scene: Scene
    parameters: dict
    commands: dict
    read_commands: tuple
    source: str
    body_ids: dict
    vertex_ids: dict
    edge_ids: dict
    face_ids: dict = field(default_factory=dict)
    constraint_ids: dict = field(default_factory=dict)
    notes: tuple = ()
    element: str | None = None     # the ELEMENT line (lisfem extension), None without one


_UNSUPPORTED_TOP = {
    "soapfilm": "the SOAPFILM model (lisfem reads STRING-model files)",
    "quadratic": "QUADRATIC (curved) edges without length_method_name "
                 "\"circular_arc_length\" (lisfem's arc element is SE's circular-arc model)",
    "lagrange": "the Lagrange model", "lagrange_order": "the Lagrange model",
    "simplex_representation": "the simplex model",
    "torus": "the TORUS model", "torus_filled": "the TORUS model",
    "periodic": "PERIODIC boundary conditions", "symmetry_group": "SYMMETRY_GROUP",
    "metric": "a background METRIC", "conformal_metric": "a CONFORMAL_METRIC",
    "klein_metric": "the Klein metric",
    "boundary": "parametric BOUNDARY curves (use a level-set CONSTRAINT)",
    "quantity": "named QUANTITY declarations (use the lisfem AXISYMMETRIC keyword for "
                "surfaces of revolution)",
    "method_instance": "METHOD_INSTANCE declarations",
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


class _Reader:
    def __init__(self, text: str, path: str, parameters: Mapping | None):
        self.path = path
        self.toks = tokenize(text, path, "data")
        self.s = Stream(self.toks, path)
        self.overrides = _overrides(parameters, path)
        self.param_toks: dict = {}        # name -> the token of its PARAMETER declaration
        self.env: dict = {}
        self.model = "string"
        self.axisym_tok = None
        self.quadratic_tok = None      # QUADRATIC
        self.element_tok = None        # ELEMENT name (lisfem extension)
        self.arc_methods: dict = {}    # length/area_method_name "circular_arc_*" tokens
        self.string_seen = False
        self.space_dimension_declared = False
        self.gravity = 1.0
        self.constraints: list = []       # dicts: name, formula, energy, content, global
        self.constraint_ids: dict = {}
        self.attributes = {"vertex": {}, "edge": {}, "facet": {}, "body": {}}
        self.vertices: list = []          # dicts: id, xy, fixed, cons, tok, attrs, landmark
        self.vertex_ids: dict = {}
        self.edges: list = []             # dicts: id, tail, head, tension, fixed, cons, interface
        self.edge_ids: dict = {}
        self.faces: list = []             # dicts: id, edges [(index, sign)], tok
        self.face_ids: dict = {}
        self.bodies: list = []
        self.body_ids: dict = {}
        self.metadata: dict = {}
        self.notes: list = []
        self.read_cmds: list = []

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
        return const_eval(node, self.env, self.path)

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
        return compile_formula(node, self.env, self.path, what=what), node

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
        self.check_overrides()
        self.check_parameters()

    def check_parameters(self):
        """The parameters whose meaning lisfem knows: ``resolution`` (a whole number of edges
        within the memory bound) and the LIS angles (degrees: each in (0, 180), the Neumann
        angles summing to 360). Shared with the Python builders (:mod:`lisfem.validation`)."""
        env, toks = self.env, self.param_toks

        def fail(name, exc):
            raise FeError(f"parameter {name}{_given(name, self.overrides)}: {exc}",
                          toks[name].path or self.path, toks[name].line,
                          toks[name].col) from None

        if "resolution" in env and env["resolution"] != 0:   # 0 or absent: the file's own mesh
            try:
                validation.resolution(env["resolution"], interfaces=max(1, len(
                    {e["interface"] for e in self.edges})))
            except (TypeError, ValueError) as exc:
                fail("resolution", exc)
        elif "resolution" in env and "resolution" in self.overrides:
            fail("resolution", "must be a whole number of edges per interface >= 2, got 0")
        for k in LIS_ANGLE_PARAMETERS:
            if k in env:
                try:
                    validation.open_angle(k, env[k], degrees=True)
                except ValueError as exc:
                    fail(k, exc)
        neu = NEUMANN_ANGLES
        if all(k in env for k in neu):
            try:
                validation.neumann(*(env[k] for k in neu), degrees=True)
            except ValueError as exc:
                name = next((k for k in neu if k in self.overrides), "theta_o")
                fail(name, exc)

    def check_overrides(self):
        unknown = sorted(set(self.overrides) - set(self.env))
        if unknown:
            raise FeError(f"parameter {unknown[0]!r} was given a value but the file declares "
                          f"no such PARAMETER (declared: {sorted(self.env) or 'none'})",
                          self.path, 1, 1)

    def top(self, w, t):
        s = self.s
        if w in ("string",):
            self.string_seen = True
            return
        if w == "axisymmetric":
            self.model = "axisymmetric"
            self.axisym_tok = t
            return
        if w == "element":         # lisfem extension: ELEMENT linear|arc
            nt = s.next()
            if nt.kind != "ident":
                raise self.expected("an element name after ELEMENT (linear or arc)", nt)
            self.element_tok = nt
            return
        if w == "quadratic":       # with the circular-arc methods: lisfem's arc element
            self.quadratic_tok = t
            return
        if w in ("length_method_name", "area_method_name"):
            nt = s.next()
            if nt.kind != "str":
                raise self.expected(f"a quoted method name after {w.upper()}", nt)
            want = "circular_arc_length" if w == "length_method_name" else "circular_arc_area"
            if nt.value.lower() != want:
                raise self.err(f"{w.upper()} {nt.value!r} is not supported by lisfem (only "
                               f"\"{want}\", the circular-arc element)", nt)
            self.arc_methods[w] = nt
            return
        if w in ("surface_dimension", "space_dimension"):
            n, nt = self.integer(f"an integer after {w.upper()}")
            want = 1 if w == "surface_dimension" else 2
            if n != want:
                raise self.err(f"{w.upper()} {n} is not supported: lisfem reads the 2D string "
                               f"model ({w.upper()} {want})", nt)
            if w == "space_dimension":
                self.space_dimension_declared = True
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
            self.env[name] = self.overrides.get(name, value)
            self.param_toks[name] = nt
            if not math.isfinite(self.env[name]):
                raise self.err(f"parameter {name} = {self.env[name]!r}"
                               f"{_given(name, self.overrides)} is not a finite number", nt)
            return
        if w == "constraint":
            return self.constraint(t)
        if w == "gravity_constant":
            self.gravity = self.const("a value after GRAVITY_CONSTANT")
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
            self.metadata[w] = self.const(f"a value after {w.upper()}")
            return
        if w == "view_matrix":
            while s.peek().kind == "num" or s.peek().kind == "nl" or s.peek().is_op("-"):
                s.next()
            return
        if w in _UNSUPPORTED_TOP and _UNSUPPORTED_TOP[w]:
            raise self.err(f"{_UNSUPPORTED_TOP[w]} is not supported by lisfem", t)
        if w in _IGNORED_FLAGS:
            self.notes.append(f"{t.line}: {w} ignored")
            return
        raise self.err(f"unknown keyword {t.value!r}: expected {_expected_top()[2:]}", t)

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
        self.attributes[k][nt.lower] = size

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
        if key in self.constraint_ids:
            raise self.err(f"constraint {key} is defined twice: expected a new constraint "
                           f"number", nt)
        glob = False
        side, side_tok = 0, None
        self.skip_nl()
        while s.peek().kind == "ident" and s.peek().lower in (
                "global", "nonwall", "convex", "nonnegative", "nonpositive", "content_rank"):
            f = s.next()
            if f.lower == "global":
                glob = True
            elif f.lower in ("convex",):
                raise self.err("CONVEX constraints (gap energy) are not supported by lisfem", f)
            elif f.lower in ("nonnegative", "nonpositive"):
                side, side_tok = (1 if f.lower == "nonnegative" else -1), f
            elif f.lower == "content_rank":
                self.const()
            self.skip_nl()
        ft = s.peek()
        if not ft.is_word("formula", "function", "equation"):
            raise self.expected("FORMULA after the constraint number", ft)
        s.next()
        formula, _ = self.formula("constraint formula")
        energy = content = None
        f_tok: dict = {}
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
                    f, _ = self.formula(f"constraint {which} integrand")
                    if comp.lower == prefix + "1":
                        f_tok[which] = comp
                        if which == "energy":
                            energy = f
                        else:
                            content = f
                    else:
                        self.notes.append(f"{comp.line}: {comp.value} ignored (the string model "
                                          f"uses only the first component)")
                    self.skip_nl()
                    comp = s.peek()
                continue
            break
        if side and (energy is not None or content is not None):
            raise self.err(f"constraint {key}: ENERGY or CONTENT integrands on a one-sided "
                           f"({side_tok.value.upper()}) constraint are not supported by lisfem "
                           f"(a vertex would count only while it touches the wall); declare "
                           f"the integrands on a separate two-sided constraint", side_tok)
        self.constraint_ids[key] = len(self.constraints)
        self.constraints.append(dict(name=f"constraint{key}", formula=formula, energy=energy,
                                     content=content, glob=glob, tok=nt, f_tok=f_tok,
                                     side=side))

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
            v = const_eval(node, self.env, self.path)
        except FeError as exc:
            if exc.message.startswith("undefined parameter"):
                raise FeError(f"non-numeric {which} coordinate: {exc.message}",
                              exc.path, exc.line, exc.column) from None
            raise
        if not math.isfinite(v):
            raise self.err(f"the {which} coordinate is not finite", t)
        return v

    def attr_values(self, kind, name):
        vals = []
        for _ in range(self.attributes[kind][name]):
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
            elif t.kind == "ident" and t.lower in self.constraint_ids:
                s.next()
                key, nt = t.lower, t
            else:
                if first:
                    raise self.expected("a constraint number", t)
                return out
            if key not in self.constraint_ids:
                known = ", ".join(sorted(map(str, self.constraint_ids))) or \
                    "none (declare CONSTRAINT n in the top section)"
                raise self.err(f"constraint {key} is not defined: expected one of {known}", nt)
            out.append(self.constraint_ids[key])
            first = False

    def section_vertices(self, t0):
        s = self.s
        for t in self.element_lines():
            vid, vt = self.element_id(self.vertex_ids, "vertex")
            xt = s.peek()
            x = self.coordinate("x" if self.model == "string" else "r (x)")
            y = self.coordinate("y" if self.model == "string" else "z (y)")
            v = dict(id=vid, xy=[x, y], fixed=False, cons=[], tok=vt, attrs={})
            while True:
                a = s.peek()
                if a.kind in ("nl", "eof"):
                    break
                if a.kind != "ident":
                    if not self.space_dimension_declared and self.model == "string":
                        raise self.err("a third vertex coordinate: Surface Evolver's default is "
                                       "SPACE_DIMENSION 3, and lisfem reads plane string files "
                                       "only (declare SPACE_DIMENSION 2)", a)
                    raise self.expected("a vertex attribute (FIXED, CONSTRAINT n, ...) — "
                                        "vertices have 2 coordinates in SPACE_DIMENSION 2", a)
                w = a.lower
                s.next()
                if w == "fixed":
                    v["fixed"] = True
                elif w in ("constraint", "constraints"):
                    v["cons"] += self.constraint_list()
                elif w == "bare":
                    pass
                elif w == "landmark":
                    nt = s.peek()
                    if nt.kind != "ident":
                        raise self.expected("a landmark name", nt)
                    s.next()
                    v["landmark"] = nt.value
                elif w in ("original", "color"):
                    self.const()
                elif w in self.attributes["vertex"]:
                    v["attrs"][w] = self.attr_values("vertex", w)
                elif w == "boundary":
                    raise self.err("parametric BOUNDARY vertices are not supported by lisfem", a)
                else:
                    raise self.err(f"unknown vertex attribute {a.value!r}: expected FIXED, "
                                   f"CONSTRAINT n or an attribute declared with DEFINE", a)
            if self.model == "axisymmetric" and v["xy"][0] < 0:
                raise self.err(f"axisymmetric vertex {vid} has a negative radius "
                               f"{v['xy'][0]:g}: expected r >= 0", xt)
            self.vertex_ids[vid] = len(self.vertices)
            self.vertices.append(v)

    def vertex_ref(self):
        n, t = self.integer("a vertex number")
        if n not in self.vertex_ids:
            raise self.err(f"vertex {n} is not defined: expected a vertex number from the "
                           f"VERTICES section", t)
        return self.vertex_ids[n], t

    def section_edges(self, t0):
        s = self.s
        for t in self.element_lines():
            eid, et = self.element_id(self.edge_ids, "edge")
            a, at = self.vertex_ref()
            b, bt = self.vertex_ref()
            if a == b:
                raise self.err(f"edge {eid} joins vertex to itself: expected two different "
                               f"vertices", bt)
            e = dict(id=eid, tail=a, head=b, tension=1.0, fixed=False, cons=[], tok=et,
                     interface=None, attrs={})
            while True:
                k = s.peek()
                if k.kind in ("nl", "eof"):
                    break
                if k.kind != "ident":
                    raise self.expected("an edge attribute (TENSION, FIXED, CONSTRAINT n, ...)",
                                        k)
                w = k.lower
                s.next()
                if w in ("tension", "density"):
                    e["tension"] = self.const("a tension value")
                elif w == "fixed":
                    e["fixed"] = True
                elif w in ("constraint", "constraints"):
                    e["cons"] += self.constraint_list(signed=True)
                elif w in ("color", "original"):
                    self.const()
                elif w in ("no_refine", "bare", "nodisplay"):
                    e[w] = True
                elif w == "interface":
                    nt = s.peek()
                    if nt.kind != "ident":
                        raise self.expected("an interface name", nt)
                    s.next()
                    e["interface"] = nt.value
                elif w in self.attributes["edge"]:
                    e["attrs"][w] = self.attr_values("edge", w)
                else:
                    raise self.err(f"unknown edge attribute {k.value!r}: expected TENSION, "
                                   f"FIXED, CONSTRAINT n, COLOR n, NO_REFINE or BARE", k)
            self.edge_ids[eid] = len(self.edges)
            self.edges.append(e)

    def section_faces(self, t0):
        s = self.s
        for t in self.element_lines():
            fid, ft = self.element_id(self.face_ids, "face")
            lst = []
            while s.peek().kind == "num" or (s.peek().is_op("-", "+") and
                                             s.peek(1).kind == "num"):
                n, nt = self.integer("an edge number", signed=True)
                if abs(n) not in self.edge_ids:
                    raise self.err(f"edge {abs(n)} is not defined: expected an edge number "
                                   f"from the EDGES section", nt)
                lst.append((self.edge_ids[abs(n)], 1 if n > 0 else -1, nt))
            if not lst:
                raise self.expected("the face's oriented edge numbers", s.peek())
            for (i, si, _), (j, sj, tj) in zip(lst, lst[1:]):
                head = self.edges[i]["head" if si > 0 else "tail"]
                tail = self.edges[j]["tail" if sj > 0 else "head"]
                if head != tail:
                    ei, ej = self.edges[i]["id"], self.edges[j]["id"]
                    raise self.err(f"face {fid}: edges do not chain: edge {si * ei} ends at "
                                   f"vertex {self.vertices[head]['id']} but edge {sj * ej} "
                                   f"starts at vertex {self.vertices[tail]['id']}; expected "
                                   f"an edge starting where the previous one ends", tj)
            while True:
                k = s.peek()
                if k.kind in ("nl", "eof"):
                    break
                if k.kind != "ident":
                    raise self.expected("a face attribute", k)
                w = k.lower
                s.next()
                if w in ("tension", "density", "color", "frontcolor", "backcolor", "phase",
                         "original", "opacity"):
                    self.const()
                    if w == "phase":
                        self.notes.append(f"{k.line}: face PHASE ignored")
                elif w in ("fixed", "nodisplay", "no_refine"):
                    pass
                elif w in ("constraint", "constraints"):
                    self.constraint_list()
                elif w in self.attributes["facet"]:
                    self.attr_values("facet", w)
                else:
                    raise self.err(f"unknown face attribute {k.value!r}", k)
            self.face_ids[fid] = len(self.faces)
            self.faces.append(dict(id=fid, edges=[(i, sg) for i, sg, _ in lst], tok=ft))

    def section_bodies(self, t0):
        s = self.s
        for t in self.element_lines():
            bid, bt = self.element_id(self.body_ids, "body")
            faces = []
            while s.peek().kind == "num" or (s.peek().is_op("-", "+") and
                                             s.peek(1).kind == "num"):
                n, nt = self.integer("a face number", signed=True)
                if abs(n) not in self.face_ids:
                    raise self.err(f"face {abs(n)} is not defined: expected a face number from "
                                   f"the FACES section", nt)
                faces.append((self.face_ids[abs(n)], 1 if n > 0 else -1))
            if not faces:
                raise self.expected(f"the face numbers of body {bid} (a body needs a face)",
                                    s.peek())
            b = dict(id=bid, faces=faces, volume=None, pressure=None, density=0.0, volconst=0.0,
                     tok=bt)
            while True:
                k = s.peek()
                if k.kind in ("nl", "eof"):
                    break
                if k.kind != "ident":
                    raise self.expected("a body attribute (VOLUME, DENSITY, ...)", k)
                w = k.lower
                s.next()
                if w == "volume":
                    b["volume"] = self.const("a volume value")
                elif w == "density":
                    b["density"] = self.const("a density value")
                elif w == "volconst":
                    b["volconst"] = self.const("a VOLCONST value")
                elif w in ("lagrange_multiplier",):
                    b["lagrange_multiplier"] = self.const()
                elif w in ("actual_volume", "phase"):
                    self.const()
                    self.notes.append(f"{k.line}: body {w.upper()} ignored")
                elif w == "pressure":
                    b["pressure"] = self.const("a pressure value")
                    b["pressure_tok"] = k
                elif w == "name":
                    nt = s.peek()
                    if nt.kind != "ident":
                        raise self.expected("a body name", nt)
                    s.next()
                    if any(o.get("name") == nt.value for o in self.bodies):
                        raise self.err(f"duplicate body name {nt.value!r}: expected a new "
                                       f"name", nt)
                    b["name"] = nt.value
                elif w in self.attributes["body"]:
                    self.attr_values("body", w)
                else:
                    raise self.err(f"unknown body attribute {k.value!r}: expected VOLUME, "
                                   f"DENSITY or VOLCONST", k)
            if b["volume"] is None and b["pressure"] is None:
                raise self.err(f"body {bid} has neither VOLUME nor PRESSURE: lisfem needs a "
                               f"prescribed volume or pressure (free bodies are not supported)",
                               bt)
            if b["volume"] is not None and b["pressure"] is not None:
                raise self.err(f"body {bid} has both VOLUME and PRESSURE: expected one of them "
                               f"(a prescribed pressure replaces the volume constraint)",
                               b["pressure_tok"])
            self.body_ids[bid] = len(self.bodies)
            self.bodies.append(b)

    def read_section(self):
        rest = self.toks[self.s.i:]
        self.read_cmds = C.parse_commands(rest, self.path)

    # -- building the scene ---------------------------------------------------------------
    def project(self):
        """Project every vertex on constraints onto them (SE does this on load)."""
        glob = [k for k, c in enumerate(self.constraints) if c["glob"]]
        glob_walls = [k for k in glob if self.constraints[k]["side"]]
        for e in self.edges:     # refining an edge gives its new vertex the global walls too
            e["cons"] = list(dict.fromkeys(list(e["cons"]) + glob_walls))
        for v in self.vertices:
            cons = list(dict.fromkeys(v["cons"] + glob))
            v["cons"] = cons
            on = [k for k in cons if not self.constraints[k]["side"]]
            if on:
                self._project_vertex(v, on)
            # a vertex on the wrong side of a wall is moved onto it (as SE does); else it stays
            for k in cons:
                c = self.constraints[k]
                if c["side"] and c["side"] * self._constraint_value(k, v) < 0:
                    self._project_vertex(v, on + [k])

    def _constraint_value(self, k, v):
        try:
            return float(self.constraints[k]["formula"].value_and_grad(*v["xy"])[0])
        except (ArithmeticError, ValueError, TypeError, OverflowError):
            raise self.err(f"constraint {self.constraints[k]['name']} cannot be "
                           f"evaluated at vertex {v['id']}", v["tok"]) from None

    def _project_vertex(self, v, cons):
        """Newton steps along the constraint gradients onto the level sets ``cons``
        (:func:`lisfem.mesh.newton_onto`, to 1e-14)."""
        from lisfem.mesh import newton_onto

        def evaluate(p):
            vals, jac = [], []
            for k in cons:
                try:
                    g, dg = self.constraints[k]["formula"].value_and_grad(*p)
                except (ArithmeticError, ValueError, TypeError, OverflowError):
                    raise self.err(f"constraint {self.constraints[k]['name']} cannot be "
                                   f"evaluated at vertex {v['id']}", v["tok"]) from None
                vals.append(g)
                jac.append(dg)
            return vals, jac

        p, problem = newton_onto(v["xy"], evaluate, 1e-14)
        if problem == "not finite":
            raise self.err(f"constraint formula is not finite at vertex {v['id']}", v["tok"])
        if problem == "dependent":
            raise self.err(f"vertex {v['id']}: constraint gradients vanish or are "
                           f"dependent; cannot project onto the constraints", v["tok"])
        if problem == "diverged":
            raise self.err(f"vertex {v['id']}: projection onto constraints failed", v["tok"])
        v["xy"] = [float(p[0]), float(p[1])]
        if self.model == "axisymmetric" and v["xy"][0] < -1e-12:
            raise self.err(f"axisymmetric vertex {v['id']} has a negative radius "
                           f"{v['xy'][0]:g} after projection onto its constraints: "
                           f"expected r >= 0", v["tok"])

    def check_values(self, scene):
        """Every number the expressions produced at load is finite, and every body target is a
        volume the body can reach (same sign as at load, not zero, not vanishingly small)."""
        from lisfem.integrals import _call, body_volumes, point_term_value
        for e in self.edges:
            if not math.isfinite(e["tension"]):
                raise self.err(f"edge {e['id']}: tension is {e['tension']!r}, expected a "
                               f"finite number", e["tok"])
        if not math.isfinite(self.gravity):
            raise FeError(f"GRAVITY_CONSTANT is {self.gravity!r}, expected a finite number",
                          self.path, 1, 1)
        by_name = {f"{c['name']}.{w}": (c, w) for c in self.constraints for w in ("energy",
                                                                                 "content")}
        for pt in scene.point_terms:
            key = pt.name if pt.body is None else pt.name.rsplit(".", 1)[0]
            if key not in by_name:
                continue
            val = point_term_value(pt, scene.vertices)
            if not math.isfinite(val):
                c, w = by_name[key]
                idx = np.asarray(pt.vertices, dtype=int)
                vals = np.broadcast_to(_call(pt.func, scene.vertices[idx, 0],
                                             scene.vertices[idx, 1]), idx.shape)
                bad = int(idx[np.flatnonzero(~np.isfinite(vals))[0]]) if \
                    not np.all(np.isfinite(vals)) else int(idx[0])
                tok = c["f_tok"].get(w, c["tok"])
                raise self.err(f"{c['name']}: the {w} integrand is "
                               f"{float(np.sum(vals)) if np.all(np.isfinite(vals)) else 'nan'} "
                               f"(not finite) at vertex {self.vertices[bad]['id']} at load; "
                               f"check the parameters it uses", tok)
        vols = body_volumes(scene)
        for b, body in zip(self.bodies, scene.bodies):
            for what in ("density", "pressure"):
                v = b.get(what)
                if v is not None and not math.isfinite(v):
                    raise self.err(f"body {b['id']}: {what} is {v!r}, expected a finite "
                                   f"number", b["tok"])
            if b["volume"] is None:
                continue
            t, v0 = float(b["volume"]), vols[body.name]
            where = f"body {b['id']}" + (f" ({b['name']})" if b.get("name") else "")
            if not math.isfinite(t):
                raise self.err(f"{where}: volume is {t!r}, expected a finite positive number",
                               b["tok"])
            if t == 0:
                raise self.err(f"{where}: volume is 0; a body needs a nonzero volume (remove "
                               f"the body, or give it a volume)", b["tok"])
            # content integrands and VOLCONST shift a body's volume by constants: its sign at
            # load says nothing then; for a body bounded by edges only, it is its orientation
            shifted = any(pt.body == body.name for pt in scene.point_terms)
            if math.isfinite(v0) and v0 != 0 and not shifted:
                if t * v0 < 0:
                    raise self.err(f"{where}: volume {t:.10g} has the opposite sign of the "
                                   f"body's volume at load ({v0:.10g}); expected a "
                                   f"{'positive' if v0 > 0 else 'negative'} volume", b["tok"])
                if abs(t) < validation.MIN_RELATIVE_VOLUME * abs(v0):
                    raise self.err(f"{where}: volume {t:.6g} is too small to resolve: below "
                                   f"{validation.MIN_RELATIVE_VOLUME:g} times the volume at "
                                   f"load ({v0:.6g})", b["tok"])

    def element(self) -> str:
        """``"arc"`` for SE's circular-arc model (QUADRATIC with ``length_method_name
        "circular_arc_length"``, and ``area_method_name "circular_arc_area"`` when a body needs
        areas), else ``"linear"``."""
        q, m = self.quadratic_tok, self.arc_methods
        if q is None:
            if m:
                t = next(iter(m.values()))
                raise self.err("the circular-arc methods need QUADRATIC (Surface Evolver's "
                               "circular-arc model)", t)
            return "linear"
        if "length_method_name" not in m:
            raise self.err(_UNSUPPORTED_TOP["quadratic"] + " is not supported by lisfem", q)
        if self.bodies and "area_method_name" not in m:
            raise self.err("QUADRATIC circular-arc edges bounding a body need area_method_name "
                           "\"circular_arc_area\" (the exact arc areas)", q)
        if self.model != "string":
            raise self.err("circular-arc edges exist in the string model only", q)
        return "arc"

    def build(self) -> FeModel:
        self.project()
        verts = np.array([v["xy"] for v in self.vertices], dtype=float).reshape(-1, 2)
        edges = np.array([[e["tail"], e["head"]] for e in self.edges], dtype=np.int64
                         ).reshape(-1, 2)
        constraints = tuple(LevelSet(c["name"], c["formula"], c["side"])
                            for c in self.constraints)
        point_terms = []
        for k, c in enumerate(self.constraints):
            if c["energy"] is not None:
                vs = tuple(i for i, v in enumerate(self.vertices) if k in v["cons"])
                if vs:
                    point_terms.append(PointTerm(f"{c['name']}.energy", vs, (1.0,) * len(vs),
                                                 c["energy"], None))
        bodies = []
        body_names = {}
        for b in self.bodies:
            name = b.get("name") or f"body{b['id']}"
            body_names[b["id"]] = name
            edges_b, signs_b = [], []
            for fi, fs in b["faces"]:
                for ei, es in self.faces[fi]["edges"]:
                    edges_b.append(ei)
                    signs_b.append(fs * es)
            bodies.append(Body(name, tuple(edges_b), tuple(signs_b),
                               float(b["volume"]) if b["volume"] is not None else 0.0,
                               float(b["density"]),
                               None if b["pressure"] is None else float(b["pressure"])))
            for k, c in enumerate(self.constraints):
                if c["content"] is None:
                    continue
                w: dict = {}
                for ei, sg in zip(edges_b, signs_b):
                    tail, head = self.edges[ei]["tail"], self.edges[ei]["head"]
                    if sg < 0:
                        tail, head = head, tail
                    if k in self.vertices[head]["cons"]:
                        w[head] = w.get(head, 0.0) + 1.0
                    if k in self.vertices[tail]["cons"]:
                        w[tail] = w.get(tail, 0.0) - 1.0
                w = {i: x for i, x in w.items() if x != 0}
                if w:
                    vs = tuple(sorted(w))
                    point_terms.append(PointTerm(f"{c['name']}.content.{name}", vs,
                                                 tuple(w[i] for i in vs), c["content"], name))
            if b["volconst"]:
                point_terms.append(PointTerm(f"volconst.{name}", (0,), (b["volconst"],),
                                             _one, name))
        names = []
        for e in self.edges:
            if e["interface"] is not None and e["interface"] not in names:
                names.append(e["interface"])
        if names:
            if any(e["interface"] is None for e in self.edges):
                names.append("default")
            iface = [names.index(e["interface"] or "default") for e in self.edges]
        else:
            names, iface = ["default"], [0] * len(self.edges)
        landmarks = {v["landmark"]: i for i, v in enumerate(self.vertices) if "landmark" in v}
        has_density = any(b["density"] for b in self.bodies)
        meta = dict(self.metadata)
        for k in LIS_ANGLE_PARAMETERS:
            if k in self.env:
                meta[k] = math.radians(self.env[k])
        meta.update(
            source=self.path,
            gravity_constant=self.gravity,
            lagrange_multipliers={body_names[b["id"]]: b["lagrange_multiplier"]
                                  for b in self.bodies if "lagrange_multiplier" in b},
        )
        extra = {kind: {a: tuple(tuple(x["attrs"].get(a, ())) for x in src)
                        for a in self.attributes[kind]}
                 for kind, src in (("vertex", self.vertices), ("edge", self.edges))}
        element = self.element()
        from lisfem.elements import element_for
        if element_for(self.model, element).n_dofs:
            self.notes.append("QUADRATIC with circular_arc_length: circular-arc edges (one "
                              "turning angle per edge, straight at load)")
        try:
            scene = Scene(
                model=self.model, vertices=verts, edges=edges, element=element,
                tensions=np.array([e["tension"] for e in self.edges], dtype=float),
                fixed=np.array([v["fixed"] for v in self.vertices], dtype=bool),
                vertex_constraints=tuple(tuple(v["cons"]) for v in self.vertices),
                constraints=constraints, bodies=tuple(bodies), point_terms=tuple(point_terms),
                gravity=float(self.gravity) if has_density else 0.0,
                edge_interface=np.array(iface, dtype=np.int64), interface_names=tuple(names),
                landmarks=landmarks, metadata=meta,
                edge_constraints=tuple(tuple(e["cons"]) for e in self.edges),
                edge_fixed=np.array([bool(e["fixed"]) for e in self.edges], dtype=bool),
                edge_no_refine=np.array([bool(e.get("no_refine")) for e in self.edges],
                                        dtype=bool),
                vertex_attributes=extra["vertex"], edge_attributes=extra["edge"])
        except ValueError as exc:
            raise FeError(f"inconsistent scene: {exc}", self.path, 1, 1) from None
        self.check_values(scene)
        if any(b.pressure is not None for b in scene.bodies):
            # a prescribed-pressure body has no target; record its volume at load instead
            from lisfem.integrals import body_volumes
            vols = body_volumes(scene)
            scene = scene.with_targets({b.name: vols[b.name] for b in scene.bodies
                                        if b.pressure is not None})
        defs = {}
        read_cmds = []
        for cmd in self.read_cmds:
            if isinstance(cmd, C.Define):
                defs[cmd.name] = cmd.body
            else:
                read_cmds.append(cmd)
        return FeModel(scene=scene, parameters=dict(self.env), commands=defs,
                       read_commands=tuple(read_cmds), source=self.path,
                       body_ids=body_names,
                       vertex_ids={v["id"]: i for i, v in enumerate(self.vertices)},
                       edge_ids={e["id"]: i for i, e in enumerate(self.edges)},
                       face_ids={f["id"]: i for i, f in enumerate(self.faces)},
                       constraint_ids=dict(self.constraint_ids), notes=tuple(self.notes),
                       element=self.element_line())

    def element_line(self) -> str | None:
        """The ELEMENT line's element name (checked against the model's elements)."""
        if self.element_tok is None:
            return None
        from lisfem.elements import element_names
        name = self.element_tok.value.lower()
        if name not in element_names(self.model):
            raise self.err(f"ELEMENT {self.element_tok.value}: unknown element; expected one "
                           f"of {', '.join(element_names(self.model))}", self.element_tok)
        return name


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


def _given(name, overrides) -> str:
    return " (given by --set)" if name in overrides else ""


def _one(x, y):
    return x * 0 + 1.0


_SECTION_WORDS = frozenset({"vertices", "edges", "faces", "facets", "bodies", "read"})
_VERTEX_WORDS = frozenset({"fixed", "constraint", "constraints", "bare", "landmark", "boundary"})


def load_fe(path_or_text, parameters: Mapping | None = None) -> FeModel:
    """Read a STRING-model ``.fe`` file (a path, or the datafile text itself).

    ``parameters`` overrides PARAMETER values by (case-insensitive) name. Raises
    :class:`FeError` (``file:line:col: what was expected``) for any malformed or unsupported
    input.
    """
    if isinstance(path_or_text, os.PathLike) or (
            isinstance(path_or_text, str) and "\n" not in path_or_text
            and (os.path.exists(path_or_text) or path_or_text.lower().endswith(".fe"))):
        path = os.fspath(path_or_text)
        try:
            with open(path, encoding="utf-8", errors="replace") as fh:
                text = fh.read()
        except OSError as exc:
            raise FeError(f"cannot read file ({exc.strerror})", path, 0, 0) from None
    else:
        path, text = "<string>", str(path_or_text)
    r = _Reader(text, path, parameters)
    try:
        r.read()
        return r.build()
    except RecursionError:
        raise FeError("input nested too deeply", path, 0, 0) from None
