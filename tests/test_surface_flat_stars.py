"""Flat stars of free vertices on nothing else (lisfem.solver.pressed.flat_star_rows): their
in-plane directions are held in the Newton step, and where they are null in the Lagrangian too
they are left out of the true-minimum tests and their vertices centred at the end.

Checked against: the start's geometry (the two cubes of lisfem.exact.double_bubble: every face
centre's star is flat, none of the others), a bent star, and at the converged 44-facet double
bubble the dense eigenvalues of the reduced Hessian (scipy.linalg, independent of the inertia
and Lanczos code): exactly the two in-plane directions of the flat shared wall's centre are
null (the two pressures equal, so the wall's contents cancel in the Lagrangian), and with them
left out the smallest eigenvalue is the dense one of the rest.
"""

import numpy as np
import scipy.linalg as sla

from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.exact.double_bubble import double_bubble
from lisfem.solver import surface_driver
from lisfem.solver.pressed import flat_star_rows
from lisfem.solver.tangential import gauged


def _rows(surface, coords=None, hess=False):
    prob = SurfaceProblem(surface)
    x = surface.vertices if coords is None else coords
    lin = prob.linearize(x, np.zeros(len(prob.body_names)))
    return prob, flat_star_rows(prob, x, lin.grad, lin.volume_jac,
                                hess=lin.hess if hess else None)


def test_the_flat_face_centres_of_the_start_and_their_plane():
    """The two cubes (44 facets): the 11 square faces' centres (vertices 12-22) have flat stars,
    two rows each, orthonormal and in the face's plane; the corners (stars over two or three
    faces) have none. A centre lifted by 1e-6 of the edge out of its face loses its rows."""
    s = double_bubble(resolution=0)
    prob, F = _rows(s)
    assert F.shape == (22, prob.n)
    verts = sorted(set((F.indices // 3).tolist()))
    assert verts == list(range(12, 23))
    A = F.toarray()
    for v in verts:
        R = A[:, 3 * v:3 * v + 3]
        R = R[np.any(R != 0, axis=1)]
        assert R.shape == (2, 3) and np.allclose(R @ R.T, np.eye(2), atol=1e-14)
        fv = np.asarray(s.facet_vertices)
        f = fv[np.any(fv == v, axis=1)][0]
        x = np.asarray(s.vertices)
        n = np.cross(x[f[1]] - x[f[0]], x[f[2]] - x[f[0]])
        assert np.abs(R @ (n / np.linalg.norm(n))).max() < 1e-14
    x = np.array(s.vertices, dtype=float)
    x[22] += 1e-6 * np.array([1.0, 0.0, 0.0])          # 22: the shared wall's centre, plane x = 0
    _, F2 = _rows(s, x)
    assert sorted(set((F2.indices // 3).tolist())) == list(range(12, 22))


def test_the_double_bubbles_wall_centre_stays_and_its_null_modes_are_left_out():
    """Newton on the 44-facet double bubble from the two cubes: with the flat stars held, the
    shared wall's centre stays at its centre (it drifted to (0, 0.35, -0.10) in 7 steps
    without, collapsing its facets: 14 deg, then 0.03 deg) and the level converges (6 steps,
    smallest facet angle 42.96 deg, measured). At the end the two pressures are equal, the
    wall's centre is the one flat star whose in-plane directions are null in the Lagrangian:
    the dense reduced Hessian has exactly two eigenvalues below 1e-8 in magnitude (measured
    5e-17, 1.1e-16; the next 8.9e-3), and the true-minimum check, with them left out, gives the
    dense smallest eigenvalue of the rest."""
    sol = surface_driver.newton(double_bubble(resolution=0))
    assert sol.success, sol.message
    x = np.asarray(sol.scene.vertices)
    assert np.abs(x[22] - x[4:8].mean(axis=0)).max() < 1e-12     # round-off: 9e-17..2e-14
    assert sol.levels[0]["min_angle"] > 40.0                            # 42.96
    prob = SurfaceProblem(sol.scene)
    nu = np.array([sol.pressures[b] for b in prob.body_names])
    assert abs(nu[0] - nu[1]) < 1e-10 * nu[0]
    lin = prob.linearize(x, nu)
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(x))
    F = flat_star_rows(prob, x, lin.grad, lin.volume_jac, keep, hess=lin.hess)
    assert F.shape[0] == 2 and set((keep[F.indices] // 3).tolist()) == {22}
    g = gauged(prob, x, lin)
    H = g.hess.toarray()
    Z = sla.null_space(np.asarray(g.volume_jac))
    lam = np.linalg.eigvalsh(Z.T @ H @ Z)
    assert np.sum(np.abs(lam) < 1e-8) == 2
    rest = lam[np.abs(lam) >= 1e-8].min()
    Zp = sla.null_space(np.vstack([np.asarray(g.volume_jac), F.toarray()]))
    lam_p = np.linalg.eigvalsh(Zp.T @ H @ Zp)
    assert Zp.shape[1] == Z.shape[1] - 2 and abs(lam_p.min() - rest) < 1e-8 * rest
    assert abs(sol.levels[0]["min_reduced_eigenvalue"] - rest) < 1e-6 * rest
