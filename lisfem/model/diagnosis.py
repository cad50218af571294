"""Why a scene can have no equilibrium: conditions decided from the scene alone.

:func:`diagnose` is what :func:`lisfem.minimize` appends to the message of a failed solve.
"""

from __future__ import annotations

import numpy as np

from lisfem.model import kinds


def diagnose(scene) -> list:
    """Conditions under which the scene can have no equilibrium, as readable texts.

    Checked here: the Neumann triangle at every vertex where three edges meet (the strict
    triangle inequality of their tensions). Then the scene's problem kind adds its own
    (:func:`lisfem.model.kinds.kind_of`, e.g. ``lisfem.lis`` for LIS droplets), only when the
    junctions pass.

    Parameters
    ----------
    scene : Scene

    Returns
    -------
    list of str
        The conditions found (empty when none is).
    """
    out = []
    deg = scene.vertex_degree()
    for v in np.flatnonzero(deg == 3):
        e = np.flatnonzero((scene.edges[:, 0] == v) | (scene.edges[:, 1] == v))
        t = np.sort(np.abs(scene.tensions[e]))
        if t[2] >= t[0] + t[1]:
            out.append(f"the Neumann triangle cannot close at vertex {int(v)}: tension "
                       f"{t[2]:.6g} >= {t[0]:.6g} + {t[1]:.6g} (the weakest two), so the "
                       "strongest interface pulls the junction away (complete spreading)")
    kind = kinds.kind_of(scene)
    if not out and kind is not None and kind.diagnose is not None:
        out.extend(kind.diagnose(scene))
    return out
