"""The docs stay true: generated numbers are what the code computes, links stay in the repository.

The generated blocks of docs/ are accuracy results (errors against exact references, Newton
iteration counts) printed to a few significant digits; this test recomputes every block with
tools/gen_docs.py and compares at the printed precision (``gen_docs.mismatch``: round-off below
the last printed digit, which varies by machine, does not count). Timings are never generated.
"""

import pathlib
import re
import subprocess

import pytest

from helpers import load_script

ROOT = pathlib.Path(__file__).resolve().parents[1]
gen_docs = load_script("tools/gen_docs.py")

PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
# pages other branches write (issue 11): linked from here before they are merged
PENDING: set = set()     # links to pages still being written (none now)


def _tracked():
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out if (ROOT / p).is_file()]


def test_every_block_has_one_place():
    seen = {}
    for page in PAGES:
        text = page.read_text()
        for name in re.findall(r"<!-- BEGIN generated:([\w-]+) -->", text):
            assert text.count(f"<!-- END generated:{name} -->") == 1, (page, name)
            seen.setdefault(name, []).append(page.relative_to(ROOT).as_posix())
    for b in gen_docs.BLOCKS:
        assert seen.get(b.name) == [b.page], f"block {b.name}: expected once in {b.page}"
    assert set(seen) == {b.name for b in gen_docs.BLOCKS}, "a marker no generator writes"


@pytest.mark.parametrize("name", [b.name for b in gen_docs.BLOCKS])
def test_generated_block_is_up_to_date(name):
    block = next(b for b in gen_docs.BLOCKS if b.name == name)
    current = gen_docs.blocks_in((ROOT / block.page).read_text())[name]
    fresh = gen_docs.generate(name)
    why = gen_docs.mismatch(current, fresh)      # at the printed precision: any machine
    assert why is None, (f"{block.page} block {name} is stale ({why}): run "
                         f"python tools/gen_docs.py --only {name}")


def test_no_reference_outside_the_repository():
    for path in _tracked():
        if path.suffix not in {".py", ".md", ".fe", ".toml", ".txt", ".json", ""}:
            continue
        text = path.read_text(errors="replace")
        for bad in ("DESIGN" + ".md", "../" + "shared"):   # split: this file must not match
            assert bad not in text, f"{path.relative_to(ROOT)} mentions {bad}"


def test_relative_links_resolve_inside_the_repository():
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            dest = (page.parent / target).resolve()
            rel = dest.relative_to(ROOT).as_posix()   # raises if outside the repository
            assert dest.exists() or rel in PENDING, f"{page.name}: broken link {target}"
