"""``lisfem run A.fe B.fe ...`` and ``lisfem check A.fe B.fe ...``: several files in one process,
each reported, the exit code the highest of the files' codes, outputs per file."""

import json
import os

import pytest

from helpers import UNDEFINED_VERTEX_FE, UNREACHABLE_VOLUME_FE, run_cli, run_python

HERE = os.path.dirname(__file__)
FE = os.path.join(HERE, "fe_files")
BUBBLE = os.path.join(FE, "bubble.fe")
SESSILE = os.path.join(FE, "sessile2d.fe")
FAST = ["--resolution", "16"]


def _numbers(path):
    data = json.loads(open(path).read())
    return data["energy"], {b: v["pressure"] for b, v in data["bodies"].items()}


def test_each_file_is_solved_and_reported_with_its_own_json(tmp_path):
    pattern = str(tmp_path / "{name}.json")
    code, text, err = run_cli(["run", BUBBLE, SESSILE, *FAST, "--json", pattern])
    assert code == 0, err
    for path in (BUBBLE, SESSILE):
        assert f"{path}: string model" in text          # each file's summary, in order
    assert text.index(BUBBLE) < text.index(SESSILE)
    assert text.rstrip().endswith("2 files: 2 ok")
    for path in (BUBBLE, SESSILE):
        name = os.path.splitext(os.path.basename(path))[0]
        data = json.loads((tmp_path / f"{name}.json").read_text())
        assert data["input"] == os.path.abspath(path)
    # nothing carries over from one file to the next: the second file's numbers are those of
    # a process that ran it alone
    alone = tmp_path / "alone.json"
    code, _, err = run_cli(["run", SESSILE, *FAST, "--json", str(alone), "-q"])
    assert code == 0, err
    energy, pressures = _numbers(tmp_path / "sessile2d.json")
    energy_alone, pressures_alone = _numbers(alone)
    assert energy == pytest.approx(energy_alone, rel=1e-12)
    assert pressures.keys() == pressures_alone.keys()
    for body in pressures:
        assert pressures[body] == pytest.approx(pressures_alone[body], rel=1e-10)


def test_a_file_that_does_not_read_is_reported_and_the_others_still_run(tmp_path):
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    pattern = str(tmp_path / "out-{name}.json")
    code, text, err = run_cli(["run", BUBBLE, str(bad), SESSILE, *FAST, "--json", pattern])
    assert code == 1
    assert f"{bad}:7:5: vertex 3 is not defined" in err          # the reader's error, by file
    assert f"{BUBBLE}: string model" in text and f"{SESSILE}: string model" in text
    assert (tmp_path / "out-bubble.json").exists() and (tmp_path / "out-sessile2d.json").exists()
    assert not (tmp_path / "out-bad.json").exists()
    assert "3 files: 2 ok, 1 input or output error" in text


def test_the_exit_code_is_the_highest_of_the_files_codes(tmp_path):
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    stuck = tmp_path / "stuck.fe"
    stuck.write_text(UNREACHABLE_VOLUME_FE)   # exit code 3 on its own
    missing = tmp_path / "missing.fe"
    code, text, err = run_cli(["run", str(stuck), str(bad), BUBBLE, str(missing),
                               "--resolution", "2", "-q"])
    assert code == 3                        # not converged (3) above input errors (1)
    assert "stuck.fe: the solve failed" in err and "bad.fe:7:5" in err
    assert str(missing) in err              # a file that is not there is named too
    assert text == ""                       # -q: no summaries, no closing line
    code, _, err = run_cli(["run", BUBBLE, str(bad), "--resolution", "2", "-q"])
    assert code == 1 and "bad.fe:7:5" in err


def test_several_files_need_a_name_pattern_for_outputs(tmp_path):
    out = str(tmp_path / "r.json")
    code, text, err = run_cli(["run", BUBBLE, SESSILE, "--json", out])
    assert code == 2 and "{name}" in err and text == ""
    assert not os.path.exists(out)
    # two files of the same name would write the same output
    other = tmp_path / "sub"
    other.mkdir()
    (other / "bubble.fe").write_text(open(BUBBLE).read())
    code, _, err = run_cli(["run", BUBBLE, str(other / "bubble.fe"), "--json",
                            str(tmp_path / "{name}.json")])
    assert code == 2 and "bubble" in err
    # without outputs the same name twice is fine
    code, text, err = run_cli(["run", BUBBLE, BUBBLE, *FAST, "-q"])
    assert code == 0, err


def test_check_reports_every_file(tmp_path):
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    code, text, _ = run_cli(["check", BUBBLE, str(bad), SESSILE])
    assert code == 1
    lines = text.splitlines()
    assert lines[0].startswith(f"{BUBBLE}: ok: string model")
    assert any(ln.startswith(f"{bad}:7:5: vertex 3 is not defined") for ln in lines)
    assert any(ln.startswith(f"{SESSILE}: ok: string model") for ln in lines)
    code, text, _ = run_cli(["check", BUBBLE, SESSILE])
    assert code == 0 and text.count(": ok: ") == 2


def test_the_console_entry_exits_with_the_code_and_flushes_its_output(tmp_path):
    """``python -m lisfem.cli`` (the console script's path: exit without teardown) keeps the
    exit code and every line written, to a pipe too."""
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    r = run_python("-m", "lisfem.cli", "check", BUBBLE, str(bad), SESSILE, timeout=120)
    assert r.returncode == 1, r.stderr
    assert r.stdout.count(": ok: ") == 2 and "bad.fe:7:5" in r.stdout
    r = run_python("-m", "lisfem.cli", "check", BUBBLE, timeout=120)
    assert r.returncode == 0 and r.stdout.count("\n") >= 3, r.stderr
