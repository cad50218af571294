"""Surface Evolver's named quantities and method instances (string model): their grammar, their
typed declarations, and what they become in a :class:`~lisfem.scene.Scene`.

Grammar (top section; ``:`` and ``,`` are white space in the datafile)::

    QUANTITY name ENERGY|FIXED [=] target|INFO_ONLY [LAGRANGE_MULTIPLIER c] [TOLERANCE c]
             [MODULUS c] [VOLCONST c] methodlist
    methodlist: one or more of   METHOD instancename
                                 METHOD|GLOBAL_METHOD methodname [GLOBAL] [MODULUS c] [params]
    METHOD_INSTANCE name METHOD methodname [MODULUS c] [GLOBAL] [params]
    params: SCALAR_INTEGRAND expr | VECTOR_INTEGRAND q1 expr q2 expr [q3 expr]
    INTEGRAL_ORDER_1D n   (INTEGRAL_ORDER n)

An element line (``VERTICES``, ``EDGES``) names the quantities or instances it carries; a name
followed by ``-`` has the opposite orientation (orientable methods). A quantity named on an
element applies all its instances of that element's type; ``GLOBAL`` applies to every element.

Methods (:data:`METHODS`) and what lisfem builds of them (the value of a quantity is its
modulus times the sum of its instances' values, each times its own modulus):

``edge_length``, ``edge_tension``, ``density_edge_length``
    edge length (times the edge's TENSION/DENSITY for ``density_edge_length``): an ENERGY
    quantity adds ``modulus * factor`` to the edge tensions.
``edge_area``
    the exact ``-integral y dx`` of the oriented edge (lisfem's body area): a FIXED quantity is
    a body named after it (``target / modulus``; its pressure is the quantity's Lagrange
    multiplier ``dE/d value``), an ENERGY quantity a body of prescribed pressure ``-modulus``.
``vertex_scalar_integral``
    ``f(x, y)`` at each vertex: an ENERGY quantity is a point term (a wetting energy); in a
    FIXED quantity with ``edge_area`` it is a content term of that body.
``edge_scalar_integral``, ``edge_vector_integral``, ``edge_general_integral``
    ``integral f ds``, ``integral q . dx``, ``integral f(x, y, dx, dy)`` (tangent ``x3 x4``):
    a :class:`lisfem.terms.EdgeIntegral` over the edges that name it, each with its
    orientation (:class:`AttachedEdgeIntegral`: per-edge weights in an edge attribute that
    mesh operations carry), by Gauss-Legendre exact to degree ``INTEGRAL_ORDER_1D`` (default
    3, Surface Evolver's: 2 nodes). An ENERGY quantity is energy terms; a FIXED quantity of one
    such instance a constraint term with the target (its multiplier is the quantity's
    pressure, ``dE/d target``).

An INFO_ONLY quantity is evaluated for the reports only (:func:`quantity_values`). Methods
of 3D curves (knot energies, torsion, ...) and the others are refused by name at their line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .expr import compile_formula, parse_expr

#: method name -> (element, parameter kind: None, "scalar" or "vector")
METHODS = {
    "edge_length": ("edge", None), "edge_tension": ("edge", None),
    "density_edge_length": ("edge", None), "edge_area": ("edge", None),
    "edge_scalar_integral": ("edge", "scalar"), "edge_vector_integral": ("edge", "vector"),
    "edge_general_integral": ("edge", "general"), "vertex_scalar_integral": ("vertex", "scalar"),
}
#: the edge integrals (lisfem.terms.EdgeIntegral, per-edge weights: AttachedEdgeIntegral)
INTEGRALS = {"edge_scalar_integral", "edge_vector_integral", "edge_general_integral"}
#: the methods whose instances take the orientation of ``name-`` on an element
ORIENTABLE = {"edge_area", "edge_vector_integral"}
#: Surface Evolver's default INTEGRAL_ORDER_1D (2.70): the degree integrated exactly
DEFAULT_INTEGRAL_ORDER_1D = 3
#: methods of 3D curves: refused as 3D-only features
THREE_D_ONLY = {
    "knot_energy": "a knot energy", "edge_knot_energy": "a knot energy",
    "buck_knot_energy": "a knot energy", "proj_knot_energy": "a knot energy",
    "circle_knot_energy": "a knot energy", "sphere_knot_energy": "a knot energy",
    "sin_knot_energy": "a knot energy", "curvature_binormal": "the binormal of a space curve",
    "sq_torsion": "the torsion of a space curve", "twist": "the twist of a space curve",
    "writhe": "the writhe of a space curve", "uniform_knot_energy": "a knot energy",
    "uniform_knot_normalizer1": "a knot energy", "uniform_knot_normalizer2": "a knot energy",
    "edge_edge_knot_energy": "a knot energy", "edge_min_knot_energy": "a knot energy",
    "simon_knot_energy_normalizer": "a knot energy",
}
KINDS = ("energy", "fixed", "info_only")


@dataclass(eq=False)
class InstanceDecl:
    """One method instance: named (``METHOD_INSTANCE``) or inside a quantity (``name`` None)."""
    name: str | None
    method: str
    tok: object
    modulus: float = 1.0
    glob: bool = False
    nodes: dict = field(default_factory=dict)       # "f" / "q1".. -> (AST, what)
    integrands: dict = field(default_factory=dict)  # the same keys -> compiled Formula
    quantity: str | None = None                     # the quantity it belongs to

    @property
    def element(self) -> str:
        return METHODS[self.method][0]

    def compile(self, path, env, coords, extra_env):
        """Compile the integrands for the plane's coordinates ``coords`` (``extra_env``: the
        dropped coordinate of a 3D file); ``edge_general_integral`` also gets the tangent
        components (``x3 x4`` in 2D; ``x4 x5 x6`` in 3D, the dropped one 0)."""
        for key, (node, what) in self.nodes.items():
            if self.method == "edge_general_integral":
                tangent = _tangent_names(coords, extra_env)
                env2 = dict(env, **{k: 0.0 for k in _dropped_tangents(coords, extra_env)})
                self.integrands[key] = compile_formula(node, env2, path, tuple(coords) +
                                                       tangent, what=what)
            else:
                self.integrands[key] = compile_formula(node, env, path, coords, what=what)


def _axis_of(name):
    return {"x": 0, "y": 1, "z": 2}[name.split("|")[0]]


def _tangent_names(coords, extra_env):
    if len(coords) == 2 and not extra_env:
        return ("x3", "x4")
    return tuple(f"x{_axis_of(c) + 4}" for c in coords)


def _dropped_tangents(coords, extra_env):
    if len(coords) == 2 and not extra_env:
        return ()
    kept = {_axis_of(c) for c in coords}
    return tuple(f"x{k + 4}" for k in range(3) if k not in kept)


@dataclass(eq=False)
class QuantityDecl:
    name: str
    kind: str                       # "energy", "fixed", "info_only"
    tok: object
    target: float | None = None
    modulus: float = 1.0
    volconst: float = 0.0
    lagrange_multiplier: float | None = None
    tolerance: float | None = None
    instances: list = field(default_factory=list)   # InstanceDecl


# --- grammar (called by lisfem.fe.reader.Reader.top) -----------------------------------------

_QUANTITY_WORDS = {"lagrange_multiplier", "tolerance", "modulus", "volconst", "method",
                   "global_method", "function", "global", "scalar_integrand",
                   "vector_integrand", "element_modulus", "ignore_fixed", "ignore_constraints",
                   "k_vector_order", "parameter_1", "conserved"}


def _name(r, what):
    t = r.s.peek()
    if t.kind != "ident":
        raise r.expected(what, t)
    r.s.next()
    return t


def parse_quantity(r, t):
    """``QUANTITY name kind ... methodlist`` (the reader ``r`` at the name)."""
    d, s = r.d, r.s
    nt = _name(r, "a quantity name")
    name = nt.lower
    if name in d.quantities or name in d.instances:
        raise r.err(f"quantity {nt.value!r} is defined twice: expected a new name", nt)
    kt = s.peek()
    if kt.is_word("conserved"):
        raise r.err("CONSERVED quantities are not supported by lisfem (use FIXED)", kt)
    if not kt.is_word(*KINDS):
        raise r.expected("ENERGY, FIXED = value or INFO_ONLY after the quantity name", kt)
    s.next()
    q = QuantityDecl(name, kt.lower, nt)
    if q.kind == "fixed":
        if s.peek().is_op("="):
            s.next()
        q.target = r.const("the FIXED quantity's target value")
    d.quantities[name] = q
    _options_and_methods(r, q, None)
    if not q.instances:
        raise r.err(f"quantity {nt.value!r} has no METHOD: expected METHOD methodname", nt)


def parse_method_instance(r, t):
    """``METHOD_INSTANCE name METHOD methodname [MODULUS c] [GLOBAL] [params]``."""
    d, s = r.d, r.s
    nt = _name(r, "a method instance name")
    name = nt.lower
    if name in d.quantities or name in d.instances:
        raise r.err(f"method instance {nt.value!r} is defined twice: expected a new name", nt)
    r.skip_nl()
    if not s.peek().is_word("method"):
        raise r.expected("METHOD methodname after the instance name")
    s.next()
    inst = _method(r, name)
    d.instances[name] = inst
    _options_and_methods(r, None, inst)


def _method(r, name):
    mt = _name(r, "a method name")
    m = mt.lower
    if m in THREE_D_ONLY:
        raise r.err(f"METHOD {mt.value}: {THREE_D_ONLY[m]} is a 3D-only feature (space "
                    f"curves), not supported by lisfem", mt)
    if m not in METHODS:
        raise r.err(f"METHOD {mt.value} is not supported by lisfem: expected one of "
                    f"{', '.join(sorted(METHODS))}", mt)
    return InstanceDecl(name, m, mt)


def _options_and_methods(r, q, inst):
    """The rest of a QUANTITY (``q``) or METHOD_INSTANCE (``inst``) declaration, up to the
    next top-section keyword."""
    d, s = r.d, r.s
    while True:
        save = s.i
        r.skip_nl()
        t = s.peek()
        w = t.lower if t.kind == "ident" else ""
        if w not in _QUANTITY_WORDS:
            s.i = save
            return
        s.next()
        if w in ("element_modulus", "ignore_fixed", "ignore_constraints", "k_vector_order",
                 "parameter_1", "conserved"):
            raise r.err(f"{t.value.upper()} in a quantity or method instance is not supported "
                        f"by lisfem", t)
        if w == "function":
            raise r.err("FUNCTION quantities (a function of method values) are not supported "
                        "by lisfem: expected a METHOD list", t)
        if w in ("lagrange_multiplier", "tolerance", "volconst") and q is not None:
            setattr(q, w, r.const(f"a value after {w.upper()}"))
        elif w == "modulus":
            val = r.const("a value after MODULUS")
            target = inst if inst is not None else (q.instances[-1] if q.instances else q)
            target.modulus = val
        elif w in ("method", "global_method"):
            if q is None:
                raise r.err("a method instance has one METHOD", t)
            r.skip_nl()
            ref = s.peek()
            if ref.kind == "ident" and ref.lower in d.instances and w == "method":
                s.next()
                one = d.instances[ref.lower]
                if one.quantity is not None:
                    raise r.err(f"method instance {ref.value!r} already belongs to quantity "
                                f"{one.quantity!r}", ref)
            else:
                one = _method(r, None)
            one.quantity = q.name
            one.glob = one.glob or w == "global_method"
            q.instances.append(one)
        elif w == "global":
            cur = inst if inst is not None else (q.instances[-1] if q.instances else None)
            if cur is None:
                raise r.err("GLOBAL before any METHOD", t)
            cur.glob = True
        else:                                   # scalar_integrand / vector_integrand
            cur = inst if inst is not None else (q.instances[-1] if q.instances else None)
            if cur is None:
                raise r.err(f"{t.value.upper()} before any METHOD", t)
            want = METHODS[cur.method][1]
            got = "vector" if w == "vector_integrand" else ("general" if want == "general"
                                                            else "scalar")
            if want != got:
                raise r.err(f"{t.value.upper()} does not belong to METHOD {cur.method} "
                            f"(expected {_params_of(cur.method)})", t)
            if w == "scalar_integrand":
                cur.nodes["f"] = (_integrand(r, f"{cur.method} integrand"),
                                  f"{cur.method} integrand")
            else:
                for k in ("q1", "q2", "q3"):
                    r.skip_nl()
                    if not s.peek().is_word(k):
                        if k == "q3":
                            break
                        raise r.expected(f"{k.upper()} in the vector integrand")
                    s.next()
                    cur.nodes[k] = (_integrand(r, f"{cur.method} {k}"), f"{cur.method} {k}")
            cur.compile(d.path, d.env, r.coords(), {})


def _params_of(method):
    return {None: "no integrand", "scalar": "SCALAR_INTEGRAND", "general": "SCALAR_INTEGRAND",
            "vector": "VECTOR_INTEGRAND"}[METHODS[method][1]]


def _integrand(r, what):
    r.skip_nl()
    t = r.s.peek()
    if t.kind in ("eof", "nl") or (t.kind == "op" and t.value not in ("-", "+", "(", "!")):
        raise r.expected(f"a {what}")
    return parse_expr(r.s)


def check_integrands(r):
    """Every instance that needs an integrand has one (at the end of the top section)."""
    for inst in _all_instances(r.d):
        kind = METHODS[inst.method][1]
        if kind and not inst.nodes:
            raise r.err(f"METHOD {inst.method} needs {_params_of(inst.method)}", inst.tok)


def _all_instances(d):
    seen = list(d.instances.values())
    for q in d.quantities.values():
        seen += [i for i in q.instances if i not in seen]
    return seen


# --- building ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class QuantitySpec:
    """What a named quantity became in the scene, to evaluate and report it.

    ``body``: the body of a FIXED/ENERGY ``edge_area`` quantity (its value is ``modulus`` times
    the body's area); ``length_key``/``area_key``: the edge attribute holding each edge's
    factor on its length / signed area (new edges inherit it); ``point_terms``: its energy
    point terms' names; ``vertex_terms``: INFO_ONLY ``(vertices, weights, func)``;
    ``terms``: its edge-integral terms' names (a FIXED one's multiplier is reported under
    the quantity's name).
    """
    name: str
    kind: str
    modulus: float
    target: float | None = None
    body: str | None = None
    length_key: str | None = None
    area_key: str | None = None
    point_terms: tuple = ()
    vertex_terms: tuple = ()
    volconst: float = 0.0
    line: int = 0
    terms: tuple = ()               # names of its scene terms (EdgeIntegral)
    info_terms: tuple = ()          # INFO_ONLY edge integrals (not in the scene)


class EdgeIntegrand:
    """``f(x, y, dx, dy)`` of an edge-integral method from its compiled formulas: ``scalar``
    ``f(x, y) |t|``, ``vector`` ``q1 dx + q2 dy``, ``general`` the formula itself. Called with
    JAX arrays; :meth:`numpy` with NumPy ones (:class:`lisfem.terms.EdgeIntegral` uses it).
    Equal when the formulas are (the kernels are shared)."""

    def __init__(self, kind: str, formulas: tuple):
        self.kind = kind
        self.formulas = tuple(formulas)

    def _eval(self, x, y, dx, dy, xp, numpy):
        fs = [f.numpy if numpy else f for f in self.formulas]
        if self.kind == "scalar":
            return fs[0](x, y) * xp.sqrt(dx * dx + dy * dy)
        if self.kind == "vector":
            return fs[0](x, y) * dx + fs[1](x, y) * dy
        return fs[0](x, y, dx, dy)

    def __call__(self, x, y, dx, dy):
        import jax.numpy as jnp
        return self._eval(x, y, dx, dy, jnp, False)

    def numpy(self, x, y, dx, dy):
        return self._eval(x, y, dx, dy, np, True)

    def __eq__(self, other):
        return isinstance(other, EdgeIntegrand) and (self.kind, self.formulas) == (
            other.kind, other.formulas)

    def __hash__(self):
        return hash((self.kind, self.formulas))

    def __repr__(self):
        return f"EdgeIntegrand({self.kind!r}, {self.formulas!r})"


def _attached_edge_integral():
    """:class:`lisfem.terms.EdgeIntegral` whose per-edge weights are ``modulus`` times the
    scene's edge attribute ``weight_key`` (the datafile's attachments with their orientation,
    inherited by the edges mesh operations create). Defined on first use (imports the core)."""
    global AttachedEdgeIntegral
    if AttachedEdgeIntegral is not None:
        return AttachedEdgeIntegral
    from ..terms import EdgeIntegral

    @dataclass(frozen=True, eq=False)
    class _Attached(EdgeIntegral):
        weight_key: str = ""

        def edge_weights(self, scene):
            w = scene.edge_attributes.get(self.weight_key)
            if w is None:
                return np.zeros(scene.n_edges)
            return float(self.modulus) * np.asarray(w, dtype=float).reshape(scene.n_edges)

        def check(self, scene):
            if self.weight_key not in scene.edge_attributes:
                raise ValueError(f"term {self.name!r}: the scene has no edge attribute "
                                 f"{self.weight_key!r}")

        def compatible(self, other):
            why = EdgeIntegral.compatible(self, other)
            if why is None and getattr(other, "weight_key", None) != self.weight_key:
                return f"term {self.name!r}: its edges differ"
            return why

    _Attached.__name__ = _Attached.__qualname__ = "AttachedEdgeIntegral"
    AttachedEdgeIntegral = _Attached
    return _Attached


AttachedEdgeIntegral = None


def _elements(d, inst, q):
    """``{index: sign}`` of the elements the instance applies to (sign +1 for a method
    without orientation)."""
    src = d.vertices if inst.element == "vertex" else d.edges
    if inst.glob:
        return {i: 1 for i in range(len(src))}
    out = {}
    for i, el in enumerate(src):
        for name, sign, _ in el.quantities:
            if name == inst.name or (name == q.name and inst in q.instances):
                out[i] = out.get(i, 0) + sign
    if inst.method not in ORIENTABLE:
        return {i: 1 for i in out}
    return {i: s for i, s in out.items() if s}


def check_attachments(d):
    """Every element names an existing quantity or an instance of its element type."""
    for kind, src in (("vertex", d.vertices), ("edge", d.edges)):
        for el in src:
            for name, _, tok in el.quantities:
                inst = d.instances.get(name)
                if inst is not None and inst.element != kind:
                    raise d.error(f"{kind} {el.id}: method instance {name!r} applies to "
                                  f"{'vertices' if inst.element == 'vertex' else 'edges'} ({inst.method})", tok)


def build(d, tensions, edge_attributes, bodies, point_terms, terms):
    """Add the quantities of ``d`` to the scene's pieces (in place: ``tensions`` array,
    ``edge_attributes``/``bodies``/``point_terms``/``terms`` lists); returns
    ``{name: QuantitySpec}``."""
    from ..scene import Body, PointTerm
    if not d.quantities and not d.instances:
        return {}
    if d.model != "string" or d.quadratic_tok is not None:
        tok = next(iter(d.quantities.values()), None) or next(iter(d.instances.values()))
        raise d.error("named quantities are supported in the linear string model only "
                      "(not with AXISYMMETRIC or QUADRATIC)", tok.tok)
    check_attachments(d)
    specs = {}
    order = d.integral_order_1d or DEFAULT_INTEGRAL_ORDER_1D
    nodes = max(1, math.ceil((order + 1) / 2))      # Gauss-Legendre exact to degree order
    for q in d.quantities.values():
        body = length_key = area_key = None
        pts, vterms, tnames, info_terms = [], [], [], []
        integral_instances = [i for i in q.instances if i.method in INTEGRALS]
        if q.kind == "fixed" and integral_instances and len(q.instances) > 1:
            raise d.error(f"quantity {q.name}: a FIXED quantity of an edge integral and other "
                          f"methods is not supported by lisfem (one edge-integral METHOD per "
                          f"FIXED quantity)", q.tok)
        for k, inst in enumerate(q.instances):
            mod = q.modulus * inst.modulus
            on = _elements(d, inst, q)
            if inst.method in INTEGRALS:
                key = f"quantity.{q.name}.{k}"
                per = [0.0] * len(d.edges)
                for i, sign in on.items():
                    per[i] = float(sign)
                _add_attr(edge_attributes, key, per)
                kind = METHODS[inst.method][1]
                fs = ((inst.integrands["f"],) if kind != "vector" else
                      _vector_components(d, inst))
                cls = _attached_edge_integral()
                single = len(q.instances) == 1
                name = q.name if single else f"{q.name}.{inst.name or k}"
                if q.kind == "fixed":
                    term = cls(name, EdgeIntegrand(kind, fs), mod, "constraint",
                               float(q.target) - q.volconst, nodes, None, key)
                else:
                    term = cls(name, EdgeIntegrand(kind, fs), mod, "energy", None, nodes,
                               None, key)
                if q.kind == "info_only":
                    info_terms.append(term)
                else:
                    terms.append(term)
                    tnames.append(name)
            elif inst.method in ("edge_length", "edge_tension", "density_edge_length"):
                if q.kind == "fixed":
                    raise d.error(f"quantity {q.name}: a FIXED total length is not supported "
                                  f"by lisfem (a length constraint)", q.tok)
                length_key = length_key or f"quantity.{q.name}.length"
                per = [0.0] * len(d.edges)
                for i, sign in on.items():
                    dens = d.edges[i].tension if inst.method == "density_edge_length" else 1.0
                    per[i] = mod * dens
                    if q.kind == "energy":
                        tensions[i] += mod * dens
                _add_attr(edge_attributes, length_key, per)
            elif inst.method == "edge_area":
                area_key = area_key or f"quantity.{q.name}.area"
                per = [0.0] * len(d.edges)
                for i, sign in on.items():
                    per[i] = float(sign)
                _add_attr(edge_attributes, area_key, per)
            else:                                # vertex_scalar_integral
                vs = tuple(sorted(on))
                if not vs:
                    continue
                w = tuple(mod * on[i] for i in vs)
                f = inst.integrands["f"]
                if q.kind == "energy":
                    nm = f"{q.name}.{inst.name or len(pts)}"
                    point_terms.append(PointTerm(nm, vs, w, f, None))
                    pts.append(nm)
                else:
                    vterms.append((vs, tuple(on[i] for i in vs), f))
        if area_key and q.kind in ("fixed", "energy"):
            edges_b = [i for i, x in enumerate(edge_attributes[area_key]) if x]
            if not edges_b:
                raise d.error(f"quantity {q.name}: edge_area on no edge (name the quantity on "
                              f"its edges, or declare it GLOBAL)", q.tok)
            if any(b.name == q.name for b in bodies):
                raise d.error(f"quantity {q.name} has the name of a body", q.tok)
            if q.modulus == 0:
                raise d.error(f"quantity {q.name}: MODULUS 0 of an area quantity", q.tok)
            signs = tuple(int(edge_attributes[area_key][i]) for i in edges_b)
            target = (q.target / q.modulus) if q.kind == "fixed" else 0.0
            bodies.append(Body(q.name, tuple(edges_b), signs, float(target), 0.0,
                               None if q.kind == "fixed" else -float(q.modulus)))
            for k, (vs, w, f) in enumerate(vterms):       # contents of this body
                point_terms.append(PointTerm(f"{q.name}.content{k}", vs, w, f, q.name))
            if q.volconst:
                point_terms.append(PointTerm(f"volconst.{q.name}", (0,),
                                             (q.volconst / q.modulus,), _one, q.name))
            vterms = []
            body = q.name
        elif q.kind == "fixed" and not tnames:
            raise d.error(f"quantity {q.name}: a FIXED quantity lisfem can build is a body "
                          f"area (METHOD edge_area, with vertex_scalar_integral contents) or one "
                          f"edge integral", q.tok)
        specs[q.name] = QuantitySpec(q.name, q.kind, q.modulus, q.target, body, length_key,
                                     area_key if body is None else None, tuple(pts),
                                     tuple(vterms), q.volconst, q.tok.line, tuple(tnames),
                                     tuple(info_terms))
    return specs


def _vector_components(d, inst):
    """The in-plane components of a vector integrand: ``q1 q2`` (a 3D file: those of the
    plane's axes; the dropped one meets a zero tangent; a missing one is 0)."""
    from .expr import Num
    a, b = d.plane if d.plane is not None else (0, 1)
    out = []
    for j in (a, b):
        f = inst.integrands.get(f"q{j + 1}")
        out.append(f if f is not None else compile_formula(Num(0, 0, 0.0), {}, d.path))
    return tuple(out)


def _add_attr(edge_attributes, key, per):
    old = edge_attributes.get(key)
    if old is not None:
        per = [a + b for a, b in zip(old, per)]
    edge_attributes[key] = per


def _one(x, y):
    return x * 0 + 1.0


# --- values -------------------------------------------------------------------------------

def quantity_values(specs, scene, pressures=None) -> dict:
    """``{name: {"kind", "value", "target", "pressure", "modulus"}}`` of the quantities on
    ``scene`` (NumPy): a body quantity's value is ``modulus`` times the body's area and its
    pressure ``P_body / modulus`` (``dE/d value``); ``pressures``: body name -> pressure."""
    from ..integrals import body_volumes, point_term_value, term_value
    out = {}
    vols = None
    V = np.asarray(scene.vertices)
    E = np.asarray(scene.edges)
    for name, sp in specs.items():
        value = sp.volconst
        pressure = None
        if sp.body is not None:
            vols = vols if vols is not None else body_volumes(scene)
            value = sp.modulus * vols[sp.body]
            if sp.kind == "fixed":
                p = (pressures or {}).get(sp.body, 0.0)
                pressure = float(p) / sp.modulus
        if sp.length_key:
            f = np.asarray(scene.edge_attributes[sp.length_key], dtype=float)
            value += float(f @ np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1))
        if sp.area_key:
            s = np.asarray(scene.edge_attributes[sp.area_key], dtype=float)
            a = -0.5 * (V[E[:, 0], 1] + V[E[:, 1], 1]) * (V[E[:, 1], 0] - V[E[:, 0], 0])
            value += sp.modulus * float(s @ a)
        for pt in scene.point_terms:
            if pt.name in sp.point_terms:
                value += point_term_value(pt, V)
        by_name = {t.name: t for t in scene.terms}
        for tn in sp.terms:
            value += term_value(by_name[tn], scene)
        for term in sp.info_terms:
            value += term_value(term, scene)
        if sp.kind == "fixed" and sp.terms:
            pressure = float((pressures or {}).get(sp.terms[0], 0.0))
        for vs, w, f in sp.vertex_terms:
            idx = np.asarray(vs, dtype=int)
            vals = np.broadcast_to(f.numpy(V[idx, 0], V[idx, 1]), idx.shape)
            value += sp.modulus * float(np.dot(w, vals))
        out[name] = {"kind": sp.kind, "value": float(value), "target": sp.target,
                     "pressure": pressure, "modulus": sp.modulus}
        if not math.isfinite(out[name]["value"]):
            out[name]["value"] = math.nan
    return out


