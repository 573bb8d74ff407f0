"""The layout of the tests: tests/mss tests the `mss` package alone (a broken search or CLI fails
no test there), so neither it nor what it imports reaches `layout_opt` or its command line."""

import ast

from tests.helpers import REPO

MSS_TESTS = REPO / "tests" / "mss"


def layout_opt_uses(source: str, script: bool = True) -> list[tuple[int, str]]:
    """(line, name) of each import of layout_opt in `source` and of each string that names it
    (`import_module`, `-m layout_opt.cli`), and (`script`) each string that runs `mss-layout`."""
    tree, uses = ast.parse(source), []
    prose = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Expr)}  # docstrings
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""] if node.level == 0 else []
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in prose:
            names = node.value.split()
        else:
            continue
        uses += [(node.lineno, name) for name in names if (script and name == "mss-layout") or name.split(".")[0] == "layout_opt"]
    return sorted(uses)


def test_the_scan_finds_every_way_to_reach_layout_opt():
    source = "import layout_opt\nfrom layout_opt.cli import main\nrun(['python', '-m', 'layout_opt.cli'])\nrun(['mss-layout', 'evaluate'])\n"
    assert layout_opt_uses(source) == [(1, "layout_opt"), (2, "layout_opt.cli"), (3, "layout_opt.cli"), (4, "mss-layout")]
    assert layout_opt_uses('"""Not layout_opt: see tests/layout_opt."""\nimport mss.scene\nimport layout_optimum\nrun("tests/layout_opt")\n') == []
    assert layout_opt_uses(source, script=False) == [(1, "layout_opt"), (2, "layout_opt.cli"), (3, "layout_opt.cli")]


def test_mss_tests_do_not_import_or_run_layout_opt():
    found = {path.name: uses for path in sorted(MSS_TESTS.glob("*.py")) if (uses := layout_opt_uses(path.read_text()))}
    assert found == {}, "move these tests to tests/layout_opt (they test the CLI or the search)"


def test_what_the_mss_tests_share_imports_no_layout_opt():
    """tests/helpers.py and tests/conftest.py (which tests/mss imports too) and the mss package
    itself: so nothing the mss tests import reaches layout_opt."""
    shared = [REPO / "tests" / "helpers.py", REPO / "tests" / "conftest.py", *sorted((REPO / "mss").rglob("*.py"))]
    found = {str(path.relative_to(REPO)): uses for path in shared if (uses := layout_opt_uses(path.read_text(), script=False))}
    assert found == {}
