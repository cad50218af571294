"""The grammar of a SOAPFILM datafile's element sections (Surface Evolver's surface model):
tokens -> the typed declarations of :mod:`lisfem.evolver.declarations`, as
:mod:`lisfem.evolver.reader` does for the string model.

The top section is the shared one (:class:`lisfem.evolver.reader.Reader`: parameters,
constraints with their three ENERGY/CONTENT components and CONVEX, boundaries with X3, macros,
``G`` in expressions); once it ends in a
file that is not declared a curve problem, the reader hands over to :func:`read_sections`, which
reads ``VERTICES`` (``x y z``, or ``p1 BOUNDARY b``), ``EDGES``, ``FACES`` (closed oriented edge
loops of any length; their attributes), ``BODIES`` and ``READ``. A dump's header words
(``vertices_predicted``, ``slice_coeff``, ...) are read and ignored here
(:func:`dump_header_word`). Anything else is refused by name, file and line. Building the
:class:`~lisfem.model.surface.Surface` (triangulating faces, projecting, the constraint
fields) is :mod:`lisfem.evolver.soapfilm`.
"""

from __future__ import annotations

import math

from lisfem.evolver import commands as C
from lisfem.evolver.declarations import BodyDecl, EdgeDecl, FaceDecl, VertexDecl
from lisfem.evolver.errors import FeError
from lisfem.evolver.lexer import Token

#: the words of a dump's header that carry nothing for lisfem (each takes what follows it on
#: its line): element counts Surface Evolver preallocates, the display's slicing plane
DUMP_HEADER_WORDS = frozenset({
    "vertices_predicted", "edges_predicted", "facets_predicted", "facetedges_predicted",
    "bodies_predicted", "quantities_predicted", "method_instances_predicted", "slice_coeff",
    "total_time",
})

#: Surface Evolver's colour names (graphics.htm), as the numbers it stores
COLORS = {"clear": -1, "black": 0, "blue": 1, "green": 2, "cyan": 3, "red": 4, "magenta": 5,
          "brown": 6, "lightgray": 7, "darkgray": 8, "lightblue": 9, "lightgreen": 10,
          "lightcyan": 11, "lightred": 12, "lightmagenta": 13, "yellow": 14, "white": 15}

_SECTIONS = ("vertices", "edges", "faces", "bodies", "read")


def dump_header_word(r, w, t):
    """Skip a dump header word and the rest of its line (recorded in ``d.dump``)."""
    s = r.s
    parts = []
    while s.peek().kind not in ("nl", "eof"):
        parts.append(s.next().value)
    r.d.dump[w] = parts


def read_sections(r):
    """The element sections of a SOAPFILM file, then its READ section; returns ``r.d``."""
    s = r.s
    seen = -1
    while True:
        r.skip_nl()
        t = s.peek()
        if t.kind == "eof":
            break
        w = t.lower if t.kind == "ident" else ""
        if w == "facets":
            w = "faces"
        if w not in _SECTIONS:
            raise r.expected("a section keyword (VERTICES, EDGES, FACES, BODIES, READ)", t)
        k = _SECTIONS.index(w)
        if k <= seen:
            raise r.err(f"{t.value.upper()} section after a later section (or twice): expected "
                        f"the sections in the order VERTICES, EDGES, FACES, BODIES, READ", t)
        seen = k
        s.next()
        if w == "read":
            read_section(r)
            break
        {"vertices": vertices, "edges": edges, "faces": faces, "bodies": bodies}[w](r)
    return r.d


def _color(r):
    t = r.s.peek()
    if t.kind == "ident" and t.lower in COLORS:
        r.s.next()
        return COLORS[t.lower]
    c = r.const("a colour (a number or a colour name)")
    if not (math.isfinite(c) and float(c).is_integer()):
        raise r.err(f"colour {c!r}: expected a whole number or a colour name", t)
    return int(c)


def _finite(r, tok, value):
    if not math.isfinite(value):
        raise r.err(f"{tok.value.upper()} {value!r}: expected a finite number", tok)
    return value


def _refuse(r, tok, what):
    raise r.err(f"{what} is not supported by lisfem's SOAPFILM reader", tok)


