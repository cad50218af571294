"""Per-element integrands: the replaceable piece that turns a model into energies and volumes.

One source for every caller: the formulas take the array module ``xp`` as an argument (default:
:func:`array_module` of the inputs), so the assembly's JAX kernels (``xp=jax.numpy``, traced and
differentiated) and the NumPy evaluation of the reader and ``lisfem check`` (``xp=numpy``,
:mod:`lisfem.integrals`) run the same code. End
points ``p0 = (x0, y0)``, ``p1 = (x1, y1)`` are arrays whose last axis is the coordinate: one
edge ``(2,)`` in a kernel, or ``(E, 2)`` for all edges at once with NumPy.

An element type (an :class:`Element`) provides three pure functions of one edge:

``measure(p0, p1, xp)``  what a unit tension multiplies: the edge length in the string model, the
                         area of the swept conical frustum in the axisymmetric model.
``content(p0, p1, xp)``  the edge's contribution to the volume of a body it bounds with sign +1:
                         the exact integral of ``-y dx`` (2D area, Surface Evolver's
                         ``edge_area``) or of ``-2 pi x y dx`` (volume of revolution about
                         ``x = 0``, by Green's theorem). Both vanish on ``y = 0`` and on vertical
                         lines, so a boundary closed by the substrate or the axis need not list
                         those pieces.
``moment(p0, p1, xp)``   the contribution to ``integral of y dV`` (for gravity): ``-y^2/2 dx`` or
                         ``-pi x y^2 dx``.

All three are exact for straight segments. Curved elements are :class:`Element` subclasses
with ``n_dofs > 0``: degrees of freedom an edge carries besides its end points, passed to the
three functions after ``p1`` as an array ``dofs`` whose last axis has ``n_dofs`` entries; the
assembly only calls these functions. :class:`StringArc` is the circular-arc edge of the string
model (one dof: the arc's turning angle ``phi``), selected by ``Scene.element = "arc"``;
:class:`AxisymmetricArc` the same arc as a generating curve (Gauss-Legendre quadrature).
"""


from __future__ import annotations

import numpy as np


def array_module(*arrays):
    """``jax.numpy`` if any of ``arrays`` is a JAX array or tracer, else ``numpy``."""
    if any(type(a).__module__.startswith(("jax", "jaxlib")) for a in arrays):
        from lisfem._jax import jnp
        return jnp
    return np


def length(p0, p1, xp=None):
    """Length of the straight segment ``p0 -> p1``."""
    xp = xp or array_module(p0, p1)
    d = p1 - p0
    return xp.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


class Element:
    """An edge element: the three integrands of one edge (module docstring).

    ``model``      the scene model it serves; ``dimension`` the dimension of space of the
    physical problem; ``n_dofs`` the degrees of freedom an edge carries besides its two end
    points (0: a straight segment, fully given by its end points).
    """

    model: str = ""
    dimension: int = 0
    n_dofs: int = 0

    @staticmethod
    def measure(p0, p1, xp=None):
        raise NotImplementedError

    @staticmethod
    def content(p0, p1, xp=None):
        raise NotImplementedError

    @staticmethod
    def moment(p0, p1, xp=None):
        raise NotImplementedError


class StringSegment(Element):
    """Straight edge of a plane curve (the string model); energies per unit depth."""

    model = "string"
    dimension = 2

    @staticmethod
    def measure(p0, p1, xp=None):
        return length(p0, p1, xp)

    @staticmethod
    def content(p0, p1, xp=None):
        return -0.5 * (p0[..., 1] + p1[..., 1]) * (p1[..., 0] - p0[..., 0])

    @staticmethod
    def moment(p0, p1, xp=None):
        y0, dy, dx = p0[..., 1], p1[..., 1] - p0[..., 1], p1[..., 0] - p0[..., 0]
        return -0.5 * dx * (y0 * y0 + y0 * dy + dy * dy / 3.0)


