"""A surface body's centroid as a constraint, and a linear potential on a body: the surface
model's terms of issue 34 (:class:`SurfaceCentroid`, :class:`SurfacePotential`), stored in
``Surface.terms``.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lisfem.model.elements import array_module
from lisfem.model.facets import content, normal

__all__ = ["SurfaceCentroid", "SurfacePotential", "moment", "AXES", "check_terms"]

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
        m, v = _moment_and_volume(surface, self.body, self.index)
        return m / v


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
        return self.weight * _moment_and_volume(surface, self.body, self.index)[0]


def _moment_and_volume(surface, body, axis):
    b = next(bb for bb in surface.bodies if bb.name == body)
    fv = np.asarray(surface.facet_vertices)[np.asarray(b.facets, dtype=np.int64)]
    p = np.asarray(surface.vertices)[fv]
    s = np.asarray(b.signs, dtype=float)
    m = float(s @ moment(p[:, 0], p[:, 1], p[:, 2], axis, xp=np))
    v = float(s @ content(p[:, 0], p[:, 1], p[:, 2], xp=np))
    return m, v


def check_terms(surface) -> None:
    """Every term names a body of the surface; names are unique and not a body's."""
    names = [b.name for b in surface.bodies]
    seen = set()
    for t in surface.terms:
        if not isinstance(t, (SurfaceCentroid, SurfacePotential)):
            raise TypeError(f"surface terms must be SurfaceCentroid or SurfacePotential, got "
                            f"{type(t).__name__}")
        if t.body not in names:
            raise ValueError(f"surface term {t.name!r} refers to unknown body {t.body!r}; the "
                             f"surface's are {names}")
        if t.name in seen or t.name in names:
            raise ValueError(f"surface term name {t.name!r} is used twice (or is a body's)")
        seen.add(t.name)
