"""Semantic checks of a datafile's declarations (:mod:`lisfem.evolver.declarations`): what the
grammar alone cannot say.

* :func:`check_overrides`: every parameter given a value (``--set``) is declared;
* :func:`check_parameters`: the parameters whose meaning lisfem knows (``resolution``, the LIS
  angles) hold valid values (:mod:`lisfem.model.validation`, shared with the Python builders);
* :func:`element_type`: the element the file's model keywords choose;
* :func:`check_boundary_edges`: a boundary edge's two ends are on its boundary (both models);
* :func:`check_values`: the file has edges, every number the expressions produce at load is
  finite, and every body target is reachable (run on the built scene).

Each raises :class:`~lisfem.evolver.errors.FeError` at the declaration that is wrong.
"""

from __future__ import annotations

import math

import numpy as np

from lisfem.model import validation
from lisfem.model.kinds import registered as registered_kinds
from lisfem.evolver.errors import FeError
from lisfem.evolver.reader import UNSUPPORTED_TOP, given


def check_parameters(d):
    """The parameters whose meaning lisfem knows: ``resolution`` (a whole number of edges
    within the memory bound) and those of the problem kinds (``datafile_parameters`` hook of
    :mod:`lisfem.model.kinds`; the LIS angles: degrees, each in (0, 180), the Neumann angles summing
    to 360). Shared with the Python builders (:mod:`lisfem.model.validation`)."""
    env, toks = d.env, d.param_toks

    def fail(name, exc):
        raise FeError(f"parameter {name}{given(name, d.overrides)}: {exc}",
                      toks[name].path or d.path, toks[name].line,
                      toks[name].col) from None

    if "resolution" in env and env["resolution"] != 0:   # 0 or absent: the file's own mesh
        try:
            validation.resolution(env["resolution"], interfaces=max(1, len(
                {e.interface for e in d.edges})))
        except (TypeError, ValueError) as exc:
            fail("resolution", exc)
    elif "resolution" in env and "resolution" in d.overrides:
        fail("resolution", "must be a whole number of edges per interface >= 2, got 0")
    for kind in registered_kinds():     # the problem kinds' PARAMETERs (the LIS angles)
        if kind.datafile_parameters is not None:
            for name, exc in kind.datafile_parameters(env, set(d.overrides))[1]:
                fail(name, exc)


def check_boundary_edges(d):
    """Every edge on a parametric ``BOUNDARY`` has both end vertices on that boundary (their
    positions are the curve's formula at their parameters); else an error at the edge's
    ``boundary`` token naming the edge, the boundary and the vertex."""
    for e in d.edges:
        if e.boundary is None:
            continue
        for end in (e.tail, e.head):
            if d.vertices[end].boundary != e.boundary:
                raise d.error(f"edge {e.id} is on boundary {d.boundaries[e.boundary].key} but "
                              f"its vertex {d.vertices[end].id} is not: expected both end points "
                              f"on the edge's boundary (given by their parameters)",
                              e.boundary_tok or e.tok)


def check_overrides(d):
    unknown = sorted(set(d.overrides) - set(d.env))
    if unknown:
        raise FeError(f"parameter {unknown[0]!r} was given a value but the file declares "
                      f"no such PARAMETER (declared: {sorted(d.env) or 'none'})",
                      d.path, 1, 1)


