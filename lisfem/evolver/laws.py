"""A datafile's PARAMETERs as the scene's parameters: the coefficient laws compiled from the
file's own expressions (:mod:`lisfem.model.parameters`).

Every coefficient whose expression uses PARAMETERs gets a law ``law(p, xp)`` that evaluates
that expression (:func:`lisfem.evolver.expr.compile_node`, JAX-traceable in the parameters):

* ``tension/<interface>``: the edges' TENSION expression (one per interface; an interface
  whose edges have different expressions gets none);
* ``target/<body>``, ``pressure/<body>``, ``density/<body>``: a body's VOLUME, PRESSURE and
  DENSITY; ``gravity``: GRAVITY_CONSTANT (with a dense body);
* ``weights/<constraint>.energy``: a constraint's ENERGY integrand ``e1(x, y; p)`` when it is a
  coefficient times a shape, ``c(p) g(x, y)`` (checked numerically at load, to 1e-12 relative,
  at random points and parameter values): the weight is ``c(p) / c(p0)``, the integrand stays
  the file's at the loaded values ``p0``.

Only coefficients (the energy is linear in them) can be laws. A PARAMETER used anywhere else
(a constraint's FORMULA or CONTENT, a non-separable ENERGY, a BOUNDARY, a named quantity's
integrand, MODULUS or target, a VOLCONST, another constant) is NOT declared: the scene's
``parameters`` hold the exact ones only and ``metadata["interim_parameters"]`` maps each other
PARAMETER to where it is used; :mod:`lisfem.solver.sensitivity` differentiates those by the interim
central difference of the rebuilt file and says so. ``resolution`` (lisfem's edges per
interface, not physics) is never a parameter.
"""

from __future__ import annotations

import numpy as np

from lisfem.evolver.expr import (Formula, Node, array_functions, compile_node, names_in,
                                 to_text)

#: PARAMETERs that are lisfem's controls, not physics
NOT_PHYSICS = ("resolution",)

#: relative tolerance of the numerical check that an ENERGY integrand is c(p) g(x, y)
SEPARABLE_TOL = 1e-12


def _law(node: Node, base: dict):
    """``law(p, xp)``: the constant expression ``node`` with the parameters ``p`` over
    ``base`` (the file's values)."""
    def law(p, xp):
        env = dict(base)
        env.update(p)
        return compile_node(node, xp, array_functions(xp), {}, env)()
    return law


def _ratio_law(node: Node, coordmap: dict, point, base: dict):
    """``law(p, xp) = e(point; p) / e(point; p0)`` for an integrand ``e`` that is c(p) g(x)."""
    denom = float(compile_node(node, np, array_functions(np), coordmap, base)(*point))

    def law(p, xp):
        env = dict(base)
        env.update(p)
        return compile_node(node, xp, array_functions(xp), coordmap, env)(*point) / denom
    return law


def _separable(node: Node, coordmap: dict, base: dict, names) -> tuple | None:
    """A point where ``e(x; p0) != 0`` if ``e(x; p) = c(p) g(x)`` (numerically), else None."""
    rng = np.random.default_rng(12345)
    pts = rng.uniform(0.2, 1.3, size=(7, 2))
    funcs = array_functions(np)

    def ev(env):
        f = compile_node(node, np, funcs, coordmap, env)
        with np.errstate(all="ignore"):
            return np.array([float(f(*pt)) for pt in pts])

    e0 = ev(base)
    if not np.all(np.isfinite(e0)) or np.max(np.abs(e0)) == 0:
        return None
    k = int(np.argmax(np.abs(e0)))
    trials = []
    for n in names:
        v = base[n]
        trials.append({n: v * (1 + 0.037) + 0.011})
    trials.append({n: base[n] * (1 - 0.023) - 0.007 for n in names})
    for t in trials:
        e = ev(dict(base, **t))
        if not np.all(np.isfinite(e)):
            return None
        # c(p) g(x_i) c(p0) g(x_k) == c(p) g(x_k) c(p0) g(x_i)
        lhs, rhs = e * e0[k], e[k] * e0
        if np.max(np.abs(lhs - rhs)) > SEPARABLE_TOL * max(np.max(np.abs(lhs)), 1e-300):
            return None
    return tuple(float(c) for c in pts[k])


