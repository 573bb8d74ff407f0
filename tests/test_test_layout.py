"""The layout of the tests: tests/mss tests the `mss` package alone (a broken search or CLI fails
no test there), so it neither imports `layout_opt` nor runs its command line."""

import ast
import json
import subprocess
import sys

from tests.helpers import REPO

MSS_TESTS = REPO / "tests" / "mss"


def layout_opt_uses(source: str) -> list[tuple[int, str]]:
    """(line, name) of each import of layout_opt in `source`, and of each string that runs it
    (`-m layout_opt.cli`, the `mss-layout` script)."""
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
        uses += [(node.lineno, name) for name in names if name == "mss-layout" or name.split(".")[0] == "layout_opt"]
    return sorted(uses)


def test_the_scan_finds_every_way_to_reach_layout_opt():
    source = "import layout_opt\nfrom layout_opt.cli import main\nrun(['python', '-m', 'layout_opt.cli'])\nrun(['mss-layout', 'evaluate'])\n"
    assert layout_opt_uses(source) == [(1, "layout_opt"), (2, "layout_opt.cli"), (3, "layout_opt.cli"), (4, "mss-layout")]
    assert layout_opt_uses('"""Not layout_opt: see tests/layout_opt."""\nimport mss.scene\nimport layout_optimum\nrun("tests/layout_opt")\n') == []


def test_mss_tests_do_not_import_or_run_layout_opt():
    found = {path.name: uses for path in sorted(MSS_TESTS.glob("*.py")) if (uses := layout_opt_uses(path.read_text()))}
    assert found == {}, "move these tests to tests/layout_opt (they test the CLI or the search)"


def test_what_the_mss_tests_share_leaves_layout_opt_unloaded():
    """tests/helpers.py and tests/conftest.py (shared with tests/mss), in a fresh interpreter:
    nothing they import reaches layout_opt."""
    driver = "import json, sys\nimport tests.conftest, tests.helpers\n" \
             "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'layout_opt')))"
    done = subprocess.run([sys.executable, "-c", driver], cwd=REPO, capture_output=True, text=True, check=True)
    assert json.loads(done.stdout.splitlines()[-1]) == []
