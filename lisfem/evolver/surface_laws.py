"""A SOAPFILM file's PARAMETERs as the surface's parameters: the coefficient laws compiled from
the file's own expressions (:mod:`lisfem.model.surface_parameters`; the surface model's
counterpart of :mod:`lisfem.evolver.laws`).

Every coefficient whose expression uses PARAMETERs gets a law that evaluates that expression
(:func:`lisfem.evolver.expr.compile_node`, JAX-traceable in the parameters, so exact
sensitivities differentiate it by ``jax.jvp``):

* ``tension/surface``: the faces' TENSION expression (all faces must have the same one: a
  file's surface is one interface; faces of different expressions get none);
* ``target/<body>``, ``pressure/<body>``, ``density/<body>``: a body's VOLUME, PRESSURE and
  DENSITY; ``gravity``: GRAVITY_CONSTANT (with a dense body);
* ``energy/<constraint>``: a constraint's ENERGY integrand ``(e1, e2, e3)(x, y, z; p)``, any
  expression of the coordinates and the parameters (``G`` in it: the gravity constant, its
  own law's value when GRAVITY_CONSTANT uses a PARAMETER).

A PARAMETER used anywhere else (a constraint's FORMULA or CONTENT, a BOUNDARY, a vertex's
coordinates, a VOLCONST, GAP_CONSTANT or any other constant, faces of different TENSION
expressions) is NOT declared: ``Surface.parameters`` holds the exact ones only and
``metadata["interim_parameters"]`` maps each other PARAMETER to where it is used (``lisfem run
--sensitivity`` differences the re-read file for those and says so). ``resolution`` is never
a parameter.
"""

from __future__ import annotations

from lisfem.evolver.expr import array_functions, compile_node, names_in, to_text
from lisfem.evolver.laws import parameter_uses

__all__ = ["surface_parameter_laws", "EnergyLaw", "without_gravity"]

_COORDS = {"x": 0, "x1": 0, "y": 1, "x2": 1, "z": 2, "x3": 2}

#: PARAMETERs that are lisfem's controls, not physics
NOT_PHYSICS = ("resolution",)


class ConstantLaw:
    """``law(p, xp)``: a constant expression with the parameters ``p`` over ``base`` (the
    file's values)."""

    def __init__(self, node, base: dict):
        self.node, self.base = node, dict(base)

    def __call__(self, p, xp):
        env = dict(self.base)
        env.update(p)
        return compile_node(self.node, xp, array_functions(xp), {}, env)()

    def __repr__(self):
        return f"ConstantLaw({to_text(self.node)!r})"


class EnergyLaw:
    """``law(p, x, y, z, xp) -> (e1, e2, e3)``: a constraint's ENERGY components (None: 0) at
    the parameters ``p`` over ``base``; ``G`` is ``gravity`` (a number, or a
    :class:`ConstantLaw` of the parameters)."""

    def __init__(self, components, base: dict, gravity):
        self.components, self.base, self.gravity = tuple(components), dict(base), gravity

    def __call__(self, p, x, y, z, xp):
        env = dict(self.base)
        env.update(p)
        env["g"] = self.gravity(p, xp) if callable(self.gravity) else self.gravity
        funcs = array_functions(xp)
        return tuple(0.0 * x if n is None else
                     compile_node(n, xp, funcs, _COORDS, env)(x, y, z) + 0.0 * x
                     for n in self.components)

    def with_gravity(self, g: float) -> "EnergyLaw":
        """The same integrand with ``G`` fixed at ``g`` (``gravity off``)."""
        return EnergyLaw(self.components, self.base, float(g))

    def __repr__(self):
        return ("EnergyLaw(" + ", ".join("0" if n is None else to_text(n)
                                         for n in self.components) + ")")


def without_gravity(laws: dict) -> dict:
    """The laws after ``gravity off``: no gravity law, ``G`` = 0 in the ENERGY integrands."""
    return {a: (law.with_gravity(0.0) if isinstance(law, EnergyLaw) else law)
            for a, law in laws.items() if a != "gravity"}


