"""The ways in: ``lisfem --version`` and ``python -m lisfem`` (the ``lisfem`` command)."""

import tomllib

from helpers import ROOT, UNDEFINED_VERTEX_FE, run_cli, run_python

import lisfem
from lisfem.cli import lisfem_version

PYPROJECT_VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_version_is_the_projects():
    assert lisfem_version() == PYPROJECT_VERSION == lisfem.__version__


def test_version_option_prints_it_and_exits_0(capsys):
    r = run_cli(["--version"])
    assert r.code == 0 and r.err == ""
    assert capsys.readouterr().out == f"lisfem {PYPROJECT_VERSION}\n"


def test_python_m_lisfem_is_the_command(tmp_path):
    p = run_python("-m", "lisfem", "--version")
    assert (p.returncode, p.stdout, p.stderr) == (0, f"lisfem {PYPROJECT_VERSION}\n", "")
    p = run_python("-m", "lisfem", "check", "datafiles/sessile_drop_2d.fe")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("datafiles/sessile_drop_2d.fe: ok: string model")
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    p = run_python("-m", "lisfem", "check", str(bad))
    assert p.returncode == 1 and f"{bad}:7:5: vertex 3 is not defined" in p.stdout
    p = run_python("-m", "lisfem")                       # no subcommand: a usage error
    assert p.returncode == 2 and "usage: lisfem" in p.stderr
