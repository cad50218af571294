"""The whole run path at its edges: every outcome of ``lisfem run`` is exit 0 (solved), 1 (bad
input, named), or 3 (the solve did not converge), never 4 (internal error) and never an uncaught
exception. Specific cases first, then mutated bundled datafiles (hypothesis, derandomised)."""

from pathlib import Path

import pytest

from helpers import ROOT, UNREACHABLE_VOLUME_FE, run_cli

SLIDESTR = ROOT / "tests" / "fe_files" / "slidestr.fe"


def _no_equilibrium_fe(tmp_path) -> Path:
    """Surface Evolver's slidestr.fe with the constraint's content integrand ``log(x)*SHARP - y``
    (not the indefinite integral of y on the slide): the bubble's area has no equilibrium, and
    every element's pilot ends at the Newton iteration limit."""
    text = SLIDESTR.read_text()
    old = "c1: log(x)*SHARP - STEEP*x"
    assert text.count(old) == 1
    path = tmp_path / "slidestr_bad_content.fe"
    path.write_text(text.replace(old, "c1: log(x)*SHARP - y"))
    return path


def test_no_pilot_converging_is_exit_3(tmp_path):
    """UNREACHABLE_VOLUME_FE without a resolution: every element's pilot (accuracy target)
    fails, each with its reason (the linear pilot's KKT system singular; the arc pilot's either
    singular or, since the bordered solver falls back to one LU of the whole matrix, its Newton
    iterations at their limit: both are failed solves); one file, then the same among several
    files (named)."""
    path = tmp_path / "unreachable.fe"
    path.write_text(UNREACHABLE_VOLUME_FE)
    r = run_cli(["run", str(path), "-q"])
    assert r.code == 3, r.err
    assert r.err.startswith("lisfem: the solve did not converge: no element's pilot converged: "
                            "arc: pilot failed ("), r.err
    arc = r.err.split("arc: pilot failed (", 1)[1]
    assert arc.startswith(("KKT system singular", "maximum number of Newton iterations")), r.err
    assert "; linear: pilot failed (KKT system singular" in r.err
    assert "internal error" not in r.err and "Traceback" not in r.err
    r = run_cli(["run", str(path), str(path), "-q"])
    assert r.code == 3, r.err
    assert r.err.count(f"lisfem: {path}: the solve did not converge: no element's pilot "
                       f"converged: arc: pilot failed") == 2, r.err


@pytest.mark.slow
def test_no_pilot_converging_is_a_failed_solve_not_an_internal_error(tmp_path):
    """The case of the report: a content integrand without an equilibrium (the linear pilot
    alone, ~10 s of Newton iterations to their limit)."""
    path = _no_equilibrium_fe(tmp_path)
    r = run_cli(["run", str(path), "-q", "--element", "linear"])
    assert r.code == 3, r.err
    assert "lisfem: the solve did not converge: no element's pilot converged: linear: pilot " \
           "failed (maximum number of Newton iterations reached" in r.err
    assert "internal error" not in r.err and "Traceback" not in r.err


@pytest.mark.slow
def test_no_pilot_converging_among_several_files_names_the_file(tmp_path):
    """Every element's pilot (the default), and the several-files path that names the file."""
    path = _no_equilibrium_fe(tmp_path)
    r = run_cli(["run", str(path), str(ROOT / "datafiles" / "sessile_drop_2d.fe"), "-q"])
    assert r.code == 3, r.err
    assert f"lisfem: {path}: the solve did not converge: no element's pilot converged: " in r.err
    assert "arc: pilot failed" in r.err and "linear: pilot failed" in r.err
    assert "internal error" not in r.err


@pytest.mark.parametrize("extra", [[], ["--commands", "g 4"]])
@pytest.mark.parametrize("text, where, what", [
    ("STRING\nvertices\n1 0 0\n2 1 0\n", "4:1", "after the last vertex"),
    ("STRING\nSPACE_DIMENSION 2\n", "1:1", "and no vertices")])
def test_a_datafile_without_edges_is_bad_input(tmp_path, extra, text, where, what):
    """Found by the fuzzing (a file truncated in its VERTICES section): the default solve
    failed in ``max()`` of no chains, ``g`` in NumPy's bincount, both exit 4."""
    path = tmp_path / "no_edges.fe"
    path.write_text(text)
    r = run_cli(["run", str(path), "-q", *extra])
    assert r.code == 1, r.err
    assert r.err == (f"lisfem: {path}:{where}: the datafile defines no edges ({what}): lisfem "
                     f"evolves curves, so it needs an EDGES section with at least one edge\n")