def check_values(d, scene):
    """Every number the expressions produced at load is finite, and every body target is a
    volume the body can reach (same sign as at load, not zero, not vanishingly small)."""
    from lisfem.model.integrals import body_volumes
    from lisfem.model.terms import call_numpy
    if not d.edges:      # nothing to evolve: every solve (g, the default one) would fail on it
        tok = d.vertices[-1].tok if d.vertices else None
        where = "after the last vertex" if d.vertices else "and no vertices"
        msg = (f"the datafile defines no edges ({where}): lisfem evolves curves, so it needs "
               f"an EDGES section with at least one edge")
        raise d.error(msg, tok) if tok is not None else FeError(msg, d.path, 1, 1)
    for e in d.edges:
        if not math.isfinite(e.tension):
            raise d.error(f"edge {e.id}: tension is {e.tension!r}, expected a "
                          f"finite number", e.tok)
    if not math.isfinite(d.gravity):
        raise FeError(f"GRAVITY_CONSTANT is {d.gravity!r}, expected a finite number",
                      d.path, 1, 1)
    by_name = {f"{c.name}.{w}": (c, w) for c in d.constraints for w in ("energy",
                                                                             "content")}
    for pt in scene.point_terms:
        key = pt.name if pt.body is None else pt.name.rsplit(".", 1)[0]
        if key not in by_name:
            continue
        val = pt.value_at(scene.vertices)
        if not math.isfinite(val):
            c, w = by_name[key]
            idx = np.asarray(pt.vertices, dtype=int)
            vals = np.broadcast_to(call_numpy(pt.func, scene.vertices[idx, 0],
                                              scene.vertices[idx, 1]), idx.shape)
            bad = int(idx[np.flatnonzero(~np.isfinite(vals))[0]]) if \
                not np.all(np.isfinite(vals)) else int(idx[0])
            tok = c.f_tok.get(w, c.tok)
            raise d.error(f"{c.name}: the {w} integrand is "
                          f"{float(np.sum(vals)) if np.all(np.isfinite(vals)) else 'nan'} "
                          f"(not finite) at vertex {d.vertices[bad].id} at load; "
                          f"check the parameters it uses", tok)
    _check_quantities(d, scene)
    vols = body_volumes(scene)
    for b, body in zip(d.bodies, scene.bodies):
        for what in ("density", "pressure"):
            v = getattr(b, what)
            if v is not None and not math.isfinite(v):
                raise d.error(f"body {b.id}: {what} is {v!r}, expected a finite "
                              f"number", b.tok)
        if b.volume is None:
            continue
        t, v0 = float(b.volume), vols[body.name]
        where = f"body {b.id}" + (f" ({b.name})" if b.name else "")
        if not math.isfinite(t):
            raise d.error(f"{where}: volume is {t!r}, expected a finite positive number",
                          b.tok)
        if t == 0:
            raise d.error(f"{where}: volume is 0; a body needs a nonzero volume (remove "
                          f"the body, or give it a volume)", b.tok)
        # content integrands and VOLCONST shift a body's volume by constants: its sign at
        # load says nothing then; for a body bounded by edges only, it is its orientation
        shifted = any(pt.body == body.name for pt in scene.point_terms)
        if math.isfinite(v0) and v0 != 0 and not shifted:
            if t * v0 < 0:
                raise d.error(f"{where}: volume {t:.10g} has the opposite sign of the "
                              f"body's volume at load ({v0:.10g}); expected a "
                              f"{'positive' if v0 > 0 else 'negative'} volume", b.tok)
            if abs(t) < validation.MIN_RELATIVE_VOLUME * abs(v0):
                raise d.error(f"{where}: volume {t:.6g} is too small to resolve: below "
                              f"{validation.MIN_RELATIVE_VOLUME:g} times the volume at "
                              f"load ({v0:.6g})", b.tok)


def element_line(d) -> str | None:
    """The ELEMENT line's element name (lisfem extension; checked against the model's
    elements), None without one."""
    if d.element_tok is None:
        return None
    from lisfem.model.elements import element_names
    name = d.element_tok.value.lower()
    if name not in element_names(d.model):
        raise d.error(f"ELEMENT {d.element_tok.value}: unknown element; expected one of "
                      f"{', '.join(element_names(d.model))}", d.element_tok)
    return name


def element_type(d) -> str:
    """``"arc"`` for SE's circular-arc model (QUADRATIC with ``length_method_name
    "circular_arc_length"``, and ``area_method_name "circular_arc_area"`` when a body needs
    areas), else ``"linear"``."""
    q, m = d.quadratic_tok, d.arc_methods
    if q is None:
        if m:
            t = next(iter(m.values()))
            raise d.error("the circular-arc methods need QUADRATIC (Surface Evolver's "
                           "circular-arc model)", t)
        return "linear"
    if "length_method_name" not in m:
        raise d.error(UNSUPPORTED_TOP["quadratic"] + " is not supported by lisfem", q)
    if d.bodies and "area_method_name" not in m:
        raise d.error("QUADRATIC circular-arc edges bounding a body need area_method_name "
                       "\"circular_arc_area\" (the exact arc areas)", q)
    if d.model != "string":
        raise d.error("circular-arc edges exist in the string model only", q)
    return "arc"


def _check_quantities(d, scene):
    """Every named quantity's terms are finite at load (an integrand such as ``sqrt(x - 2)``
    outside its domain is reported at its METHOD, not left to the solver as a NaN)."""
    if not d.quantities:
        return
    values = [(t.name, t.value(scene)) for t in scene.terms]
    values += [(p.name, p.value_at(scene.vertices)) for p in scene.point_terms]
    specs = scene.metadata.get("quantities", {})
    for sp in specs.values():
        for term in sp.info_terms:
            values.append((term.name, term.value(scene)))
        for vs, w, f in sp.vertex_terms:
            idx = np.asarray(vs, dtype=int)
            values.append((sp.name, float(np.sum(f.numpy(scene.vertices[idx, 0],
                                                          scene.vertices[idx, 1])))))
    for name, val in values:
        q = d.quantities.get(name.split(".", 1)[0])
        if q is None or math.isfinite(val):
            continue
        tok = q.instances[0].tok if q.instances else q.tok
        raise d.error(f"quantity {q.name}: its value is {val!r} (not finite) at load; check "
                      f"the integrand and the parameters it uses", tok)

