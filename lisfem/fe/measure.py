"""Retired: the NumPy energy and volumes are :mod:`lisfem.integrals` (one source with the
assembly's element formulas). This name stays only until ``lisfem check`` (lisfem/cli.py)
imports :mod:`lisfem.integrals` itself."""

from lisfem.integrals import body_volumes, energy, point_term_value  # noqa: F401
