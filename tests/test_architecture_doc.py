"""docs/architecture.md's map matches the code: every module it names exists, in the folder it
names, and every folder and module of ``lisfem/`` is on it, in the order of the stages.

The map is the first ``text`` block of the page. Its grammar: text in parentheses is a comment;
a token ``name/`` is a folder of ``lisfem/`` and starts that folder's entry; a bare identifier is
a module of the entry it stands in (an entry continues on the following lines until the next
folder, a comment line or a blank line); every other token (an arrow) is drawing. The first
lines are the flow of a solve (folders only); the rest is the stack, top first.
"""

import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "architecture.md"
PACKAGE = ROOT / "lisfem"
IDENT = re.compile(r"[a-z_][a-z0-9_]*")


def _stages() -> tuple:
    """``STAGES`` of tests/test_imports.py (bottom first), read without importing it."""
    tree = ast.parse((ROOT / "tests" / "test_imports.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "STAGES"
                                                for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise AssertionError("tests/test_imports.py defines no STAGES")


def parse_map(text: str):
    """``(flow, entries, stray)``: the folders of the flow lines in order; the stack's entries,
    ``[(folder, [modules])]`` top first; words standing in no entry (each an error)."""
    block = re.search(r"```text\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no ```text block (the map)"
    flow, entries, stray = [], [], []
    current = None
    in_stack = False
    for line in block.group(1).splitlines():
        comment_only = line.strip().startswith("(")
        code = re.sub(r"\([^()]*\)", " ", line)
        if not code.strip():
            if comment_only and flow:        # the comment that opens the stack
                in_stack = True
            current = None
            continue
        for token in code.split():
            if token.endswith("/") and IDENT.fullmatch(token[:-1]):
                if in_stack:
                    current = (token[:-1], [])
                    entries.append(current)
                else:
                    flow.append(token[:-1])
            elif IDENT.fullmatch(token):
                if current is None:
                    stray.append(token)
                else:
                    current[1].append(token)
    return flow, entries, stray


FLOW, ENTRIES, STRAY = parse_map(PAGE.read_text())


def _folders() -> set:
    return {p.parent.name for p in PACKAGE.glob("*/__init__.py")}


def _modules(folder: str) -> set:
    return {p.stem for p in (PACKAGE / folder).glob("*.py") if not p.stem.startswith("__")}


def test_the_map_has_the_flow_and_the_stack():
    assert FLOW == ["model", "mesh", "assembly", "solver", "accuracy", "studies"], FLOW
    assert ENTRIES, "the map shows no stack"
    assert not STRAY, f"words on the map outside any folder's entry: {STRAY}"


def test_every_name_on_the_map_exists():
    for folder, modules in ENTRIES:
        assert (PACKAGE / folder / "__init__.py").is_file(), \
            f"the map names {folder}/: no such package"
        missing = [m for m in modules if not (PACKAGE / folder / f"{m}.py").is_file()]
        assert not missing, f"the map names modules {folder}/ does not have: {missing}"
        assert len(set(modules)) == len(modules), f"{folder}/ names a module twice"


def test_every_folder_and_module_is_on_the_map():
    on_map = [f for f, _ in ENTRIES]
    assert len(set(on_map)) == len(on_map), f"a folder appears twice on the map: {on_map}"
    assert set(on_map) == _folders(), (
        f"folders of lisfem/ not on the map: {sorted(_folders() - set(on_map))}; "
        f"on the map but not in lisfem/: {sorted(set(on_map) - _folders())}")
    for folder, modules in ENTRIES:
        absent = sorted(_modules(folder) - set(modules))
        assert not absent, f"modules of lisfem/{folder}/ missing from the map: {absent}"


def test_the_stack_is_in_the_order_of_the_stages():
    assert [f for f, _ in ENTRIES] == list(reversed(_stages())), (
        "the map's stack (top first) differs from tests/test_imports.py STAGES (bottom first)")


def test_the_parser_sees_a_stray_word_and_a_wrong_module():
    flow, entries, stray = parse_map("```text\n(flow)\nmodel/ --> mesh/\n\n(stack)\n"
                                     "oops\nmesh/  topology (a comment) nosuch\n```")
    assert flow == ["model", "mesh"] and stray == ["oops"]
    assert entries == [("mesh", ["topology", "nosuch"])]
