"""Test-suite options and markers.

``--perturb=EPS[:SEED]`` runs the suite in lisfem's round-off perturbation mode
(:mod:`lisfem.runtime.roundoff`; the same as setting ``LISFEM_PERTURB=EPS:SEED``): builders'
coordinates, initial guesses and the order of the assembly's sums change by a seeded relative
amount ``EPS``, as another CPU, BLAS or JAX version changes the last digits. Every test must
pass under any seed at ``EPS = 1e-13`` (docs/accuracy.md, "Round-off").

``@pytest.mark.evolver`` marks a test (or, as ``pytestmark``, a module) that runs Surface
Evolver: it is skipped when no ``evolver`` is on the PATH. The helpers the test files share
are plain functions in ``tests/helpers.py`` (docs/testing.md).
"""

import os
import shutil

import pytest

from lisfem.runtime import roundoff

#: the skip reason of an ``evolver``-marked test on a machine without Surface Evolver
NO_EVOLVER = "no Surface Evolver (evolver) on the PATH"


def pytest_addoption(parser):
    parser.addoption("--perturb", default=None, metavar="EPS[:SEED]",
                     help=f"round-off perturbation mode (sets {roundoff.ENV}; e.g. 1e-13:1)")


def pytest_configure(config):
    config.addinivalue_line("markers", "evolver: runs Surface Evolver; skipped without an "
                                       "`evolver` on the PATH")
    value = config.getoption("--perturb")
    if value:
        os.environ[roundoff.ENV] = value     # subprocesses (the CLI tests) inherit it
    roundoff.settings()                      # a malformed value fails here, before any test


def pytest_report_header(config):
    s = roundoff.settings()
    return f"{roundoff.ENV}: " + ("off" if s is None else f"eps={s[0]:g} seed={s[1]}")


def pytest_collection_modifyitems(config, items):
    if shutil.which("evolver") is None:
        skip = pytest.mark.skip(reason=NO_EVOLVER)
        for item in items:
            if item.get_closest_marker("evolver"):
                item.add_marker(skip)
