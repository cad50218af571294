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

All three are exact for straight segments. Curved elements (circular-arc edges, higher-order
generating curves) will be further :class:`Element` subclasses with ``n_dofs > 0``: degrees of
freedom an edge carries besides its end points (a sagitta, say), passed to the three functions
after ``p1``; the assembly only calls these functions.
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


ELEMENTS = {"string": StringSegment, "axisymmetric": AxisymmetricSegment}


def element_for(model: str) -> type[Element]:
    """The element class of a model name."""
    try:
        return ELEMENTS[model]
    except KeyError:
        raise ValueError(f"unknown model {model!r}; expected one of {sorted(ELEMENTS)}") from None