def surface_parameter_laws(d, interface: str = "surface") -> tuple:
    """``(parameters, laws, interim)`` of a SOAPFILM file's declarations ``d`` (after the
    faces' split): the exact PARAMETERs (name -> value), their coefficient laws
    (:mod:`lisfem.model.surface_parameters` addresses), and every other PARAMETER -> where it
    is used (why it is not exact)."""
    base, params, used, refuse, interim = parameter_uses(d, NOT_PHYSICS)
    pset = set(params)
    laws, handled = {}, set()
    nodes = [getattr(f, "tension_node", None) for f in d.faces]
    handled.update(id(n) for n in nodes if n is not None)
    deps = set().union(*(used(n) for n in nodes)) if nodes else set()
    if deps:
        texts = {to_text(n) if n is not None else "1" for n in nodes}
        if len(texts) == 1:
            laws[f"tension/{interface}"] = ConstantLaw(nodes[0], base)
        else:
            refuse(deps, "the faces' TENSIONs (their expressions differ)")
    has_density = any(b.density for b in d.bodies)
    for b in d.bodies:
        name = b.name or f"body{b.id}"
        for kind, node in b.nodes.items():
            handled.add(id(node))
            if not used(node):
                continue
            if kind == "density" and not has_density:
                continue              # a density 0 at every value used: no gravity energy
            if kind == "target" and b.pressure is not None:
                refuse(used(node), f"the VOLUME of body {name} (it has a prescribed PRESSURE)")
                continue
            laws[f"{kind}/{name}"] = ConstantLaw(node, base)
    gravity = float(d.gravity)
    g_deps = used(d.gravity_node)
    if d.gravity_node is not None:
        handled.add(id(d.gravity_node))
        if g_deps:
            gravity = ConstantLaw(d.gravity_node, base)
            laws["gravity"] = gravity

    def used_g(node):           # G in an expression is the gravity constant
        return used(node) | (g_deps if node is not None and "g" in names_in(node) else set())

    for c in d.constraints:
        comps = c.components.get("energy") or {}
        cn = [comps[k][0] if k in comps else None for k in (1, 2, 3)]
        e_deps = set().union(*(used_g(n) for n in cn if n is not None)) if comps else set()
        if e_deps:
            laws[f"energy/{c.key}"] = EnergyLaw(cn, base, gravity)
        refuse(used_g(c.nodes["formula"][0]), f"the FORMULA of constraint {c.key}")
        for k, (n, _) in (c.components.get("content") or {}).items():
            refuse(used_g(n), f"the CONTENT integrand c{k} of constraint {c.key}")
    for b in d.boundaries:
        for f in (b.x, b.y, b.z):
            if f is not None:
                refuse(used(f.node), f"the formula of BOUNDARY {b.key}")
    for inst in _quantity_instances(d):       # a named quantity's integrands: re-read, differenced
        line = getattr(inst.tok, "line", "?")
        for node, what in inst.nodes.values():
            where = f"QUANTITY {inst.quantity}" if inst.quantity else f"METHOD_INSTANCE {inst.name}"
            refuse(used_g(node), f"the {what} of {where} at line {line}")
    for what, node, tok in d.const_nodes:
        if id(node) not in handled and used(node):
            refuse(used(node), f"{what} at line {getattr(tok, 'line', '?')}")
    while True:      # a law that uses an interim PARAMETER makes all its PARAMETERs interim
        mixed = [a for a, law in laws.items() if _law_names(law) & set(interim)]
        if not mixed:
            break
        for a in mixed:
            refuse(_law_names(laws.pop(a)) & pset, f"the law {a} (with an interim PARAMETER)")
    exact = {n: base[n] for n in d.param_toks if n in pset and n not in interim}
    return exact, laws, interim


def _quantity_instances(d) -> list:
    """Every method instance of the file's named quantities, once (inside a QUANTITY or a
    METHOD_INSTANCE)."""
    out, seen = [], set()
    for q in getattr(d, "quantities", {}).values():
        for inst in getattr(q, "instances", ()):
            if id(inst) not in seen:
                seen.add(id(inst))
                out.append(inst)
    for inst in getattr(d, "instances", {}).values():
        if id(inst) not in seen and hasattr(inst, "nodes"):
            seen.add(id(inst))
            out.append(inst)
    return out


def _law_names(law) -> set:
    nodes = ([law.node] if isinstance(law, ConstantLaw)
             else [n for n in law.components if n is not None])
    out = set().union(*(names_in(n) for n in nodes)) if nodes else set()
    if isinstance(law, EnergyLaw) and isinstance(law.gravity, ConstantLaw) and "g" in out:
        out |= names_in(law.gravity.node)
    return out
