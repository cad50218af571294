"""The double bubble in 3D with its centroid distance held: a scene where the force between two
bodies is not zero and the free state is exact (issue 34, the 3D force-derivative check).

Two bubbles ``"a"`` and ``"b"`` of equal volume ``V`` share a wall (facets on both bodies, with
opposite signs); the wall and the two outer films meet along a triple line (edges on three
facets), every film of tension ``tension``. :class:`~lisfem.model.surface_centroid.
SurfaceCentroidDistance` ``"d"`` holds the distance between the bubbles' centroids; its
multiplier is ``f = dE*/dd`` (energy per length; ``f > 0``: pulling the bubbles apart raises
the energy). Why this scene: it is closed (no substrate, no boundary), so its rigid motions are
all symmetries and the distance is the only thing held; its free state is the standard double
bubble, exact (:func:`exact`); away from it the shape is not known in closed form, but the
force is checked as the derivative of the converged energy.

**The exact free state** (equal volumes): three spherical caps of radii ``R``, ``R`` and
``infinity`` (the wall is flat) meeting at 120 degrees; the spheres' centres are ``R`` apart,
each ``R/2`` from the wall. Each bubble is a ball of radius ``R`` less the cap of height
``R/2`` beyond the wall: ``V = 9 pi R^3 / 8``; the area is two caps ``3 pi R^2`` each and the
wall disc ``3 pi R^2 / 4``, ``E = 27 pi R^2 tension / 4``; each pressure is ``2 tension / R``;
each centroid is ``5 R / 8`` from the wall (the ball's centroid at ``R/2``, volume ``4 pi
R^3/3``, less the cap's at ``7 R / 40`` on the other side, volume ``5 pi R^3 / 24``), so the
free distance is ``d0 = 5 R / 4`` and the force there is 0.

The start is two of Surface Evolver's crude cubes side by side (each square face cut into 4
triangles about its centre; the shared square is the wall): 44 facets; ``resolution`` 1->4
refinements follow the coarse solve in :func:`lisfem.minimize` (``metadata["refinements"]``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from lisfem.model.surface import Surface, SurfaceBody
from lisfem.model.surface_centroid import SurfaceCentroidDistance

__all__ = ["double_bubble", "exact", "with_separation"]


def exact(volume: float = 1.0, tension: float = 1.0) -> dict:
    """The free equal double bubble of volume ``volume`` per bubble: ``radius`` ``R`` (length),
    ``energy`` (the total film area times ``tension``), ``pressure`` (of each bubble,
    ``2 tension / R``), ``separation`` (the distance between the centroids, ``5 R / 4``) and
    ``force`` (0)."""
    R = (8.0 * volume / (9.0 * math.pi)) ** (1.0 / 3.0)
    return dict(radius=R, energy=27.0 * math.pi * R * R * tension / 4.0,
                pressure=2.0 * tension / R, separation=1.25 * R, force=0.0)


def _start(side: float):
    """Vertices and outward triangles of the two cubes ``[-side, side] x [-side/2, side/2]^2``
    (each square cut into 4 about its centre), the facets of the left and right bubble and of
    the wall ``x = 0`` (oriented ``+x``)."""
    h = 0.5 * side
    corners = [(x, y, z) for x in (-side, 0.0, side) for y in (-h, h) for z in (-h, h)]
    v = [np.array(c) for c in corners]
    index = {c: i for i, c in enumerate(corners)}
    tri, groups = [], {"a": [], "b": [], "wall": []}

    def square(cs, outward, group):
        loop = [index[c] for c in cs]
        centre = np.mean([v[i] for i in loop], axis=0)
        p = [v[i] for i in loop]
        if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), outward) < 0:
            loop = loop[::-1]
        c = len(v)
        v.append(centre)
        for k in range(4):
            groups[group].append(len(tri))
            tri.append((loop[k], loop[(k + 1) % 4], c))

    for group, (x0, x1) in (("a", (-side, 0.0)), ("b", (0.0, side))):
        xo = x0 if group == "a" else x1                 # the outer end face
        square([(xo, -h, -h), (xo, h, -h), (xo, h, h), (xo, -h, h)],
               np.array([np.sign(xo), 0.0, 0.0]), group)
        for axis in (1, 2):
            for s in (-h, h):
                cs = []
                for xx, t in ((x0, -h), (x1, -h), (x1, h), (x0, h)):
                    c = [xx, 0.0, 0.0]
                    c[axis], c[3 - axis] = s, t
                    cs.append(tuple(c))
                n = np.zeros(3)
                n[axis] = np.sign(s)
                square(cs, n, group)
    square([(0.0, -h, -h), (0.0, h, -h), (0.0, h, h), (0.0, -h, h)],
           np.array([1.0, 0.0, 0.0]), "wall")
    return np.array(v), np.array(tri, dtype=np.int64), groups


def double_bubble(volume: float = 1.0, tension: float = 1.0, resolution: int = 2,
                  separation: float | None = None, volume_b: float | None = None) -> Surface:
    """Two bubbles ``"a"`` (``x < 0``) and ``"b"`` of volume ``volume`` each sharing a wall,
    every film of tension ``tension`` (energy per area), the distance between their centroids
    held at ``separation`` (a length; default the exact free one, :func:`exact`) by the term
    ``"d"``. ``resolution``: the 1->4 refinements of :func:`lisfem.minimize` after the coarse
    solve (44 facets; then 176, 704, 2,816)."""
    volume_b = volume if volume_b is None else volume_b
    for name, value in (("volume", volume), ("volume_b", volume_b), ("tension", tension)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"double_bubble: {name} must be a finite positive number, "
                             f"got {value!r}")
    if isinstance(resolution, bool) or int(resolution) != resolution or resolution < 0:
        raise ValueError(f"double_bubble: resolution must be an integer >= 0, got "
                         f"{resolution!r}")
    d = exact(volume, tension)["separation"] if separation is None else separation
    v, tri, g = _start(volume ** (1.0 / 3.0))
    bodies = (SurfaceBody("a", tuple(g["a"] + g["wall"]), (1,) * (len(g["a"]) + len(g["wall"])),
                          target=volume),
              SurfaceBody("b", tuple(g["b"] + g["wall"]), (1,) * len(g["b"])
                          + (-1,) * len(g["wall"]), target=volume_b))
    return Surface.from_triangles(
        v, tri, bodies=bodies, facet_tension=float(tension),
        terms=(SurfaceCentroidDistance("d", "a", "b", float(d)),),
        metadata=dict(kind="double_bubble", volume=volume, tension=tension,
                      refinements=int(resolution)))


def with_separation(surface: Surface, separation: float) -> Surface:
    """``surface`` (a double bubble, e.g. a converged one) with the distance ``"d"`` held at
    ``separation`` instead."""
    terms = tuple(replace(t, target=float(separation)) if t.name == "d" else t
                  for t in surface.terms)
    if terms == surface.terms and not any(t.name == "d" for t in surface.terms):
        raise ValueError("with_separation: the surface has no centroid distance 'd'")
    return replace(surface, terms=terms)
