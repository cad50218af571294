"""Which oil topology is lower for the 3D pair (lisfem.lis.pair_surface, issue 34 item 3):
the merged ridge's energy against the separate ridges', like for like, on the builder's mesh
(48, 3, 1) of the quarter (oil volume 0.1 per drop, the paper's Fig. 3 angles).

The separate-ridge state of the pair is two single drops that do not interact: on a level its
energy per pair is 4 times the quarter's solved far apart (s = 2.2: nothing reaches the mirror
plane), the quarter's mesh being the builder's with the quad diagonals between the azimuths 90
and 180 deg flipped (``quarter``). So the like-for-like single drop is the whole drop unfolded
from that quarter, not the builder's drop (its diagonals all turn one way), whose energy
differs by a discretisation error of the same order as E_merged - E_separate (measured below).
docs/forces.md, "Which topology is lower".
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.lis.pair_surface import lis_drop_mirror, plane_force, quarter, solve_half
from lisfem.solver.status import CONVERGED

from helpers import no_saddle_warnings, pair_quarters_continued, unfold_quarter

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.1)
LEVEL = (48, 3, 1)


def _builder_drop():
    from lisfem.lis.droplet import PARAMETERS
    from lisfem.lis.droplet_surface import GUESS_RESOLUTION, lis_droplet_surface
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=GUESS_RESOLUTION),
                        throw=True).scene
    n, wg, ridge = LEVEL
    return lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n,
                               wg_edges=wg, ridge_edges=ridge, meridians=True)


@pytest.fixture(scope="module")
def separate():
    """(the builder's drop, the quarter solved far apart at s = 2.2)."""
    drop = _builder_drop()
    far = solve_half(quarter(lis_drop_mirror(drop, separation=2.2)))
    assert far.success and far.min_reduced_eigenvalue > 0, far.message
    return drop, far


def test_separate_ridges_like_for_like(separate):
    """4 E_quarter(far) = 2 E(the whole drop unfolded from it, solved alone) to round-off
    (measured 1e-15 relative; bound 1e-12), with no force (0 by the mesh's symmetry x -> -x).
    The builder's drop solved alone is 1.1716e-3 above the unfolded one (3.6025969 against
    3.6014253 per drop, exact on the meshes to the solves' tolerance: bound 1e-5 relative; 2.9e-4 on the level (96, 6, 2), a ratio 3.99: h^2), about the size of
    E_merged - E_separate near the crossing: the comparison must use the quarter's mesh. The
    far quarter's outer contact line reaches x = 0.9887696 (bound 1e-6; the axisymmetric profile's 1.0177
    on 64 segments), so on this level separate ridges exist for s >= 1.9775.

    The unfolded drop solved alone converges to the quarter's state but is a saddle on this
    mesh (the eigenvalue nearest 0 of its reduced Hessian -4.6e-3, the quarter's +7.3e-3,
    the builder's drop's +3.7e-4): its Hessian splits into the blocks symmetric and
    antisymmetric under y -> -y, the quarter's is the symmetric one, so the unstable mode is
    antisymmetric, an effect of the mirrored diagonals on this coarse mesh (on (96, 6, 2) the
    unfolded drop is a strict minimum, +3.5e-4). The quarter's minima are minima among the
    states symmetric under y -> -y (docs/forces.md)."""
    drop, far = separate
    with no_saddle_warnings():
        whole = lisfem.newton(unfold_quarter(far.scene))
    assert whole.status == CONVERGED, whole.message
    assert whole.min_reduced_eigenvalue < 0 < far.min_reduced_eigenvalue
    assert 4 * far.energy == pytest.approx(2 * whole.energy, rel=1e-12)
    assert abs(plane_force(far)) < 1e-12
    builder = lisfem.newton(drop)
    assert builder.success
    gap = builder.energy - whole.energy
    assert gap == pytest.approx(1.1716250e-3, rel=1e-5)
    reach = float(np.asarray(far.scene.vertices)[:, 0].max())
    assert reach == pytest.approx(0.9887696, abs=1e-6)


@pytest.mark.slow
def test_merged_energy_crosses_the_separate_one_on_the_branch(separate):
    """The merged branch (bridge_start at 1.96, continuation in steps of 0.01 to 2.10, then
    2.12; every state a strict minimum) against the separate ridges on the same level: 4 (E_q(s) -
    E_q(far)) is -0.0200 at 1.96, -9.7e-5 at 2.10 and +1.2e-3 at 2.12 (measured), so on this
    level the merged ridge is lower up to s = 2.101 and higher beyond (its branch ends between
    2.125 and 2.13: benchmarks/pair_force_3d.py --topology). The energies' differences also
    integrate the force (plane_force = dE_pair/ds = 4 dE_q/ds): E_q(2.10) - E_q(1.96) =
    0.0049782 against the trapezoidal sum of plane_force / 4, which is 2.6e-7 above it (the
    trapezoid's own h^2 error; bound 1e-6)."""
    _, far = separate
    order = [round(1.96 + 0.01 * k, 2) for k in range(15)]
    states = pair_quarters_continued(LEVEL, order + [2.12])
    diff = {s: 4 * (sol.energy - far.energy) for s, sol in states.items()}
    assert diff[1.96] < -0.015
    assert diff[2.10] < 0 < diff[2.12], (diff[2.10], diff[2.12])
    f = [plane_force(states[s]) for s in order]
    trapezoid = 0.25 * sum(0.5 * (a + b) * 0.01 for a, b in zip(f, f[1:]))
    assert states[2.10].energy - states[1.96].energy == pytest.approx(trapezoid, abs=1e-6)
