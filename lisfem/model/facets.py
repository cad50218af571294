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

    def tangential(x, y, z, d):
        f = field(x, y, z, xp)
        return f[0] * d[..., 0] + f[1] * d[..., 1] + f[2] * d[..., 2]

    return _gauss_along_edge(tangential, q0, q1, points)


def _gauss_along_edge(g, q0, q1, points: int):
    """``sum_i w_i g(x_i, y_i, z_i, d)`` over the ``points``-point Gauss-Legendre rule on the
    straight edge ``q0 -> q1`` (``d = q1 - q0``; weights summing to 1): the edge integrals'
    common loop."""
    nodes, weights = gauss_legendre(points)
    d = q1 - q0
    total = 0.0
    for t, w in zip(nodes.tolist(), weights.tolist()):
        p = q0 + t * d
        total = total + w * g(p[..., 0], p[..., 1], p[..., 2], d)
    return total


def triangle_rule(order: int):
    """Barycentric points ``(k, 3)`` and weights ``(k,)`` (summing to 1) of a cubature rule on
    the triangle exact for polynomials of degree ``order``: the conical (Stroud) product of two
    ``n``-point Gauss-Legendre rules, ``n = ceil((order + 2) / 2)``, through the collapsed map
    ``(u, v) -> (1 - u, u (1 - v), u v)`` (Jacobian ``u``, one degree more in ``u``). Written
    here rather than taken from a cubature library: it is a few lines of NumPy's Gauss-Legendre
    nodes, exact to the stated degree (checked against the monomials' exact integrals in
    tests/test_surface_quantities.py), and Surface Evolver's own rule (``INTEGRAL_ORDER_2D``,
    default 6) is exact to the same degree, so polynomial integrands give its numbers."""
    n = max(1, -(-(int(order) + 2) // 2))
    t, w = gauss_legendre(n)
    u, v = np.meshgrid(t, t, indexing="ij")
    wu, wv = np.meshgrid(w, w, indexing="ij")
    u, v = u.ravel(), v.ravel()
    bary = np.stack([1.0 - u, u * (1.0 - v), u * v], axis=1)
    weights = 2.0 * (wu * wv).ravel() * u
    return bary, weights / weights.sum()


def _rule_points(p0, p1, p2, bary, xp):
    """The rule's points on the facet: ``(x, y, z)``, each ``(..., k)`` (all points at once, so
    an integrand is called once per facet: a small graph for JAX to differentiate)."""
    b = xp.asarray(bary)
    return [p0[..., i, None] * b[:, 0] + p1[..., i, None] * b[:, 1] + p2[..., i, None] * b[:, 2]
            for i in range(3)]


def facet_vector_integral(field, p0, p1, p2, order: int = 6, xp=None):
    """The flux ``integral q . n dA`` of ``field(x, y, z, xp) -> (q1, q2, q3)`` through the flat
    facet ``p0 p1 p2`` (``n`` its unit normal by the right-hand rule of the loop order: Surface
    Evolver's ``facet_vector_integral``), by :func:`triangle_rule` of degree ``order``: on a
    flat facet ``n dA`` is the constant area-weighted normal :func:`normal`, so the flux is
    ``sum_i w_i q(x_i) . N``. ``field`` is called once, on arrays of the rule's points."""
    xp = xp or array_module(p0, p1, p2)
    bary, weights = triangle_rule(order)
    N = normal(p0, p1, p2, xp)
    x, y, z = _rule_points(p0, p1, p2, bary, xp)
    q = field(x, y, z, xp)
    flux = q[0] * N[..., 0, None] + q[1] * N[..., 1, None] + q[2] * N[..., 2, None]
    return xp.sum(flux * xp.asarray(weights), axis=-1)


def facet_scalar_integral(f, p0, p1, p2, order: int = 6, xp=None):
    """``integral f dA`` of ``f(x, y, z, xp)`` over the flat facet ``p0 p1 p2`` (Surface
    Evolver's ``facet_scalar_integral``), by :func:`triangle_rule` of degree ``order`` (``f``
    called once, on arrays of the rule's points)."""
    xp = xp or array_module(p0, p1, p2)
    bary, weights = triangle_rule(order)
    x, y, z = _rule_points(p0, p1, p2, bary, xp)
    return area(p0, p1, p2, xp) * xp.sum(f(x, y, z, xp) * xp.asarray(weights), axis=-1)


def edge_scalar_integral(f, q0, q1, points: int = 2, xp=None):
    """``integral f ds`` of ``f(x, y, z, xp)`` along the straight edge ``q0 -> q1`` by
    ``points``-point Gauss-Legendre (Surface Evolver's ``edge_scalar_integral``)."""
    xp = xp or array_module(q0, q1)
    total = _gauss_along_edge(lambda x, y, z, d: f(x, y, z, xp), q0, q1, points)
    d = q1 - q0
    return xp.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2]) * total