class AxisymmetricSegment(Element):
    """Straight segment of a generating curve ``(r, z)``, revolved about ``r = 0``."""

    model = "axisymmetric"
    dimension = 3

    @staticmethod
    def measure(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        return xp.pi * (p0[..., 0] + p1[..., 0]) * length(p0, p1, xp)

    @staticmethod
    def content(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        x0, y0 = p0[..., 0], p0[..., 1]
        dx, dy = p1[..., 0] - x0, p1[..., 1] - y0
        return -2.0 * xp.pi * dx * (x0 * y0 + 0.5 * (x0 * dy + y0 * dx) + dx * dy / 3.0)

    @staticmethod
    def moment(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        x0, y0 = p0[..., 0], p0[..., 1]
        dx, dy = p1[..., 0] - x0, p1[..., 1] - y0
        return -xp.pi * dx * (x0 * y0 * y0 + 0.5 * (2 * x0 * y0 * dy + dx * y0 * y0)
                              + (x0 * dy * dy + 2 * dx * y0 * dy) / 3.0 + 0.25 * dx * dy * dy)


# --- circular-arc edges (string model) -------------------------------------------------------

_SMALL_PHI = 1e-3    # below: Taylor series (error ~ phi^8 relative), so derivatives stay finite


def _safe(phi, xp):
    """``(small, phi_s)``: where ``|phi|`` is below ``_SMALL_PHI``, and ``phi`` with those
    entries replaced by a harmless value (the double-``where`` that keeps JAX derivatives of the
    unused branch finite)."""
    small = xp.abs(phi) < _SMALL_PHI
    return small, xp.where(small, 0.5, phi)


def arc_length_factor(phi, xp=None):
    """``L / c = (phi/2) / sin(phi/2)``: arc length over chord length for turning angle ``phi``."""
    xp = xp or array_module(phi)
    small, ps = _safe(phi, xp)
    p2 = phi * phi
    series = 1.0 + p2 * (1.0 / 24 + p2 * (7.0 / 5760 + p2 * 31.0 / 967680))
    return xp.where(small, series, 0.5 * ps / xp.sin(0.5 * ps))


def _phi_minus_sin(p, xp):
    """``p - sin p`` without cancellation (series up to ``p^21`` for ``|p| < 1``)."""
    p2 = p * p
    acc = 0.0
    for k in range(10, 0, -1):           # terms (-1)^(k+1) p^(2k+1) / (2k+1)!
        f = 1.0
        for j in range(1, 2 * k + 2):
            f *= j
        acc = p2 * acc + (1.0 if k % 2 else -1.0) / f
    return xp.where(xp.abs(p) < 1.0, p * p2 * acc, p - xp.sin(p))


def arc_segment_factor(phi, xp=None):
    """``A / c^2 = (phi - sin phi) / (8 sin^2(phi/2))``: signed area between the arc and its
    chord over the chord length squared (positive for ``phi > 0``)."""
    xp = xp or array_module(phi)
    small, ps = _safe(phi, xp)
    p2 = phi * phi
    series = phi * (1.0 / 12 + p2 * (1.0 / 360 + p2 * (1.0 / 10080 + p2 / 302400)))
    sh = xp.sin(0.5 * ps)
    return xp.where(small, series, _phi_minus_sin(ps, xp) / (8.0 * sh * sh))


def arc_points(p0, p1, phi, t):
    """Points at arc-length fractions ``t`` (1D) along the arc ``p0 -> p1`` of turning angle
    ``phi`` (NumPy; ``p0``, ``p1`` ``(E, 2)``, ``phi`` ``(E,)``; returns ``(E, len(t), 2)``).

    The arc's middle is at the signed distance ``-(c/2) tan(phi/4)`` along the chord's left
    normal (it bulges to the right of the chord for ``phi > 0``, a left turn)."""
    p0, p1 = np.atleast_2d(p0).astype(float), np.atleast_2d(p1).astype(float)
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    t = np.asarray(t, dtype=float)
    d = p1 - p0
    c = np.hypot(d[:, 0], d[:, 1])
    u = d / np.where(c > 0, c, 1.0)[:, None]
    nl = np.column_stack([-u[:, 1], u[:, 0]])
    half = 0.5 * phi
    th = half[:, None] * (2 * t[None, :] - 1)              # angle from the arc's middle
    small = np.abs(half) < 1e-8
    sh = np.where(small, 1.0, np.sin(half))
    # along-chord offset from the midpoint (c/2) sin(th)/sin(half); offset to the right of the
    # chord (c/2) (cos th - cos half)/sin(half), both with their limits for a flat arc
    along = np.where(small[:, None], (2 * t[None, :] - 1), np.sin(th) / sh[:, None])
    right = np.where(small[:, None], half[:, None] * (1 - (2 * t[None, :] - 1) ** 2) / 2,
                     (np.cos(th) - np.cos(half)[:, None]) / sh[:, None])
    mid = 0.5 * (p0 + p1)
    hc = 0.5 * c[:, None, None]
    return (mid[:, None, :] + hc * along[:, :, None] * u[:, None, :]
            - hc * right[:, :, None] * nl[:, None, :])


def arc_turning(p0, q, p1):
    """Turning angle of the circular arc from ``p0`` through ``q`` to ``p1`` (rows; NumPy):
    twice the signed angle between ``q - p0`` and ``p1 - q`` (the inscribed-angle theorem)."""
    a, b = q - p0, p1 - q
    return 2.0 * np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
                            a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1])


class StringArc(Element):
    """Circular-arc edge of a plane curve (the string model); energies per unit depth.

    One dof per edge, ``phi = dofs[..., 0]``: the turning angle of the tangent from ``p0`` to
    ``p1`` (radians, positive for a counter-clockwise, left turn; 0 is the straight chord;
    ``|phi| < 2 pi``). With the chord length ``c``: radius ``c / (2 sin(phi/2))``, length
    ``c (phi/2)/sin(phi/2)`` and content (``integral of -y dx`` along the arc) the straight
    chord's plus the circular segment ``c^2 (phi - sin phi)/(8 sin^2(phi/2))`` (a left-turning
    arc lies to the right of its chord, adding area to a body on its left). Series near
    ``phi = 0`` keep every derivative finite. Gravity (``moment``) is not implemented.
    """

    model = "string"
    dimension = 2
    n_dofs = 1

    @staticmethod
    def measure(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        return length(p0, p1, xp) * arc_length_factor(dofs[..., 0], xp)

    @staticmethod
    def content(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        d = p1 - p0
        c2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
        return (StringSegment.content(p0, p1, xp)
                + c2 * arc_segment_factor(dofs[..., 0], xp))

    @staticmethod
    def moment(p0, p1, dofs, xp=None):
        raise NotImplementedError("gravity with circular-arc edges is not implemented")



# --- circular-arc generating curves (axisymmetric model) --------------------------------------

_GAUSS_POINTS = 16       # Gauss-Legendre nodes per arc: exact for the straight chord (cubic
                         # integrands), error ~ (3 phi / 4)^32 / 32! for the arc's trigonometric
                         # integrands (below 1e-16 relative for |phi| < pi)
_GL_X, _GL_A = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
_GL_T, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_A         # nodes and weights on [0, 1] (sum 1)
_SMALL_SINC = 0.1        # below: Taylor series of sin(x)/x (error ~ x^14/15!)


def _sinc(x, xp):
    """``sin(x)/x`` (unnormalised) with a series near 0, so every derivative is accurate."""
    small = xp.abs(x) < _SMALL_SINC
    xs = xp.where(small, 0.5, x)
    x2 = x * x
    series = 1.0 + x2 * (-1.0 / 6 + x2 * (1.0 / 120 + x2 * (-1.0 / 5040 + x2 * (
        1.0 / 362880 + x2 * (-1.0 / 39916800 + x2 / 6227020800)))))
    return xp.where(small, series, xp.sin(xs) / xs)


def axi_arc_nodes(p0, p1, phi, xp=None):
    """Points ``(x, y)`` and tangent ``(dx, dy)`` (per unit parameter) of the circular arc
    ``p0 -> p1`` of turning angle ``phi`` at the Gauss-Legendre nodes ``t`` of ``[0, 1]``
    (last axis: the nodes; leading axes: those of ``phi``).

    With ``h = phi/2`` and the chord ``d = p1 - p0``, the tangent at ``t`` is the chord turned by
    ``phi (t - 1/2)`` and scaled by ``L/c = 1/sinc(h)``; integrated,
    ``p(t) = p0 + t sinc(h t)/sinc(h) R(h (t - 1)) d`` (``R``: rotation, counter-clockwise).
    The same arc as :func:`arc_points` and :class:`StringArc`, smooth through ``phi = 0``."""
    xp = xp or array_module(p0, p1, phi)
    t = xp.asarray(_GL_T)
    h = 0.5 * phi[..., None]
    inv = 1.0 / _sinc(h, xp)
    dx, dy = (p1[..., 0] - p0[..., 0])[..., None], (p1[..., 1] - p0[..., 1])[..., None]
    a = h * (t - 1.0)
    s = t * _sinc(h * t, xp) * inv
    ca, sa = xp.cos(a), xp.sin(a)
    x = p0[..., 0][..., None] + s * (ca * dx - sa * dy)
    y = p0[..., 1][..., None] + s * (sa * dx + ca * dy)
    b = phi[..., None] * (t - 0.5)
    cb, sb = xp.cos(b), xp.sin(b)
    return x, y, inv * (cb * dx - sb * dy), inv * (sb * dx + cb * dy)


class AxisymmetricArc(Element):
    """Circular-arc segment of a generating curve ``(r, z)``, revolved about ``r = 0``.

    The same arc and dof as :class:`StringArc` (``phi = dofs[..., 0]``, the turning angle from
    ``p0`` to ``p1``, positive for a left turn; 0 is the straight chord), so the 2D machinery
    (walls along the arc, refinement, :func:`lisfem.mesh.to_arcs`, ``measure_lis``) applies
    unchanged. The integrals over the surface of revolution have no short closed form; they are
    Gauss-Legendre sums over ``_GAUSS_POINTS`` nodes (:func:`axi_arc_nodes`), accurate to
    round-off (the integrands are trigonometric polynomials of degree at most 3 in the arc's
    angle) and exact for the straight chord (cubic in ``t``), where they reproduce
    :class:`AxisymmetricSegment`:

    * measure ``2 pi integral of x ds``, with ``ds = L dt`` (``L`` the arc length);
    * content ``-2 pi integral of x y dx`` (Green's theorem, the sign of the straight element);
    * moment ``-pi integral of x y^2 dx``.
    """

    model = "axisymmetric"
    dimension = 3
    n_dofs = 1

    @staticmethod
    def measure(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, _, _, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        L = StringArc.measure(p0, p1, dofs, xp)          # the arc's length
        return 2.0 * xp.pi * L * xp.sum(x * _GL_W, axis=-1)

    @staticmethod
    def content(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, y, dx, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        return -2.0 * xp.pi * xp.sum(x * y * dx * _GL_W, axis=-1)

    @staticmethod
    def moment(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, y, dx, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        return -xp.pi * xp.sum(x * y * y * dx * _GL_W, axis=-1)


ELEMENTS = {"string": StringSegment, "axisymmetric": AxisymmetricSegment}   # straight, by model
ELEMENT_TYPES = {(m, "linear"): el for m, el in ELEMENTS.items()}        # (model, name) -> class
ELEMENT_TYPES[("string", "arc")] = StringArc
ELEMENT_TYPES[("axisymmetric", "arc")] = AxisymmetricArc


def element_for(model: str, element: str = "linear") -> type[Element]:
    """The element class of a model name and an element name (``"linear"``: straight edges,
    ``"arc"``: circular arcs)."""
    try:
        return ELEMENT_TYPES[(model, element)]
    except KeyError:
        if model not in ELEMENTS:
            raise ValueError(f"unknown model {model!r}; expected one of "
                             f"{sorted(ELEMENTS)}") from None
        raise ValueError(f"no {element!r} element for the {model} model; expected one of "
                         f"{sorted(e for m, e in ELEMENT_TYPES if m == model)}") from None