def reported_quantities(engine, pressures=None, pressure_errors=None) -> dict:
    """The ``quantities`` entry of ``lisfem run``'s report and JSON: name -> ``{kind, value,
    target, pressure, pressure_error, modulus}``. ``pressures``/``pressure_errors``: the
    reported body pressures and their estimated errors (body -> value; default the
    engine's); a FIXED quantity's are its body's divided by its modulus. {} without any."""
    specs = engine.scene.metadata.get("quantities")
    if not specs:
        return {}
    pressures = dict(engine.pressures if pressures is None else pressures)
    out = quantity_values(specs, engine.scene, pressures)
    for name, sp in specs.items():
        key, scale = (sp.body, sp.modulus) if sp.body is not None else (
            sp.terms[0] if sp.terms else None, 1.0)
        err = (pressure_errors or {}).get(key) if key is not None else None
        if out[name]["pressure"] is not None:
            out[name]["pressure_error"] = None if err is None else float(err) / scale
    return out


def quantity_lines(quantities: dict) -> list:
    """The summary lines of :func:`reported_quantities` (empty without quantities)."""
    if not quantities:
        return []
    L = [f"  {'quantity':<12}  {'kind':>9}  {'value':>22}  {'target':>22}  {'pressure':>22}"]
    for name, q in quantities.items():
        tgt = f"{q['target']:22.15g}" if q["target"] is not None else f"{'-':>22}"
        prs = f"{q['pressure']:22.15g}" if q["pressure"] is not None else f"{'-':>22}"
        err = q.get("pressure_error")
        L.append(f"  {name:<12}  {q['kind']:>9}  {q['value']:22.15g}  {tgt}  {prs}"
                 + ("" if err is None else f" \N{PLUS-MINUS SIGN} {err:.2g}"))
    return L
