"""The flat facet element: per-facet and per-edge integrands of the surface model, one source
for NumPy and JAX.

As :mod:`lisfem.model.elements` is for edges, the formulas take the array module ``xp``
(``numpy`` or ``jax.numpy``; default: :func:`~lisfem.model.elements.array_module` of the
inputs) and points whose last axis is the coordinate ``(x, y, z)``: one facet ``(3,)`` each in a
kernel, or ``(F, 3)`` for all facets at once with NumPy. A facet is ``p0, p1, p2`` in loop
order; its normal ``(p1 - p0) x (p2 - p0)`` follows the right-hand rule (conventions:
:mod:`lisfem.model.surface`).

All facet integrals are exact for flat facets (the integrands are polynomials of degree at most
2 on the triangle). Edge integrals ``integral w . dl`` of a user's vector field use
Gauss-Legendre quadrature of a stated number of points (exact for polynomial ``w`` of degree
``2 n - 1``).
"""

from __future__ import annotations

import numpy as np

from lisfem.model.elements import array_module

#: the surface model's element names (``element=`` of its builders): flat facets only so far
ELEMENT_NAMES = ("linear",)


def _cross(a, b, xp):
    return xp.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def normal(p0, p1, p2, xp=None):
    """Area-weighted normal ``(p1 - p0) x (p2 - p0) / 2`` (its length is the area)."""
    xp = xp or array_module(p0, p1, p2)
    return 0.5 * _cross(p1 - p0, p2 - p0, xp)


def area(p0, p1, p2, xp=None):
    """Facet area (what a unit facet tension multiplies)."""
    xp = xp or array_module(p0, p1, p2)
    n = normal(p0, p1, p2, xp)
    return xp.sqrt(n[..., 0] * n[..., 0] + n[..., 1] * n[..., 1] + n[..., 2] * n[..., 2])


def content(p0, p1, p2, xp=None):
    """Volume contribution with sign +1, Surface Evolver's default field: ``integral z n_z dA``
    = mean ``z`` times the signed area projected on the xy plane."""
    xp = xp or array_module(p0, p1, p2)
    n = normal(p0, p1, p2, xp)
    return (p0[..., 2] + p1[..., 2] + p2[..., 2]) / 3.0 * n[..., 2]


def symmetric_content(p0, p1, p2, xp=None):
    """Volume contribution with the field ``(x, y, z)/3``: the signed volume of the tetrahedron
    ``(0, p0, p1, p2)``, ``p0 . (p1 x p2) / 6``."""
    xp = xp or array_module(p0, p1, p2)
    c = _cross(p1, p2, xp)
    return (p0[..., 0] * c[..., 0] + p0[..., 1] * c[..., 1] + p0[..., 2] * c[..., 2]) / 6.0


def moment(p0, p1, p2, xp=None):
    """Contribution to ``integral z dV`` (gravity) with sign +1: ``integral z^2/2 n_z dA``.

    On the triangle ``integral z^2 dA = A/6 (z0^2 + z1^2 + z2^2 + z0 z1 + z1 z2 + z2 z0)``.
    """
    xp = xp or array_module(p0, p1, p2)
    n = normal(p0, p1, p2, xp)
    z0, z1, z2 = p0[..., 2], p1[..., 2], p2[..., 2]
    return (z0 * z0 + z1 * z1 + z2 * z2 + z0 * z1 + z1 * z2 + z2 * z0) / 12.0 * n[..., 2]


def gauss_legendre(n: int):
    """Nodes on [0, 1] and weights (summing to 1) of the n-point Gauss-Legendre rule."""
    t, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (t + 1.0), 0.5 * w


def edge_vector_integral(field, q0, q1, points: int = 4, xp=None):
    """``integral w . dl`` along the straight edge ``q0 -> q1`` of ``field(x, y, z, xp) ->
    (w1, w2, w3)`` by ``points``-point Gauss-Legendre (exact for polynomial ``w`` of degree up
    to ``2 points - 1``)."""
    xp = xp or array_module(q0, q1)
    nodes, weights = gauss_legendre(points)
    d = q1 - q0
    total = 0.0
    for t, w in zip(nodes.tolist(), weights.tolist()):
        p = q0 + t * d
        f = field(p[..., 0], p[..., 1], p[..., 2], xp)
        total = total + w * (f[0] * d[..., 0] + f[1] * d[..., 1] + f[2] * d[..., 2])
    return total
