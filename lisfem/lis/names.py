"""The names an LIS droplet scene is built from (a naming convention shared by the builder,
the datafiles and the measurements).

Interfaces: ``wg`` droplet-gas (apex -> triple point), ``ow`` oil-droplet (triple point -> inner
contact), ``og`` oil-gas (triple point -> outer contact). Landmarks: ``apex``, ``triple``,
``contact_ow`` (inner contact radius ``a``), ``contact_og`` (outer contact radius ``b``). Bodies:
``droplet``, ``oil``. Angles (radians in ``scene.metadata``; degrees as datafile PARAMETERs and
on the command line): the Neumann angles ``theta_o + theta_w + theta_g = 2 pi`` and the
Cassie-Baxter angles ``theta_ow_cb``, ``theta_og_cb`` (through the oil).
"""

KIND = "lis_droplet"
INTERFACES = ("wg", "ow", "og")
LANDMARKS = ("triple", "contact_ow", "contact_og")
BODIES = ("droplet", "oil")
NEUMANN_ANGLES = ("theta_o", "theta_w", "theta_g")
ANGLE_NAMES = NEUMANN_ANGLES + ("theta_ow_cb", "theta_og_cb")


def is_lis_scene(scene) -> bool:
    """Does ``scene`` declare the LIS interfaces and landmarks (built here or read from a
    datafile)?"""
    return (set(INTERFACES) <= set(scene.interface_names)
            and set(LANDMARKS) <= set(scene.landmarks))


def angles_of(metadata) -> tuple | None:
    """The five LIS angles (radians) from a scene's metadata, in :data:`ANGLE_NAMES` order, or
    None when any is missing."""
    if not all(k in metadata for k in ANGLE_NAMES):
        return None
    return tuple(metadata[k] for k in ANGLE_NAMES)
