"""A scene's energy and body volumes at its coordinates, in NumPy (no JAX, no compilation).

The element formulas are :mod:`lisfem.elements`' (``xp=numpy``, all edges at once), the same
code the assembly's JAX kernels trace, so these numbers are the solver's up to the order of the
sums. Used where compiling kernels is not worth it: the reader (the volume at load of a
prescribed-pressure body) and ``lisfem check`` (signed volumes at load, as the Surface Evolver
manual advises: "Always check a new datafile when you load it to be sure the integrals come out
right").

energy  = sum tension * measure + sum point energies + generic energy terms
          + g * sum over bodies of density * integral y dV    (the elements' ``moment``)
          - sum over prescribed-pressure bodies of P * volume
volume  = sum over a body's signed edges of the elements' ``content`` + its content point terms
"""

from __future__ import annotations

import numpy as np

from lisfem.elements import element_for


def _call(func, x, y):
    f = getattr(func, "numpy", None)       # a datafile formula's NumPy version
    with np.errstate(all="ignore"):
        return np.asarray(f(x, y) if f is not None else func(x, y), dtype=float)


def point_term_value(pt, vertices) -> float:
    """``sum_i weights[i] * func(x_i, y_i)`` of a :class:`~lisfem.scene.PointTerm`."""
    idx = np.asarray(pt.vertices, dtype=int)
    if idx.size == 0:
        return 0.0
    x, y = vertices[idx, 0], vertices[idx, 1]
    vals = np.broadcast_to(_call(pt.func, x, y), idx.shape)
    return float(np.dot(np.asarray(pt.weights, dtype=float), vals))


def _element(scene):
    return element_for(scene.model, scene.element)


def _ends(scene, e):
    """The element functions' edge arguments: end points, and the edges' dofs if curved."""
    V = scene.vertices
    out = (V[scene.edges[e, 0]], V[scene.edges[e, 1]])
    return out + ((scene.edge_dofs[e],) if scene.n_edge_dofs else ())


def _body_edges(scene, b):
    e = np.asarray(b.edges, dtype=int)
    return _ends(scene, e), np.asarray(b.signs, dtype=float)


def term_value(term, scene) -> float:
    """A generic term's value (:mod:`lisfem.terms`): ``sum`` over edges of its element value
    times its modulus on that edge."""
    w = term.edge_weights(scene)
    if not np.any(w):
        return 0.0
    args = _ends(scene, np.arange(scene.n_edges))
    with np.errstate(all="ignore"):
        vals = term.element_value(*(args if len(args) == 3 else args + (None,)), xp=np)
    return float(np.dot(w, np.asarray(vals, dtype=float)))


def body_volumes(scene) -> dict:
    """Body name -> signed volume (area in 2D), content point terms included; constraint
    point terms and constraint terms (by name) -> their values."""
    el = _element(scene)
    out = {}
    for b in scene.bodies:
        args, s = _body_edges(scene, b)
        total = float(np.dot(s, el.content(*args))) if len(s) else 0.0
        out[b.name] = total + sum(point_term_value(pt, scene.vertices)
                                  for pt in scene.point_terms if pt.body == b.name)
    for pt in scene.point_terms:
        if pt.target is not None:
            out[pt.name] = point_term_value(pt, scene.vertices)
    for term in scene.terms:
        if term.role == "constraint":
            out[term.name] = term_value(term, scene)
    return out


def energy(scene) -> float:
    """The total energy the solver minimises, at the scene's coordinates."""
    el = _element(scene)
    V = scene.vertices
    e = float(np.dot(scene.tensions, el.measure(*_ends(scene, np.arange(scene.n_edges)))))
    e += sum(point_term_value(pt, V) for pt in scene.point_terms
             if pt.body is None and pt.target is None)
    e += sum(term_value(t, scene) for t in scene.terms if t.role == "energy")
    if scene.gravity:
        for b in scene.bodies:
            if b.density and len(b.edges):
                args, s = _body_edges(scene, b)
                e += scene.gravity * b.density * float(np.dot(s, el.moment(*args)))
    if any(b.pressure is not None for b in scene.bodies):   # prescribed pressure: -P V
        vols = body_volumes(scene)
        e -= sum(b.pressure * vols[b.name] for b in scene.bodies if b.pressure is not None)
    return e
