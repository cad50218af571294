"""Helpers the test files share (plain functions; the fixtures are in tests/conftest.py).

Import them as a plain module, ``from helpers import fe_error``: pytest puts the tests directory
on ``sys.path`` (its default import mode), as for ``catalogue_cases``. Each helper only runs or
reads something; the checks stay in the tests.
"""

import re
import subprocess

import pytest

from lisfem.fe import FeError, load_fe


# --- the .fe reader's errors -------------------------------------------------------------------

def fe_error(text):
    """The :class:`lisfem.fe.FeError` that ``load_fe(text)`` raises (the test fails if it loads)."""
    with pytest.raises(FeError) as exc:
        load_fe(text)
    return exc.value


def line_of(text, needle):
    """``(line, column)``, both 1-based, of the first occurrence of ``needle`` in ``text``
    (raises AssertionError when it is not there)."""
    for k, ln in enumerate(text.splitlines(), 1):
        if needle in ln:
            return k, ln.index(needle) + 1
    raise AssertionError(needle)


# --- Surface Evolver (tests marked @pytest.mark.evolver: skipped without it, tests/conftest.py) --

def evolver_numbers(path, commands, timeout=300):
    """The numbers Surface Evolver prints on lines ``E <number>``, in order, when it runs the
    datafile ``path`` with ``commands`` (then ``q``); the tests print them with
    ``printf "E %.17g\\n", total_energy``."""
    out = subprocess.run(["evolver", str(path)], input=commands + "\nq\n", capture_output=True,
                         text=True, timeout=timeout).stdout
    return [float(x) for x in re.findall(r"(?m)^E (\S+)$", out)]
