"""lisfem.assembly.gram: solves with the rows' Gram matrix A A^T, sparse where it pays.

Fast: on the rows of the LIS droplet held in its meridian planes (every vertex on a level set,
two dense volume rows) the sparse LU's solution agrees with NumPy's dense least squares within
the round-off bound of the Gram matrix's condition number (15 eps cond: both are round-off
limited, and their difference, 0.4 to 4 eps cond, varies with the perturbation seed); dependent rows and small row sets
take the dense least-squares path itself.
"""

import functools
import math

import numpy as np
import scipy.sparse as sp

import lisfem
from lisfem.assembly.gram import SPARSE_ROWS, dense_gram, gram_solve
from lisfem.assembly.surface_boundary import surface_problem
from lisfem.solver import surface_driver, tangential

D = math.radians
EPS = np.finfo(float).eps


@functools.lru_cache(maxsize=None)
def _droplet_rows(refinements):
    """The droplet's rows after ``refinements`` levels, built once per session (two tests
    read them; neither changes them)."""
    s = lisfem.lis_droplet("surface", theta_o=D(40), theta_w=D(160), theta_g=D(160),
                           theta_ow_cb=D(15), theta_og_cb=D(15), droplet_volume=1.0,
                           oil_volume=0.02, meridians=True)
    for _ in range(refinements):
        s = surface_driver.refine_level(s)
    _, A, _ = tangential._rows(surface_problem(s), s.vertices)
    return A


def test_sparse_solve_agrees_with_dense_least_squares_on_meridian_rows():
    A = _droplet_rows(1)                          # 432 facets: 278 rows, 687 unknowns
    assert A.shape[0] >= SPARSE_ROWS
    rng = np.random.default_rng(0)
    for F in (A @ rng.standard_normal(A.shape[1]), rng.standard_normal(A.shape[0])):
        y = gram_solve(A, F)
        G = dense_gram(A)
        y0 = np.linalg.lstsq(G, F, rcond=None)[0]
        # both solve a nonsingular system: they differ by round-off amplified by cond(G)
        # measured 0.44-4.0 of eps cond (unperturbed and --perturb seeds 0-3)
        bound = 15 * EPS * np.linalg.cond(G)
        assert np.linalg.norm(y - y0) <= bound * np.linalg.norm(y0)
        # backward error: measured 1e-4 to 0.020 of eps |G| |y| (the same runs)
        assert np.linalg.norm(G @ y - F) <= 0.07 * EPS * np.linalg.norm(G, 2) * np.linalg.norm(y)


def test_dependent_rows_take_the_dense_least_squares_solution():
    A = _droplet_rows(1)
    A2 = sp.vstack([A, A[5]], format="csr")        # a repeated row: A A^T singular
    F = A2 @ np.random.default_rng(1).standard_normal(A2.shape[1])
    assert np.array_equal(gram_solve(A2, F), np.linalg.lstsq(dense_gram(A2), F, rcond=None)[0])


def test_few_rows_take_the_dense_path():
    A = sp.csr_matrix(np.random.default_rng(2).standard_normal((SPARSE_ROWS - 1, 200)))
    F = np.ones(SPARSE_ROWS - 1)
    assert np.array_equal(gram_solve(A, F), np.linalg.lstsq(dense_gram(A), F, rcond=None)[0])