def _edited(tmp_path, name, *edits) -> Path:
    """``datafiles/NAME`` with each ``(old, new)`` of ``edits`` replaced (each ``old`` once)."""
    text = (ROOT / "datafiles" / name).read_text()
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_failed_axisymmetric_solve_that_ends_through_the_axis_is_exit_3(tmp_path):
    """Found by the fuzzing: the substrate moved to y = 7 (the contact vertex is projected up
    there) and the first edge's tension doubled; Newton's last iterate has a vertex at a
    negative radius, which no scene can hold (exit 4 before: ValueError in the Solution)."""
    path = _edited(tmp_path, "sessile_drop_axi.fe",
                   ("substrate y = 0; wetting energy -cos(theta_young) * wetted area\n"
                    "formula: y = 0", "substrate\nformula: y = 7"),
                   ("  1    1   2  tension 1", "  1    1   2  tension 2"))
    r = run_cli(["run", str(path), "-q", "--resolution", "8"], ignore_saddles=True)
    assert r.code == 3, r.err
    assert r.err.startswith("lisfem: the solve did not converge: "), r.err
    assert "internal error" not in r.err


def test_an_initial_curve_that_cannot_be_refined_is_bad_input(tmp_path):
    """Found by the fuzzing: the apex moved to the substrate's height, (0, 0); the refined
    curve through the vertices passes through the axis (exit 4 before: ValueError of the
    refined Scene)."""
    path = _edited(tmp_path, "sessile_drop_axi.fe",
                   ("  1  0.000000000000  0.679211031344  constraint 1  landmark apex",
                    "  1  0.000000000000  0  constraint 1  landmark apex"))
    r = run_cli(["run", str(path), "-q", "--resolution", "8"])
    assert r.code == 1, r.err
    assert r.err.startswith("lisfem: the curves cannot be refined to 8 edges: axisymmetric "
                            "vertex 2 has a negative radius"), r.err


def test_lis_landmarks_without_the_oil_body_are_bad_input(tmp_path):
    """Found by the fuzzing: lis_droplet_2d.fe without its oil body still declares the LIS
    interfaces and landmarks, but the LIS measurements need two bodies (exit 4 before:
    ValueError in measure_lis)."""
    path = _edited(tmp_path, "lis_droplet_2d.fe", ("2  2  volume oil_volume  name oil\n", ""))
    r = run_cli(["run", str(path), "-q", "--resolution", "8"], ignore_saddles=True)
    assert r.code == 1, r.err
    assert r.err == ("lisfem: an LIS droplet scene (interfaces wg, ow, og; landmarks triple, "
                     "contact_ow, contact_og) has two bodies, droplet and oil; this one has 1\n")


# --- mutated bundled datafiles through the reader and `lisfem run` --------------------------

import os            # noqa: E402
import re            # noqa: E402
import tempfile      # noqa: E402

from hypothesis import HealthCheck, given, settings, strategies as st   # noqa: E402

from lisfem.evolver import FeError                                            # noqa: E402
from lisfem.evolver.datafile import load_datafile                           # noqa: E402

#: every bundled datafile (the examples and the test files), by name
SOURCES = {p.name: p.read_text() for p in sorted([*(ROOT / "datafiles").glob("*.fe"),
                                                 *(ROOT / "tests" / "fe_files").glob("*.fe")])}
#: what a token insertion inserts: operators, keywords, attributes, odd numbers and bytes
TOKENS = ["-", "+", "*", "/", "^", "(", ")", "{", "}", "=", ":=", ":", ",", ";", "\n", " ",
          "//", "/*", "*/", '"', "x", "y", "z", "pi", "sqrt(", "log(", "1e308", "-1", "0", "99",
          ".", "vertices", "edges", "faces", "bodies", "read", "constraint 1", "constraint 9",
          "fixed", "volume", "tension", "density", "pressure", "energy:", "content:", "e1:",
          "c1:", "global", "nonnegative", "boundary 1", "quantity", "method", "landmark",
          "interface", "AXISYMMETRIC", "SPACE_DIMENSION 3", "QUADRATIC", "PARAMETER", "g 5",
          "r", "hessian", "\x00", "é"]
#: what a number becomes
NUMBERS = ["0", "-1", "1", "2", "-0.5", "0.0", "1e308", "1e-300", "1e9", "100000", "3.5", "-2e3",
           "7"]
