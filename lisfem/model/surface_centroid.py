"""A surface body's centroid as a constraint, the distance between two bodies' centroids as a
constraint, and a linear potential on a body: the surface model's terms of issue 34
(:class:`SurfaceCentroid`, :class:`SurfaceCentroidDistance`, :class:`SurfacePotential`),
stored in ``Surface.terms``.

The first moment ``M_k = integral x_k dV`` of a body bounded by oriented facets is, by the
divergence theorem with the field ``(0, 0, x_k z)`` (``k = x, y``) or ``(0, 0, z^2/2)``
(``k = z``), a sum over its facets of ``sign_f integral x_k z n_z dA``: exact on flat facets
(:func:`moment`, degree 2 on the triangle), and the body's open side on the plane ``z = 0``
contributes nothing, as for Surface Evolver's default content field ``(0, 0, z)``. The
centroid is ``C_k = M_k / V`` with ``V`` by that default field (:func:`lisfem.model.facets.
content`, whatever ``symmetric_content`` says: the ratio is then exactly translation
covariant, ``C_k -> C_k + t`` when the body moves by ``t`` along ``k``).

Multipliers are in the pressures' convention (``Solution.pressures`` under the term's name):
``f = dE*/d target``, the force holding the centroid (``f > 0``: raising the target raises the
energy). A drop held on a plane tilted by ``alpha`` (equivalently: gravity tilted, plane
``z = 0``) has ``f = density G V sin(alpha)``: its weight along the slope.

**The distance** (:class:`SurfaceCentroidDistance`) is the Euclidean one, ``d = |C_a - C_b|``,
not a component along an axis: it is invariant under every rigid motion, so it is a function
of the scene's shape alone (a free double bubble keeps all six rigid motions, which the gauge
pins), and its multiplier ``f = dE*/dd`` is the central force along the line of centres
(``f > 0``: pulling the bodies apart raises the energy, they attract). A component would also
hold the rotations that tilt the line of centres, with a curvature ``-f d`` that makes the held
state a saddle wherever ``f < 0``. The row is ``phi(I) = |M_a/V_a - M_b/V_b|`` of the eight
integrals ``I = (M_a, V_a, M_b, V_b)`` (three moments and a volume per body), its first and
second derivatives in ``I`` by JAX (:func:`distance_row`); it is smooth wherever ``d > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lisfem.model.elements import array_module
from lisfem.model.facets import content, normal

__all__ = ["SurfaceCentroid", "SurfaceCentroidDistance", "SurfacePotential", "moment", "AXES",
           "check_terms", "distance_row"]

AXES = ("x", "y", "z")


def moment(p0, p1, p2, axis: int, xp=None):
    """A facet's contribution (sign +1) to ``integral x_axis dV``: ``integral x_axis z n_z dA``
    for ``axis`` 0 or 1, ``integral z^2 / 2 n_z dA`` for 2; on the triangle ``integral f g dA =
    A / 12 (sum f_i g_i + sum f_i sum g_i)`` for linear ``f, g``."""
    xp = xp or array_module(p0, p1, p2)
    nz = normal(p0, p1, p2, xp)[..., 2]
    a = [p[..., axis] for p in (p0, p1, p2)]
    z = [p[..., 2] for p in (p0, p1, p2)]
    s = (a[0] * z[0] + a[1] * z[1] + a[2] * z[2] + (a[0] + a[1] + a[2]) * (z[0] + z[1] + z[2]))
    return s / (24.0 if axis == 2 else 12.0) * nz


def _axis(name, axis):
    if axis not in AXES:
        raise ValueError(f"surface term {name!r}: axis must be one of {AXES}, got {axis!r}")
    return AXES.index(axis)


@dataclass(frozen=True)
class SurfaceCentroid:
    """Hold body ``body``'s centroid coordinate along ``axis`` at ``target`` (a length); its
    multiplier ``f = dE*/d target`` (a force) is reported under ``name`` with the pressures."""

    name: str
    body: str
    axis: str
    target: float

    def __post_init__(self):
        _axis(self.name, self.axis)
        if not np.isfinite(self.target):
            raise ValueError(f"surface centroid {self.name!r}: the target is not finite")

    @property
    def index(self) -> int:
        return AXES.index(self.axis)

    def value(self, surface) -> float:
        """``M / V`` at the surface's coordinates (NumPy)."""
        m, v = moment_and_volume(surface, self.body, self.index)
        return m / v


