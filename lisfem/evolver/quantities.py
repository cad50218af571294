"""Surface Evolver's named quantities and method instances (string model): their grammar, their
typed declarations, and what they become in a :class:`~lisfem.model.scene.Scene`.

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
    a :class:`lisfem.model.terms.EdgeIntegral` over the edges that name it, each with its
    orientation (:mod:`lisfem.evolver.quantity_terms`: per-edge weights in an edge attribute that
    mesh operations carry), by Gauss-Legendre exact to degree ``INTEGRAL_ORDER_1D`` (default
    3, Surface Evolver's: 2 nodes). An ENERGY quantity is energy terms; a FIXED quantity of one
    such instance a constraint term with the target (its multiplier is the quantity's
    pressure, ``dE/d target``).

An INFO_ONLY quantity is evaluated for the reports only. What each method becomes in the scene,
and the quantities' values: :mod:`lisfem.evolver.quantity_terms`. Methods
of 3D curves (knot energies, torsion, ...) and the others are refused by name at their line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lisfem.evolver.expr import compile_formula, parse_expr

#: method name -> (element, parameter kind: None, "scalar" or "vector")
METHODS = {
    "edge_length": ("edge", None), "edge_tension": ("edge", None),
    "density_edge_length": ("edge", None), "edge_area": ("edge", None),
    "edge_scalar_integral": ("edge", "scalar"), "edge_vector_integral": ("edge", "vector"),
    "edge_general_integral": ("edge", "general"), "vertex_scalar_integral": ("vertex", "scalar"),
    # the surface model's (SOAPFILM files: lisfem.evolver.soapfilm_quantities)
    "facet_vector_integral": ("facet", "vector"), "facet_scalar_integral": ("facet", "scalar"),
}
#: the methods a SOAPFILM file's quantities may use (lisfem.model.surface_quantities)
SURFACE_METHODS = {"facet_vector_integral", "facet_scalar_integral", "edge_vector_integral",
                   "edge_scalar_integral"}
#: the edge integrals (lisfem.model.terms.EdgeIntegral, per-edge weights: AttachedEdgeIntegral)
INTEGRALS = {"edge_scalar_integral", "edge_vector_integral", "edge_general_integral"}
#: the methods whose instances take the orientation of ``name-`` on an element
ORIENTABLE = {"edge_area", "edge_vector_integral", "facet_vector_integral"}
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


# --- grammar (called by lisfem.evolver.reader.Reader.top) -----------------------------------------

_QUANTITY_WORDS = {"lagrange_multiplier", "tolerance", "modulus", "volconst", "method",
                   "global_method", "function", "global", "scalar_integrand",
                   "vector_integrand", "element_modulus", "ignore_fixed", "ignore_constraints",
                   "k_vector_order", "parameter_1", "conserved"}


def _new_name(r, what):
    """The name token of a new ``what`` ("quantity" or "method instance"): quantities and
    method instances share one namespace, so a name either has used is refused."""
    nt = r.name_word(f"a {what} name")
    forward = getattr(r.d, "forward_quantities", set())
    if nt.lower in forward and what == "quantity":
        forward.discard(nt.lower)
        return nt
    if nt.lower in r.d.quantities or nt.lower in r.d.instances:
        raise r.err(f"{what} {nt.value!r} is defined twice: expected a new name", nt)
    return nt


def parse_quantity(r, t):
    """``QUANTITY name kind ... methodlist`` (the reader ``r`` at the name)."""
    d, s = r.d, r.s
    nt = _new_name(r, "quantity")
    name = nt.lower
    kt = s.peek()
    if kt.is_op(";") or kt.kind in ("nl", "eof"):   # a dump's forward declaration,
        if kt.is_op(";"):                              # ``quantity vol;``
            s.next()
        forward = getattr(d, "forward_quantities", None)
        if forward is None:
            forward = set()
            setattr(d, "forward_quantities", forward)
        forward.add(name)
        return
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
    name = _new_name(r, "method instance").lower
    r.skip_nl()
    if not s.peek().is_word("method"):
        raise r.expected("METHOD methodname after the instance name")
    s.next()
    inst = _method(r, name)
    d.instances[name] = inst
    _options_and_methods(r, None, inst)


def _method(r, name):
    mt = r.name_word("a method name")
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
            # SOAPFILM: G is the gravity constant in an integrand too, as in the constraints'
            # (Reader.formula); the string model's quantities keep their own names
            env = d.env if r.declared_string() else {**d.env, "g": d.gravity}
            cur.compile(d.path, env, r.coords(), {})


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
