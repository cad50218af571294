"""Plain-NumPy evaluation of a scene's energy and body volumes (no JAX).

Used by ``lisfem check``-style reporting (signed volumes at load, as the SE manual advises:
"Always check a new datafile when you load it to be sure the integrals come out right") and by
the tests that compare a loaded scene with the numbers Surface Evolver prints on load.

Formulas (string model, Surface Evolver's conventions):
    energy  = sum tension * length + sum point energies
              + G * sum_bodies density * integral y dA      (integral y dA = sum -(y0^2+y0 y1+y1^2)/6 dx)
              - sum over prescribed-pressure bodies of P * volume
    volume  = sum over signed edges of -(y0 + y1)/2 * (x1 - x0)   (SE edge_area: -integral y dx)
              + content point terms
Axisymmetric ((r, z), axis r = 0): area = pi (r0 + r1) * length; volume = -integral 2 pi r z dr
(exact for straight edges: -2 pi dr (r0 z0/3 + r0 z1/6 + r1 z0/6 + r1 z1/3)).
"""

from __future__ import annotations

import numpy as np


def _call(func, x, y):
    f = getattr(func, "numpy", None)
    with np.errstate(all="ignore"):
        return np.asarray(f(x, y) if f is not None else func(x, y), dtype=float)


def point_term_value(pt, vertices) -> float:
    idx = np.asarray(pt.vertices, dtype=int)
    if idx.size == 0:
        return 0.0
    x, y = vertices[idx, 0], vertices[idx, 1]
    vals = np.broadcast_to(_call(pt.func, x, y), idx.shape)
    return float(np.dot(np.asarray(pt.weights, dtype=float), vals))


def body_volumes(scene) -> dict:
    v = scene.vertices
    out = {}
    for b in scene.bodies:
        e = np.asarray(b.edges, dtype=int)
        s = np.asarray(b.signs, dtype=float)
        if e.size:
            p0, p1 = v[scene.edges[e, 0]], v[scene.edges[e, 1]]
            if scene.model == "string":
                vol = -(p0[:, 1] + p1[:, 1]) / 2 * (p1[:, 0] - p0[:, 0])
            else:
                r0, z0, r1, z1 = p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1]
                vol = -2 * np.pi * (r1 - r0) * (r0 * z0 / 3 + r0 * z1 / 6 + r1 * z0 / 6
                                                + r1 * z1 / 3)
            total = float(np.dot(s, vol))
        else:
            total = 0.0
        for pt in scene.point_terms:
            if pt.body == b.name:
                total += point_term_value(pt, v)
        out[b.name] = total
    return out


def energy(scene) -> float:
    v = scene.vertices
    p0, p1 = v[scene.edges[:, 0]], v[scene.edges[:, 1]]
    length = np.hypot(*(p1 - p0).T) if len(scene.edges) else np.zeros(0)
    if scene.model == "string":
        e = float(np.dot(scene.tensions, length))
    else:
        e = float(np.dot(scene.tensions, np.pi * (p0[:, 0] + p1[:, 0]) * length))
    for pt in scene.point_terms:
        if pt.body is None:
            e += point_term_value(pt, v)
    if scene.gravity:
        for b in scene.bodies:
            if not b.density:
                continue
            idx = np.asarray(b.edges, dtype=int)
            s = np.asarray(b.signs, dtype=float)
            a0, a1 = v[scene.edges[idx, 0]], v[scene.edges[idx, 1]]
            x0, y0, x1, y1 = a0[:, 0], a0[:, 1], a1[:, 0], a1[:, 1]
            if scene.model == "string":
                m = -(y0 * y0 + y0 * y1 + y1 * y1) / 6 * (x1 - x0)
            else:   # integral z dV = -integral pi r z^2 dr, Simpson is exact for this cubic
                rm, zm = (x0 + x1) / 2, (y0 + y1) / 2
                m = -np.pi * (x1 - x0) * (x0 * y0 ** 2 + 4 * rm * zm ** 2 + x1 * y1 ** 2) / 6
            e += scene.gravity * b.density * float(np.dot(s, m))
    if any(b.pressure is not None for b in scene.bodies):   # prescribed pressure: -P V
        vols = body_volumes(scene)
        e -= sum(b.pressure * vols[b.name] for b in scene.bodies if b.pressure is not None)
    return e