_NUMBER = re.compile(r"(?<![\w.])\d+\.?\d*(?:[eE][-+]?\d+)?")


def mutate(rng, text: str) -> str:
    """One to three random edits of a datafile's text (``rng``: a :class:`random.Random`):
    truncation, a line deleted, duplicated or swapped, a number replaced, a token inserted, a
    byte changed. Number and line edits keep most mutants readable, so they reach the solver."""
    for _ in range(rng.randint(1, 3)):
        lines = text.split("\n")
        kind = rng.randrange(7)
        if kind == 0 and text:                               # truncation
            text = text[:rng.randrange(len(text) + 1)]
        elif kind == 1 and len(lines) > 1:                   # a line deleted
            del lines[rng.randrange(len(lines))]
            text = "\n".join(lines)
        elif kind == 2:                                      # a line duplicated
            i = rng.randrange(len(lines))
            lines.insert(rng.randrange(len(lines) + 1), lines[i])
            text = "\n".join(lines)
        elif kind == 3 and len(lines) > 1:                   # two lines swapped
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
        elif kind == 4:                                      # a number replaced
            found = list(_NUMBER.finditer(text))
            if found:
                m = rng.choice(found)
                text = text[:m.start()] + rng.choice(NUMBERS) + text[m.end():]
        elif kind == 5:                                      # a token inserted
            i = rng.randrange(len(text) + 1)
            text = text[:i] + rng.choice(TOKENS) + text[i:]
        elif text:                                           # a byte changed
            b = bytearray(text.encode("utf-8"))
            b[rng.randrange(len(b))] = rng.randrange(256)
            text = b.decode("utf-8", "replace")
    return text


#: the run of a mutant: few edges (and few Newton steps with --commands), so each takes ~0.1-2 s
RUN_ARGS = (["--resolution", "8"], ["--commands", "g 4"])


def run_outcome(text: str, folder: str, extra) -> tuple:
    """``(reader, code, err)`` of one mutant: ``reader`` "ok" or "FeError" from
    :func:`lisfem.evolver.datafile.load_datafile` on the text (the reader of either model: a
    SOAPFILM file such as datafiles/corner_drop.fe is not a string file); ``code``, ``err``: ``lisfem run`` of it written to
    ``folder/mutant.fe`` (the exit code and standard error)."""
    try:
        load_datafile(text)
        reader = "ok"
    except FeError as exc:
        assert str(exc).startswith(f"{exc.path}:{exc.line}:"), str(exc)
        reader = "FeError"
    path = os.path.join(folder, "mutant.fe")
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    r = run_cli(["run", path, "-q", *extra], ignore_saddles=True)
    return reader, r.code, r.err


def check_outcome(text, reader, code, err, folder):
    """The contract: 0 solved, 1 bad input (said on stderr), 3 not converged (said); never 4
    or another code; the reader's rejection (``file:line:`` checked) is the run's exit 1."""
    where = f"exit {code}; stderr:\n{err}\n--- the mutant:\n{text}"
    assert code in (0, 1, 3), where
    assert "internal error" not in err and "Traceback" not in err, where
    if reader == "FeError":
        assert code == 1, where
    if code == 1:      # said (the reader's errors name the file: run_outcome checks them)
        assert err.startswith("lisfem: ") and len(err.strip()) > len("lisfem: "), where
    if code == 3:
        assert err.strip(), where


@pytest.fixture(scope="module")
def mutant_folder():
    with tempfile.TemporaryDirectory(prefix="lisfem-run-fuzz-") as d:
        yield d


def _fuzz_run(mutant_folder, rng, name, extra):
    text = mutate(rng, SOURCES[name])
    check_outcome(text, *run_outcome(text, mutant_folder, extra), mutant_folder)


_SETTINGS = dict(derandomize=True, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])


@settings(max_examples=100, **_SETTINGS)
@given(rng=st.randoms(use_true_random=False), name=st.sampled_from(sorted(SOURCES)),
       extra=st.sampled_from(RUN_ARGS))
def test_mutated_datafiles_exit_0_1_or_3(mutant_folder, rng, name, extra):
    _fuzz_run(mutant_folder, rng, name, extra)


@pytest.mark.slow
@settings(max_examples=400, **_SETTINGS)
@given(rng=st.randoms(use_true_random=False), name=st.sampled_from(sorted(SOURCES)),
       extra=st.sampled_from(RUN_ARGS))
def test_mutated_datafiles_exit_0_1_or_3_more(mutant_folder, rng, name, extra):
    _fuzz_run(mutant_folder, rng, name, extra)
