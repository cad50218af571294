"""A scene's energy and body volumes at its coordinates, in NumPy (no JAX, no compilation).

The element formulas are :mod:`lisfem.model.elements`' (``xp=numpy``, all edges at once), the same
code the assembly's JAX kernels trace, so these numbers are the solver's up to the order of the
sums. Used where compiling kernels is not worth it: the reader (the volume at load of a
prescribed-pressure body) and ``lisfem check`` (signed volumes at load, as the Surface Evolver
manual advises: "Always check a new datafile when you load it to be sure the integrals come out
right").

energy  = sum tension * measure + sum point energies + generic energy terms
          + g * sum over bodies of density * integral y dV    (the elements' ``moment``)
          - sum over prescribed-pressure bodies of P * volume
volume  = sum over a body's signed edges of the elements' ``content`` + its content point terms

Both are loops over the scene's terms (:meth:`lisfem.model.scene.Scene.physics`): each term knows
its NumPy value and energy (:meth:`lisfem.model.terms.Term.value`, ``energy``), so a new term needs
nothing here.
"""

from __future__ import annotations

from lisfem.model.terms import ORDER


#: The order of the energy's sum, by storage field (each kind's terms summed first): the sum of
#: the loop below is the one this module always computed, to the last digit.
ENERGY_ORDER = ("tensions", "point_terms", "terms", "gravity", "bodies")


def body_volumes(scene) -> dict:
    """Body name -> signed volume (area in 2D), content point terms included; constraint
    point terms and constraint terms (by name) -> their values."""
    return {t.name: t.value(scene) for t in scene.physics().terms if t.global_constraint}


def energy(scene) -> float:
    """The total energy the solver minimises, at the scene's coordinates: every term's
    :meth:`~lisfem.model.terms.Term.energy`, summed by kind in :data:`ENERGY_ORDER`."""
    terms = scene.physics().terms
    e = 0.0
    for storage in ENERGY_ORDER + tuple(k for k in ORDER if k not in ENERGY_ORDER):
        e += sum(t.energy(scene) for t in terms if t.storage == storage)
    return e
