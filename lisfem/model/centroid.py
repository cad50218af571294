"""The centroid constraints: a body's centroid coordinate (:class:`Centroid`), or the distance
between two bodies' centroids (:class:`CentroidDistance`), held at a target; the multiplier is a
force. And the body's first moment as an energy (:class:`BodyPotential`, ``weight * M``: a
uniform force field on one body, e.g. gravity's component along a tilted plate).

One concept, the centroid of a body as a constraint term (:mod:`lisfem.model.terms`), for the
string model (coordinate ``x`` or ``y``) and the axisymmetric model (the axial coordinate ``z``,
the scene's second coordinate ``y``; the radial centroid is 0 by symmetry). Not the 3D surface
model (:mod:`lisfem.model.surface`).

The centroid is ``C = M / V``: the body's first moment over its volume, both exact edge integrals
of the element, written with the sign conventions of :mod:`lisfem.model.elements` (Green's
theorem on the body's signed edges; every integrand vanishes on ``y = 0`` and on vertical lines,
so a boundary closed by the substrate or the axis need not list those pieces, as for the
volume):

===============  ===========================  ================================
model            ``V`` (content)              ``M``
===============  ===========================  ================================
string, ``x``    ``-y dx``                    ``-x y dx``
string, ``y``    ``-y dx``                    ``-y^2/2 dx``
axisymmetric     ``-2 pi x y dx``             ``-pi x y^2 dx``
===============  ===========================  ================================

**The row.** The constraint row is the ratio itself, ``g = M / V = c``: a function of two edge
integrals, whose gradient and Hessian :class:`lisfem.assembly.problem.Problem` takes by the chain
rule with JAX's derivatives of the ratio (the edge kernels' exact derivatives, plus a dense block
on the body's dofs: the ratio's second derivatives times the integrals' gradients). Exact with a
prescribed volume or a prescribed pressure; the row does not depend on the target, so the
parameter derivatives through it (and through the body's target) are exact.

**The force.** The multiplier is reported under the term's name with the pressures
(``Solution.pressures``), in their convention ``P = dE*/dV``: ``f = dE*/dc``, the derivative of
the converged energy in the target. ``f > 0`` means raising the target raises the energy: the
rest of the system pulls the body towards ``-axis`` with ``f`` and the constraint holds it with
``f`` towards ``+axis`` (a drop held up against gravity ``g`` has ``f = g * density * V``, its
weight). Derivation: the Lagrangian is ``E - f (g - c)``; at the minimum ``dE*/dc = dL/dc = f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lisfem.model.terms import EdgeIntegral, Term, blend_value, edge_arguments

__all__ = ["Centroid", "CentroidDistance", "BodyPotential", "body_potential", "AXES"]

#: The axes a centroid may be taken along, by model (``"z"`` is the axisymmetric model's axis,
#: the scene's ``y`` coordinate).
AXES = {"string": ("x", "y"), "axisymmetric": ("z",)}


# module-level integrands (one compiled kernel per integrand, shared by every scene)
def content_string(x, y, dx, dy):
    """``-y dx``: the 2D area (the string element's content)."""
    return -y * dx


def moment_x_string(x, y, dx, dy):
    """``-x y dx``: ``integral of x dA`` in 2D."""
    return -x * y * dx


def moment_y_string(x, y, dx, dy):
    """``-y^2/2 dx``: ``integral of y dA`` in 2D."""
    return -0.5 * y * y * dx


def content_axisymmetric(x, y, dx, dy):
    """``-2 pi x y dx``: the volume of revolution about ``x = 0``."""
    return -2.0 * math.pi * x * y * dx


def moment_z_axisymmetric(x, y, dx, dy):
    """``-pi x y^2 dx``: ``integral of z dV`` of the volume of revolution."""
    return -math.pi * x * y * y * dx


_INTEGRANDS = {("string", "x"): (moment_x_string, content_string),
               ("string", "y"): (moment_y_string, content_string),
               ("axisymmetric", "z"): (moment_z_axisymmetric, content_axisymmetric)}
def centroid_row(i):
    """``M / V`` of ``i = (M, V)`` (NumPy or JAX)."""
    return i[0] / i[1]


_ORDER = 4        # Gauss-Legendre nodes per straight edge: exact for the cubics above


def _check_centroid_body(scene, what: str, axis: str, body: str) -> None:
    """Raise ValueError (``what`` names the term) unless ``axis`` is one of the scene model's
    and ``body`` one of its bodies with no content point terms (their first moment is not
    implemented)."""
    axes = AXES.get(scene.model, ())
    if axis not in axes:
        raise ValueError(f"{what}: axis {axis!r} is not one of the {scene.model} model's "
                         f"{list(axes)}")
    names = [b.name for b in scene.bodies]
    if body not in names:
        raise ValueError(f"{what} refers to unknown body {body!r}; the scene's are {names}")
    if any(p.body == body for p in scene.point_terms):
        raise ValueError(f"{what}: body {body!r} has content point terms, whose first moment "
                         "is not implemented")


@dataclass(frozen=True, eq=False)
class Centroid(Term):
    """Hold body ``body``'s centroid coordinate along ``axis`` at ``target`` (a length).

    Parameters
    ----------
    name : str
        The term's name: its multiplier, the force ``f = dE*/d target`` (energy per length:
        per unit depth in 2D), is reported under it in ``Solution.pressures`` and its value
        (the centroid) in ``Solution.volumes``.
    body : str
        The body's name; it must have no content point terms (its volume is then its edges'
        content).
    axis : {"x", "y"} in the string model, {"z"} in the axisymmetric model
        The coordinate.
    target : float
        The centroid coordinate (coefficient ``"target/<name>"``).
    """

    name: str
    body: str
    axis: str
    target: float
    role = "constraint"

    def __post_init__(self):
        if self.axis not in ("x", "y", "z"):
            raise ValueError(f"centroid {self.name!r}: axis must be 'x', 'y' (string model) or "
                             f"'z' (axisymmetric model), got {self.axis!r}")
        if not np.isfinite(self.target):
            raise ValueError(f"centroid {self.name!r}: the target is not finite")

    # -- the term protocol ---------------------------------------------------------------------
    def coefficients(self) -> dict:
        return {f"target/{self.name}": self.target}

    def with_coefficient(self, address: str, value) -> "Centroid":
        if self._own(address) != "target":
            raise KeyError(f"centroid {self.name!r} has no coefficient {address!r}")
        return replace(self, target=float(value))

    def compatible(self, other) -> str | None:
        why = Term.compatible(self, other)
        if why is None and (other.body, other.axis) != (self.body, self.axis):
            return f"centroid {self.name!r}: its body or axis differs"
        return why

    def blend(self, other, t: float) -> "Centroid":
        """The target linearly (a coordinate may change sign)."""
        return other if t >= 1.0 else replace(other, target=blend_value(self.target,
                                                                        other.target, t))

    def check(self, scene) -> None:
        _check_centroid_body(scene, f"centroid {self.name!r}", self.axis, self.body)

    # -- the row -------------------------------------------------------------------------------
    def integrands(self, scene) -> tuple:
        """``(moment, content)``: the edge integrands of ``M`` and ``V`` for this scene."""
        return _INTEGRANDS[(scene.model, self.axis)]

    def _incidence(self, scene) -> np.ndarray:
        b = scene.body(self.body)
        inc = np.zeros(scene.n_edges)
        np.add.at(inc, np.asarray(b.edges, dtype=int), np.asarray(b.signs, dtype=float))
        return inc

    def ratio_pieces(self, scene) -> tuple:
        """``([(EdgeIntegral, weights (E,)) for M, V], centroid_row)`` for
        :class:`lisfem.assembly.problem.Problem`: the body's signed edges."""
        self.check(scene)
        inc = self._incidence(scene)
        m, v = self.integrands(scene)
        return ([(EdgeIntegral(f"{self.name}:moment", m, order=_ORDER), inc),
                 (EdgeIntegral(f"{self.name}:content", v, order=_ORDER), inc)], centroid_row)

    def moment_and_volume(self, scene) -> tuple:
        """``(M, V)`` at the scene's coordinates (NumPy)."""
        inc = self._incidence(scene)
        args = edge_arguments(scene)
        args = args if len(args) == 3 else args + (None,)
        out = []
        for f in self.integrands(scene):
            vals = EdgeIntegral("", f, order=_ORDER).element_value(*args, xp=np)
            out.append(float(np.dot(inc, np.asarray(vals, dtype=float))))
        return tuple(out)

    def value(self, scene) -> float:
        """The centroid ``M / V`` at the scene's coordinates (NumPy)."""
        m, v = self.moment_and_volume(scene)
        return m / v

    def energy(self, scene) -> float:
        return 0.0


def distance_row(i):
    """``M_a / V_a - M_b / V_b`` of ``i = (M_a, V_a, M_b, V_b)`` (NumPy or JAX)."""
    return i[0] / i[1] - i[2] / i[3]


@dataclass(frozen=True, eq=False)
class CentroidDistance(Term):
    """Hold ``C_a - C_b``, the distance along ``axis`` from body ``bodies[1]``'s centroid to
    body ``bodies[0]``'s, at ``target`` (a length).

    The row is the ratio itself, ``M_a / V_a - M_b / V_b``: a function of four edge integrals,
    whose gradient and Hessian :class:`lisfem.assembly.problem.Problem` takes by the chain rule
    with JAX's derivatives of the ratio (the Hessian gains a dense block on the two bodies'
    dofs: ``phi``'s second derivatives times the integrals' gradients). Exact with or without
    volume constraints. The multiplier, reported under ``name`` with the pressures, is the force
    ``f = dE*/d target`` (the pressures' convention; ``f > 0``: pulling the bodies further
    apart along ``axis`` raises the energy, so they attract with force ``f``).

    Parameters
    ----------
    name : str
        The term's name.
    bodies : (str, str)
        The two bodies ``(a, b)``, distinct, without content point terms.
    axis : {"x", "y"} in the string model, {"z"} in the axisymmetric model
        The coordinate.
    target : float
        ``C_a - C_b`` (coefficient ``"target/<name>"``).
    """

    name: str
    bodies: tuple
    axis: str
    target: float
    role = "constraint"

    def __post_init__(self):
        object.__setattr__(self, "bodies", tuple(self.bodies))
        if len(self.bodies) != 2 or self.bodies[0] == self.bodies[1]:
            raise ValueError(f"centroid distance {self.name!r}: needs two distinct bodies, "
                             f"got {self.bodies!r}")
        Centroid.__post_init__(self)

    coefficients = Centroid.coefficients
    with_coefficient = Centroid.with_coefficient
    blend = Centroid.blend
    integrands = Centroid.integrands
    energy = Centroid.energy

    def compatible(self, other) -> str | None:
        why = Term.compatible(self, other)
        if why is None and (other.bodies, other.axis) != (self.bodies, self.axis):
            return f"centroid distance {self.name!r}: its bodies or axis differ"
        return why

    def _one(self, k: int) -> Centroid:
        return Centroid(self.name, self.bodies[k], self.axis, 0.0)

    def check(self, scene) -> None:
        for body in self.bodies:
            _check_centroid_body(scene, f"centroid distance {self.name!r}", self.axis, body)

    def ratio_pieces(self, scene) -> tuple:
        """``([(EdgeIntegral, weights (E,)) for M_a, V_a, M_b, V_b], distance_row)`` for
        :class:`lisfem.assembly.problem.Problem`."""
        self.check(scene)
        m, v = self.integrands(scene)
        pieces = []
        for k in range(2):
            inc = self._one(k)._incidence(scene)
            pieces += [(EdgeIntegral(f"{self.name}:moment{k}", m, order=_ORDER), inc),
                       (EdgeIntegral(f"{self.name}:content{k}", v, order=_ORDER), inc)]
        return pieces, distance_row

    def value(self, scene) -> float:
        """``C_a - C_b`` at the scene's coordinates (NumPy)."""
        return self._one(0).value(scene) - self._one(1).value(scene)


#: the model an axis belongs to (each axis names one model: ``x``, ``y`` the string model's,
#: ``z`` the axisymmetric model's)
_MODEL_OF_AXIS = {"x": "string", "y": "string", "z": "axisymmetric"}


@dataclass(frozen=True, eq=False)
class BodyPotential(EdgeIntegral):
    """The energy ``modulus * M``, ``M = integral x_axis dV`` the first moment of body ``body``
    (its signed edges' moment integrand, the table above): a uniform force field of strength
    ``modulus`` (energy per length per volume; per unit depth in 2D) on that body, pushing it
    towards ``-axis``. Gravity's component along a plate tilted by ``alpha`` (downhill ``-x``)
    is ``modulus = density G sin(alpha)``. The string and axisymmetric models' counterpart of
    :class:`lisfem.model.surface_centroid.SurfacePotential`; build it with
    :func:`body_potential`.

    An :class:`~lisfem.model.terms.EdgeIntegral` whose integrand is fixed by ``axis`` and whose
    per-edge weights are ``modulus`` times the body's signed incidence (so refinement, which
    carries the bodies, carries it); its coefficient is ``"modulus/<name>"``.
    """

    body: str = ""
    axis: str = "x"

    def __post_init__(self):
        if self.axis not in _MODEL_OF_AXIS:
            raise ValueError(f"body potential {self.name!r}: axis must be 'x', 'y' (string "
                             f"model) or 'z' (axisymmetric model), got {self.axis!r}")
        if self.body:      # (the assembly builds a bare one, without a body, for its kernel)
            m, _ = _INTEGRANDS[(_MODEL_OF_AXIS[self.axis], self.axis)]
            object.__setattr__(self, "integrand", m)
            object.__setattr__(self, "order", _ORDER)
        if self.role != "energy":
            raise ValueError(f"body potential {self.name!r}: it is an energy, not a constraint")
        EdgeIntegral.__post_init__(self)

    def check(self, scene) -> None:
        _check_centroid_body(scene, f"body potential {self.name!r}", self.axis, self.body)

    def edge_weights(self, scene) -> np.ndarray:
        """``(E,)``: the modulus times the body's signed incidence (the kernel coefficient)."""
        return float(self.modulus) * Centroid(self.name, self.body, self.axis, 0.0)._incidence(
            scene)

    def compatible(self, other) -> str | None:
        why = EdgeIntegral.compatible(self, other)
        if why is None and (other.body, other.axis) != (self.body, self.axis):
            return f"body potential {self.name!r}: its body or axis differs"
        return why


def body_potential(name: str, body: str, axis: str, weight: float) -> BodyPotential:
    """The energy ``weight * integral x_axis dV`` of body ``body`` (:class:`BodyPotential`;
    the arguments of :class:`lisfem.model.surface_centroid.SurfacePotential`)."""
    if not body:
        raise ValueError(f"body potential {name!r}: needs a body")
    return BodyPotential(name, None, modulus=float(weight), body=body, axis=axis)
