"""Per-element integrands: the replaceable piece that turns a model into energies and volumes.

An element type provides three pure, JAX-traceable functions of one edge's end points
``p0 = (x0, y0)`` and ``p1 = (x1, y1)``:

``measure(p0, p1)``  what a unit tension multiplies: the edge length in the string model, the area
                     of the swept conical frustum in the axisymmetric model.
``content(p0, p1)``  the edge's contribution to the volume of a body it bounds with sign +1: the
                     exact integral of ``-y dx`` (2D area, Surface Evolver's ``edge_area``) or of
                     ``-2 pi x y dx`` (volume of revolution about ``x = 0``, by Green's theorem).
                     Both vanish on ``y = 0`` and on vertical lines, so a boundary closed by the
                     substrate or the axis need not list those pieces.
``moment(p0, p1)``   the contribution to ``integral of y dV`` (for gravity): ``-y^2/2 dx`` or
                     ``-pi x y^2 dx``.

All three are exact for straight segments. Curved elements (circular-arc edges, higher-order
generating curves) will be further classes with the same three functions plus the edge's own
degrees of freedom; the assembly only calls these functions.
"""

from __future__ import annotations

from lisfem._jax import jnp


def _length(p0, p1):
    d = p1 - p0
    return jnp.sqrt(d[0] * d[0] + d[1] * d[1])


class StringSegment:
    """Straight edge of a plane curve (the string model); energies per unit depth."""

    model = "string"
    dimension = 2  # the dimension of space of the physical problem

    @staticmethod
    def measure(p0, p1):
        return _length(p0, p1)

    @staticmethod
    def content(p0, p1):
        return -0.5 * (p0[1] + p1[1]) * (p1[0] - p0[0])

    @staticmethod
    def moment(p0, p1):
        y0, dy, dx = p0[1], p1[1] - p0[1], p1[0] - p0[0]
        return -0.5 * dx * (y0 * y0 + y0 * dy + dy * dy / 3.0)


class AxisymmetricSegment:
    """Straight segment of a generating curve ``(r, z)``, revolved about ``r = 0``."""

    model = "axisymmetric"
    dimension = 3

    @staticmethod
    def measure(p0, p1):
        return jnp.pi * (p0[0] + p1[0]) * _length(p0, p1)

    @staticmethod
    def content(p0, p1):
        x0, y0 = p0[0], p0[1]
        dx, dy = p1[0] - x0, p1[1] - y0
        return -2.0 * jnp.pi * dx * (x0 * y0 + 0.5 * (x0 * dy + y0 * dx) + dx * dy / 3.0)

    @staticmethod
    def moment(p0, p1):
        x0, y0 = p0[0], p0[1]
        dx, dy = p1[0] - x0, p1[1] - y0
        return -jnp.pi * dx * (x0 * y0 * y0 + 0.5 * (2 * x0 * y0 * dy + dx * y0 * y0)
                               + (x0 * dy * dy + 2 * dx * y0 * dy) / 3.0 + 0.25 * dx * dy * dy)


ELEMENTS = {"string": StringSegment, "axisymmetric": AxisymmetricSegment}


def element_for(model: str):
    """The element class of a model name."""
    try:
        return ELEMENTS[model]
    except KeyError:
        raise ValueError(f"unknown model {model!r}; expected one of {sorted(ELEMENTS)}") from None
