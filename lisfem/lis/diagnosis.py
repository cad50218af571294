"""Why an LIS droplet scene can have no equilibrium, decided from its angles alone.

Checked: the vanishing-ridge apparent angle (Eq. 2) exists, ``-1 < cos(theta_app^S) < 1``
(otherwise the droplet spreads completely or detaches). Not checked: whether the exact 2D arc
equilibrium exists for the volumes (a ridge reaching the axis); deciding that needs the arc
family of :func:`lisfem.lis.reference.lis_2d_exact`, the test oracle, which the solve path does not
import.
"""

from __future__ import annotations

from lisfem.lis import analytic
from lisfem.lis.names import angles_of


def diagnose_lis(scene) -> list:
    """Readable texts naming the conditions found (empty when none is, or when the scene's
    metadata lacks the angles)."""
    ang = angles_of(scene.metadata)
    if ang is None:
        return []
    try:
        c = float(analytic.cos_theta_app_vanishing(*ang))
    except ValueError as exc:        # angles that are no Neumann triangle
        return [f"the LIS angles admit no triple point: {exc}"]
    if -1 < c < 1:
        return []
    return [f"no equilibrium exists for these angles: cos(theta_app^S) = {c:.6g} lies outside "
            "(-1, 1) (Eq. 2: the droplet would spread completely or detach)"]