def _formulas(obj, seen, depth=0):
    """Every :class:`Formula` reachable from ``obj`` (declarations, dicts, lists)."""
    if depth > 6 or id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, Formula):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _formulas(v, seen, depth + 1)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _formulas(v, seen, depth + 1)
    elif hasattr(obj, "__dict__") and not isinstance(obj, type):
        for v in vars(obj).values():
            yield from _formulas(v, seen, depth + 1)


def parameter_uses(d, not_physics) -> tuple:
    """What both models' law readers start from: ``(base, params, used, refuse, interim)``,
    ``base`` the declarations' numeric values (name -> value), ``params`` the PARAMETERs in the
    order declared but ``not_physics``, ``used(node)`` the PARAMETERs an expression node names,
    ``refuse(names, where)`` recording each such PARAMETER as interim (not exact) with where it
    is used, once, into ``interim`` (name -> where)."""
    base = {k: float(v) for k, v in d.env.items() if isinstance(v, (int, float))
            and not isinstance(v, bool)}
    params = [k for k in d.param_toks if k in base and k not in not_physics]
    pset = set(params)
    interim: dict = {}

    def used(node):
        return names_in(node) & pset if node is not None else set()

    def refuse(names, where):
        for n in sorted(names):
            interim.setdefault(n, where)

    return base, params, used, refuse, interim


def parameter_laws(d, scene) -> tuple:
    """``(parameters, laws, interim)`` of the declarations ``d`` and their built ``scene``:
    the exact PARAMETERs (name -> value), their coefficient laws, and every other PARAMETER
    -> where it is used (why it is not exact)."""
    base, params, used, refuse, interim = parameter_uses(d, NOT_PHYSICS)
    laws = {}
    handled = set()
    # tensions, one expression per interface
    for k, iface in enumerate(scene.interface_names):
        nodes = [e.tension_node for e, i in zip(d.edges, scene.edge_interface) if i == k]
        handled.update(id(n) for n in nodes if n is not None)
        deps = set().union(*(used(n) for n in nodes)) if nodes else set()
        if not deps:
            continue
        texts = {to_text(n) if n is not None else "1" for n in nodes}
        if len(texts) == 1:
            laws[f"tension/{iface}"] = _law(nodes[0], base)
        else:
            refuse(deps, f"the TENSIONs of interface {iface!r} (its edges' expressions differ)")
    has_density = any(b.density for b in d.bodies)
    for b in d.bodies:
        name = b.name or f"body{b.id}"
        for kind, node in b.nodes.items():
            handled.add(id(node))
            if used(node) and (kind != "density" or has_density):
                laws[f"{kind}/{name}"] = _law(node, base)
    if d.gravity_node is not None:
        handled.add(id(d.gravity_node))
        if used(d.gravity_node) and has_density:
            laws["gravity"] = _law(d.gravity_node, base)
    # constraint energies: coefficients when separable
    points = {p.name for p in scene.point_terms}
    energy_formulas = set()
    for c in d.constraints:
        e = c.energy
        if e is None:
            continue
        energy_formulas.add(id(e))
        deps = used(e.node)
        if not deps:
            continue
        name = f"{c.name}.energy"
        if name not in points:
            continue        # no vertex on it: no term
        cmap = e.coordinate_map()
        pt = _separable(e.node, cmap, base, sorted(deps))
        if pt is None:
            refuse(deps, f"the ENERGY integrand of {c.name} (not a coefficient times a shape)")
        else:
            laws[f"weights/{name}"] = _ratio_law(e.node, cmap, pt, base)
    # every other use makes a parameter interim
    for what, node, tok in d.const_nodes:
        if id(node) not in handled and used(node):
            refuse(used(node), f"{what} at line {getattr(tok, 'line', '?')}")
    for f in _formulas((d.constraints, d.boundaries, d.quantities, d.instances), set()):
        if id(f) not in energy_formulas and used(f.node):
            refuse(used(f.node), f"the formula {f.source!r}")
    exact = {n: base[n] for n in params if n not in interim}
    return exact, laws, interim


def kind_metadata(p) -> dict:
    """The problem kinds' metadata from the PARAMETERs ``p`` (the LIS angles in radians), for
    :func:`lisfem.model.parameters.with_parameters`."""
    from lisfem.model.kinds import registered
    meta = {}
    for kind in registered():
        if kind.datafile_parameters is not None:
            meta.update(kind.datafile_parameters({k: float(v) for k, v in p.items()})[0])
    return meta
