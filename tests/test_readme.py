"""README.md stays true: its set-up commands come first and its Python examples run."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
TEXT = README.read_text()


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