def vertices(r):
    s, d = r.s, r.d
    for _ in r.element_lines():
        vid, vt = r.element_id(d.vertex_ids, "vertex")
        x = r.coordinate("x")
        coords = [r.last_coordinate]
        if s.peek().is_word("boundary"):          # k p1 BOUNDARY b: a point of a curve
            v = VertexDecl(vid, [0.0, 0.0, 0.0], vt)
            bt = s.next()
            v.boundary, v.boundary_tok = r.boundary_ref(), bt
            v.parameter = x
            if d.boundaries[v.boundary].z is None:
                raise r.err(f"vertex {vid}: boundary {d.boundaries[v.boundary].key} has no X3 "
                            f"formula: expected X1, X2 and X3 in the SOAPFILM model", bt)
        else:
            y = r.coordinate("y")
            coords.append(r.last_coordinate)
            z = r.coordinate("z (SOAPFILM vertices have x y z)")
            coords.append(r.last_coordinate)
            v = VertexDecl(vid, [x, y, z], vt)
        for a, w in r.attribute_words("a vertex attribute (FIXED, CONSTRAINT n, ...) — "
                                      "SOAPFILM vertices have 3 coordinates"):
            if w == "fixed":
                v.fixed = True
            elif w in ("constraint", "constraints"):
                v.cons += r.constraint_list()
            elif w == "bare":
                pass
            elif w in ("original", "color"):
                _color(r) if w == "color" else r.const()
            elif w in d.attributes["vertex"]:
                v.attrs[w] = r.attr_values("vertex", w)
            elif w == "boundary":
                raise r.err("BOUNDARY must follow the vertex's parameter value "
                            "(k p1 BOUNDARY b)", a)
            elif w in d.quantities or w in d.instances:
                _refuse(r, a, f"a named quantity on a vertex ({a.value})")
            else:
                raise r.err(f"unknown vertex attribute {a.value!r}: expected FIXED, "
                            f"CONSTRAINT n, BARE, ORIGINAL n or an attribute declared with "
                            f"DEFINE", a)
        if v.fixed:      # a fixed vertex's place is data (a free one's is a start): no law
            for k, (node, tok) in enumerate(coords):
                what = ("the parameter" if v.boundary is not None else
                        f"the {'xyz'[k]} coordinate") + f" of fixed vertex {vid}"
                d.const_nodes.append((what, node, tok))
        d.vertex_ids[vid] = len(d.vertices)
        d.vertices.append(v)


def edges(r):
    s, d = r.s, r.d
    for _ in r.element_lines():
        eid, et = r.element_id(d.edge_ids, "edge")
        a, _ = r.vertex_ref()
        b, bt = r.vertex_ref()
        if a == b:
            raise r.err(f"edge {eid} joins vertex to itself: expected two different vertices",
                        bt)
        e = EdgeDecl(eid, a, b, et, tension=0.0)
        for k, w in r.attribute_words("an edge attribute (FIXED, CONSTRAINT n, NO_REFINE, "
                                      "...)"):
            if w in ("tension", "density"):
                e.tension = r.const("a tension value")
                e.tension_tok = k
                if e.tension != 0:
                    _refuse(r, k, f"an edge {w.upper()} (a line tension on the edges of a "
                                  f"surface)")
            elif w == "fixed":
                e.fixed = True
            elif w in ("constraint", "constraints"):
                i0 = s.i
                e.cons += r.constraint_list(signed=True)
                neg = next((t for t in r.toks[i0:s.i] if t.is_op("-")), None)
                if neg is not None:
                    _refuse(r, neg, "a negative constraint number on an edge (its ENERGY and "
                                    "CONTENT integrals in the opposite orientation)")
            elif w == "color":
                _color(r)
            elif w == "original":
                r.const()
            elif w == "no_refine":
                e.no_refine = True
            elif w == "boundary":
                e.boundary, e.boundary_tok = r.boundary_ref(), k
            elif w in ("bare", "nodisplay", "noncontent"):
                if w == "noncontent":
                    _refuse(r, k, "NONCONTENT on an edge")
            elif w in d.attributes["edge"]:
                e.attrs[w] = r.attr_values("edge", w)
            elif w in d.quantities or w in d.instances:
                e.quantities.append(r.attachment(w, k))
            else:
                raise r.err(f"unknown edge attribute {k.value!r}: expected FIXED, "
                            f"CONSTRAINT n, BOUNDARY n, NO_REFINE, COLOR n or BARE", k)
        d.edge_ids[eid] = len(d.edges)
        d.edges.append(e)


def faces(r):
    """Faces: closed loops of oriented edges (any number, at least three), with attributes."""
    s, d = r.s, r.d
    for _ in r.element_lines():
        fid, ft = r.element_id(d.face_ids, "face")
        lst = r.signed_refs(d.edge_ids, "edge", "EDGES", f"face {fid}")
        if not lst:
            raise r.expected("the face's oriented edge numbers", s.peek())
        if len(lst) < 3:
            raise r.err(f"face {fid} has {len(lst)} edge{'s' if len(lst) > 1 else ''}: "
                        f"expected a closed loop of at least 3 edges", ft)
        r.check_edge_chain(fid, lst, closed=True)
        f = FaceDecl(fid, [(i, sg) for i, sg, _ in lst], ft)
        for k, w in r.attribute_words("a face attribute (TENSION, FIXED, CONSTRAINT n, "
                                      "...)"):
            if w in ("tension", "density"):
                f.tension = r.const("a tension value")
                f.tension_node = r.last_node
            elif w in ("color", "frontcolor", "backcolor"):
                c = _color(r)
                if w != "backcolor":
                    f.color = c
            elif w == "original":
                f.original, _ = r.integer("a face number after ORIGINAL", signed=True)
            elif w in ("opacity",):
                r.const()
            elif w == "fixed":
                f.fixed = True
            elif w == "no_refine":
                f.no_refine = True
            elif w == "nodisplay":
                pass
            elif w in ("constraint", "constraints"):
                f.cons += r.constraint_list()
            elif w == "phase":
                _refuse(r, k, "a face PHASE (phase-dependent tensions)")
            elif w in d.attributes["facet"]:
                r.attr_values("facet", w)
            elif w in d.quantities or w in d.instances:
                f.quantities.append(r.attachment(w, k))
            else:
                raise r.err(f"unknown face attribute {k.value!r}: expected TENSION, DENSITY, "
                            f"FIXED, NO_REFINE, CONSTRAINT n, COLOR c or ORIGINAL n", k)
        d.face_ids[fid] = len(d.faces)
        d.faces.append(f)