def distance_row(i, xp=np):
    """``|M_a / V_a - M_b / V_b|`` of ``i = (Mx_a, My_a, Mz_a, V_a, Mx_b, My_b, Mz_b, V_b)``
    (NumPy or JAX): the distance between two bodies' centroids (a length)."""
    d = i[0:3] / i[3] - i[4:7] / i[7]
    return xp.sqrt(xp.sum(d * d))


@dataclass(frozen=True)
class SurfaceCentroidDistance:
    """Hold the distance ``|C_a - C_b|`` between bodies ``body_a``'s and ``body_b``'s
    centroids at ``target`` (a length, > 0); its multiplier ``f = dE*/d target`` (a force,
    energy per length; ``f > 0``: the bodies attract) is reported under ``name`` with the
    pressures."""

    name: str
    body_a: str
    body_b: str
    target: float

    def __post_init__(self):
        if self.body_a == self.body_b:
            raise ValueError(f"surface centroid distance {self.name!r}: needs two distinct "
                             f"bodies, got {self.body_a!r} twice")
        if not np.isfinite(self.target) or not self.target > 0:
            raise ValueError(f"surface centroid distance {self.name!r}: the target must be a "
                             f"finite positive length, got {self.target!r}")

    @property
    def bodies(self) -> tuple:
        return (self.body_a, self.body_b)

    def centroids(self, surface) -> np.ndarray:
        """``(2, 3)``: the two bodies' centroids ``M / V`` at the surface's coordinates."""
        out = np.zeros((2, 3))
        for k, body in enumerate(self.bodies):
            for axis in range(3):
                m, v = moment_and_volume(surface, body, axis)
                out[k, axis] = m / v
        return out

    def value(self, surface) -> float:
        """``|C_a - C_b|`` at the surface's coordinates (NumPy)."""
        c = self.centroids(surface)
        return float(np.linalg.norm(c[0] - c[1]))


@dataclass(frozen=True)
class SurfacePotential:
    """The energy ``weight * integral x_axis dV`` of body ``body`` (energy per length^4 times
    ``weight``): a uniform force field on the body, e.g. gravity's component along a tilted
    plate, ``weight = density G sin(alpha)`` along the downhill direction ``-axis``."""

    name: str
    body: str
    axis: str
    weight: float

    def __post_init__(self):
        _axis(self.name, self.axis)
        if not np.isfinite(self.weight):
            raise ValueError(f"surface potential {self.name!r}: the weight is not finite")

    @property
    def index(self) -> int:
        return AXES.index(self.axis)

    def energy(self, surface) -> float:
        return self.weight * moment_and_volume(surface, self.body, self.index)[0]


def moment_and_volume(surface, body, axis):
    """``(first moment along axis, volume)`` of ``body`` from its signed facets' cones to the
    origin (length^4 and length^3)."""
    b = next(bb for bb in surface.bodies if bb.name == body)
    fv = np.asarray(surface.facet_vertices)[np.asarray(b.facets, dtype=np.int64)]
    p = np.asarray(surface.vertices)[fv]
    s = np.asarray(b.signs, dtype=float)
    m = float(s @ moment(p[:, 0], p[:, 1], p[:, 2], axis, xp=np))
    v = float(s @ content(p[:, 0], p[:, 1], p[:, 2], xp=np))
    return m, v


def check_terms(surface) -> None:
    """Every term names a body of the surface (a named quantity names none); names are unique
    and not a body's."""
    from lisfem.model.surface_quantities import SurfaceQuantity
    names = [b.name for b in surface.bodies]
    seen = set()
    for t in surface.terms:
        if not isinstance(t, (SurfaceCentroid, SurfaceCentroidDistance, SurfacePotential,
                              SurfaceQuantity)):
            raise TypeError(f"surface terms must be SurfaceCentroid, SurfaceCentroidDistance, "
                            f"SurfacePotential or SurfaceQuantity, got {type(t).__name__}")
        bodies = () if isinstance(t, SurfaceQuantity) else getattr(
            t, "bodies", (getattr(t, "body", None),))
        for body in bodies:
            if body not in names:
                raise ValueError(f"surface term {t.name!r} refers to unknown body {body!r}; "
                                 f"the surface's are {names}")
        if t.name in seen or t.name in names:
            raise ValueError(f"surface term name {t.name!r} is used twice (or is a body's)")
        seen.add(t.name)
