"""Input checks of the LIS droplet: the Neumann angles (the builder, a datafile's PARAMETERs, the
``lisfem lis`` options), a datafile's angle PARAMETERs (the kind's ``datafile_parameters``
hook) and the builder subcommand's values (``check_arguments``), on top of the general checks of
:mod:`lisfem.model.validation` (which raise the same :class:`~lisfem.model.validation.InputError`
naming the argument and the value)."""

from __future__ import annotations

import math

from lisfem.model.validation import InputError, open_angle
from lisfem.lis.names import ANGLE_NAMES, NEUMANN_ANGLES


def neumann(theta_o, theta_w, theta_g, *, degrees: bool = False, tol: float = 1e-9):
    """Neumann angles: each in (0, 180) deg and ``theta_o + theta_w + theta_g = 360`` deg (within
    ``tol`` radians). Returns the three as floats."""
    o = open_angle("theta_o", theta_o, degrees=degrees)
    w = open_angle("theta_w", theta_w, degrees=degrees)
    g = open_angle("theta_g", theta_g, degrees=degrees)
    s = o + w + g
    full = 360.0 if degrees else 2 * math.pi
    if abs(math.radians(s - full) if degrees else s - full) > tol:
        unit = "deg" if degrees else "rad"
        raise InputError(
            f"the Neumann angles must sum to {'360 degrees' if degrees else '2 pi'}: "
            f"theta_o + theta_w + theta_g = {o:.10g} + {w:.10g} + {g:.10g} = {s:.10g} {unit} "
            f"(off by {s - full:.3g}); changing one angle needs a matching change of another")
    return o, w, g


def check_arguments(values) -> None:
    """The ``lisfem lis`` angles (degrees, keyword -> value) before the builder checks them in
    radians: the Neumann sum, then each Cassie-Baxter angle in (0, 180) deg."""
    neumann(*(values[k] for k in NEUMANN_ANGLES), degrees=True)
    for k in ANGLE_NAMES:
        if k not in NEUMANN_ANGLES:
            open_angle(k, values[k], degrees=True)


def datafile_parameters(values, overrides=()):
    """A datafile's LIS angles (degrees, as PARAMETERs): ``(metadata, problems)``, the angles in
    radians for ``scene.metadata`` and ``(parameter name, message)`` for each bad value."""
    meta, problems = {}, []
    for k in ANGLE_NAMES:
        if k in values:
            try:
                open_angle(k, values[k], degrees=True)
                meta[k] = math.radians(values[k])
            except ValueError as exc:
                problems.append((k, exc))
    if all(k in values for k in NEUMANN_ANGLES):
        try:
            neumann(*(values[k] for k in NEUMANN_ANGLES), degrees=True)
        except ValueError as exc:
            problems.append((next((k for k in NEUMANN_ANGLES if k in overrides), "theta_o"), exc))
    return meta, problems
