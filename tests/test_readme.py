"""README.md stays true: its set-up commands come first and its Python examples run; the examples
moved from it to docs/python.md and docs/cli.md run (Python) and parse (command lines) too."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
TEXT = README.read_text()
#: the pages that hold what the front page leaves out: their examples are tested here too
MOVED = {name: (README.parent / "docs" / name).read_text() for name in ("python.md", "cli.md")}
#: "a front page of at most about 10 KB" (issue 32): the rest goes to docs/
MAX_README_BYTES = 10_240


def test_readme_opens_with_the_two_setup_commands():
    first_block = re.search(r"```bash\n(.*?)```", TEXT, re.S)
    assert first_block and TEXT.index(first_block.group(0)) < TEXT.index("\n## ")
    lines = [ln.split("#")[0].strip() for ln in first_block.group(1).splitlines() if ln.strip()]
    assert lines[0].startswith("pip install -e . && lisfem run datafiles/")
    assert lines[1] == 'pip install -e ".[test]" && pytest'
    datafile = lines[0].split("lisfem run ")[1].split()[0]
    assert (README.parent / datafile).is_file()


@pytest.mark.parametrize("k", range(len(re.findall(r"```python\n", TEXT))))
def test_python_examples_run(k, tmp_path, monkeypatch):
    block = re.findall(r"```python\n(.*?)```", TEXT, re.S)[k]
    monkeypatch.chdir(tmp_path)          # examples may write files (a sweep CSV)
    exec(compile(block, f"README.md python block {k}", "exec"), {})


def test_cli_example_runs_and_its_output_is_the_one_shown():
    # the output shown is written by tools/gen_docs.py (block readme_cli); tests/test_docs.py
    # compares it with a fresh run. Here: the example is a real command line lisfem accepts.
    cmds = re.findall(r"^\$ (lisfem .*)$", TEXT, re.M)
    assert cmds, "README shows no command-line example"
    from lisfem.cli import build_parser
    for cmd in cmds:
        args = build_parser().parse_args(cmd.split()[1:])
        datafile = getattr(args, "file", None) or getattr(args, "files", [None])[0]
        assert datafile is None or (README.parent / datafile).is_file(), cmd
    assert "<!-- BEGIN generated:readme_cli -->" in TEXT


def test_readme_is_a_front_page():
    size = len(TEXT.encode())
    assert size <= MAX_README_BYTES, (f"README.md is {size} bytes, over {MAX_README_BYTES}: "
                                      "move detail into a docs/ page and link it")


PAGE_BLOCKS = [(name, k) for name, text in MOVED.items()
               for k in range(len(re.findall(r"```python\n", text)))]


def test_moved_pages_have_examples():
    assert any(name == "python.md" for name, _ in PAGE_BLOCKS), "docs/python.md runs no example"
    assert re.search(r"^\$ lisfem ", MOVED["cli.md"], re.M), "docs/cli.md shows no command line"


@pytest.mark.parametrize("name,k", PAGE_BLOCKS, ids=[f"{n}-{k}" for n, k in PAGE_BLOCKS])
def test_moved_python_examples_run(name, k, tmp_path, monkeypatch):
    block = re.findall(r"```python\n(.*?)```", MOVED[name], re.S)[k]
    monkeypatch.chdir(tmp_path)
    exec(compile(block, f"docs/{name} python block {k}", "exec"), {})


@pytest.mark.parametrize("name", sorted(MOVED))
def test_moved_command_lines_are_accepted(name):
    """Each ``$ lisfem ...`` line of the page parses with lisfem's own parser, and the datafiles
    it names exist (what it prints is not shown there, so it is not run)."""
    import shlex

    from lisfem.cli import build_parser
    for cmd in re.findall(r"^\$ (lisfem .*)$", MOVED[name], re.M):
        args = build_parser().parse_args(shlex.split(cmd)[1:])
        files = getattr(args, "files", None) or [getattr(args, "file", None)]
        for f in files:
            assert f is None or (README.parent / f).is_file(), cmd
