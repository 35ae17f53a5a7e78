"""Every public function and method with arguments documents them in numpydoc form (a ``Parameters`` section),
and every module says what it is."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "rbcsed"


def _public_functions(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            yield node.name, node
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("_"):
                    yield f"{node.name}.{item.name}", item


def test_public_functions_have_a_parameters_section():
    missing = []
    for path in sorted(SRC.rglob("*.py")):
        if "cli" in path.relative_to(SRC).parts:  # argparse handlers take the parsed command line only
            continue
        for name, fn in _public_functions(ast.parse(path.read_text())):
            args = [a.arg for a in fn.args.args + fn.args.kwonlyargs if a.arg not in ("self", "cls")]
            if args and "Parameters\n" not in (ast.get_docstring(fn) or ""):
                missing.append(f"{path.relative_to(SRC)}:{fn.lineno} {name}")
    assert not missing, "no numpydoc Parameters section:\n" + "\n".join(missing)


def test_every_module_has_a_docstring():
    bare = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py") if not ast.get_docstring(ast.parse(p.read_text()))
            and p.name != "__main__.py"]
    assert not bare, bare
