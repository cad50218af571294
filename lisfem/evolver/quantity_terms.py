"""What Surface Evolver's named quantities (:mod:`lisfem.evolver.quantities`) become in a
:class:`~lisfem.model.scene.Scene`, and their values and report.

:func:`build` adds the declared quantities to the scene's pieces (tensions, bodies, point terms,
edge-integral terms, edge attributes holding each edge's attachment and orientation); each
quantity is described by a :class:`QuantitySpec` (in ``Scene.metadata["quantities"]``) from which
:func:`quantity_values` evaluates it on any scene the mesh operations made of it (NumPy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lisfem.evolver.expr import compile_formula
from lisfem.evolver.quantities import DEFAULT_INTEGRAL_ORDER_1D, INTEGRALS, METHODS, ORIENTABLE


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
    JAX arrays; :meth:`numpy` with NumPy ones (:class:`lisfem.model.terms.EdgeIntegral` uses it).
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
    """:class:`lisfem.model.terms.EdgeIntegral` whose per-edge weights are ``modulus`` times the
    scene's edge attribute ``weight_key`` (the datafile's attachments with their orientation,
    inherited by the edges mesh operations create). Defined on first use (imports the core)."""
    global AttachedEdgeIntegral
    if AttachedEdgeIntegral is not None:
        return AttachedEdgeIntegral
    from lisfem.model.terms import EdgeIntegral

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
    from lisfem.model.builtin_terms import Body, PointTerm
    if not d.quantities and not d.instances:
        return {}
    if d.model != "string" or d.quadratic_tok is not None:
        tok = next(iter(d.quantities.values()), None) or next(iter(d.instances.values()))
        raise d.error("named quantities are supported in the linear string model only "
                      "(not with AXISYMMETRIC or QUADRATIC)", tok.tok)
    check_attachments(d)
    for inst in [i for q in d.quantities.values() for i in q.instances] + list(
            d.instances.values()):
        if inst.element == "facet":
            raise d.error(f"METHOD {inst.method} integrates over facets: it needs the SOAPFILM "
                          f"model (a surface), not a string-model file", inst.tok)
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
                if inst.modulus != 1:
                    raise d.error(f"quantity {q.name}: MODULUS {inst.modulus:g} on an edge_area "
                                  f"method is not supported by lisfem (give the quantity the "
                                  f"modulus)", inst.tok)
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
                    # without the quantity's modulus: a body holds value / modulus
                    vterms.append((vs, tuple(inst.modulus * on[i] for i in vs), f))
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
    from lisfem.evolver.expr import Num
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
    from lisfem.model.integrals import body_volumes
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
                value += pt.value_at(V)
        by_name = {t.name: t for t in scene.terms}
        for tn in sp.terms:
            value += by_name[tn].value(scene)
        for term in sp.info_terms:
            value += term.value(scene)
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
    """The summary lines of :func:`reported_quantities` (empty without quantities): values and
    targets to :data:`lisfem.model.numfmt.DEFAULT_DIGITS`, a pressure with its estimated error to the
    digits it has (:mod:`lisfem.model.numfmt`)."""
    from lisfem.model import numfmt
    if not quantities:
        return []
    L = [f"  {'quantity':<12}  {'kind':>9}  {'value':>16}  {'target':>16}  pressure"]
    for name, q in quantities.items():
        tgt = numfmt.plain(q["target"]) if q["target"] is not None else "-"
        err = q.get("pressure_error")
        if q["pressure"] is None:
            prs = "-"
        elif err is None:
            prs = numfmt.plain(q["pressure"])
        else:
            prs = numfmt.with_error(q["pressure"], err)
        L.append(f"  {name:<12}  {q['kind']:>9}  {numfmt.plain(q['value']):>16}  {tgt:>16}  {prs}")
    return L