def bodies(r):
    s, d = r.s, r.d
    for _ in r.element_lines():
        bid, bt = r.element_id(d.body_ids, "body")
        fl = [(i, sg) for i, sg, _ in r.signed_refs(d.face_ids, "face", "FACES", f"body {bid}")]
        if not fl:
            raise r.expected(f"the face numbers of body {bid} (a body needs a face)", s.peek())
        b = BodyDecl(bid, fl, bt)
        for k, w in r.attribute_words("a body attribute (VOLUME, DENSITY, PRESSURE, ...)"):
            if w == "volume":
                b.volume = r.const("a volume value")
                b.nodes["target"] = r.last_node
            elif w == "density":
                b.density = r.const("a density value")
                b.nodes["density"] = r.last_node
            elif w == "volconst":
                b.volconst = _finite(r, k, r.const("a VOLCONST value"))
            elif w == "lagrange_multiplier":
                b.lagrange_multiplier = _finite(r, k, r.const("a LAGRANGE_MULTIPLIER value"))
            elif w == "pressure":
                b.pressure = r.const("a pressure value")
                b.nodes["pressure"] = r.last_node
                b.pressure_tok = k
            elif w == "actual_volume":
                r.const("an ACTUAL_VOLUME value")
            elif w == "centerofmass":
                pass
            elif w == "name":
                nt = r.name_word("a body name")
                if any(o.name == nt.value for o in d.bodies):
                    raise r.err(f"duplicate body name {nt.value!r}: expected a new name", nt)
                b.name = nt.value
            elif w == "phase":
                _refuse(r, k, "a body PHASE")
            elif w in d.attributes["body"]:
                r.attr_values("body", w)
            else:
                raise r.err(f"unknown body attribute {k.value!r}: expected VOLUME, DENSITY, "
                            f"PRESSURE, VOLCONST or LAGRANGE_MULTIPLIER", k)
        if b.volume is not None and b.pressure is not None:
            raise r.err(f"body {bid} has both VOLUME and PRESSURE: expected one of them (a "
                        f"prescribed pressure replaces the volume constraint)", b.pressure_tok)
        d.body_ids[bid] = len(d.bodies)
        d.bodies.append(b)


def read_section(r):
    """The READ section, one top-level command at a time: what the command parser reads is
    kept (``d.read_cmds``); a command it cannot parse (cube.fe's ``max(vertex, ...)``) is
    left out with a note naming its line and why, since the SOAPFILM commands are not run
    yet (:mod:`lisfem.evolver.soapfilm`)."""
    d = r.d
    rest = r.toks[r.s.i:]
    for chunk in _statements(rest):
        first = chunk[0]
        eof = Token("eof", None, chunk[-1].line, chunk[-1].col + 1, first.path, mode=first.mode)
        try:
            d.read_cmds += C.parse_commands(chunk + [eof], r.path)
        except FeError as exc:
            d.notes.append(f"{first.line}: READ command not parsed (not run): {exc.message} "
                           f"(line {exc.line})")
            if first.kind == "ident" and len(chunk) > 1 and chunk[1].is_op(":="):
                # a dump declares every procedure empty first: drop that, not a stand-in
                d.read_cmds = [c for c in d.read_cmds if not (isinstance(c, C.Define)
                                                              and c.name == first.lower)]


def _statements(toks):
    """Top-level commands of a token list: cut at ``;`` and line ends outside brackets."""
    out, cur, depth = [], [], 0
    for t in toks:
        if t.kind == "eof":
            break
        if depth == 0 and (t.kind == "nl" or t.is_op(";")):
            if cur:
                out.append(cur)
            cur = []
            continue
        if t.is_op("{", "(", "["):
            depth += 1
        elif t.is_op("}", ")", "]"):
            depth = max(depth - 1, 0)
        cur.append(t)
    if cur:
        out.append(cur)
    return out
