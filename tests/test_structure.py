"""The code's shape, as docs/architecture.md states it: checked so that it stays that way.

* every module of ``factorwind/estimation`` is at most ~300 lines and every function there at most 60;
* no module imports another module's private names;
* the public API of ``factors`` and ``factorwind.estimation`` is fully annotated (mypy, run by CI's
  ``.ci/run``, checks the annotations against the code);
* ``factors`` never imports ``factorwind``.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ESTIMATION = sorted((ROOT / "factorwind" / "estimation").glob("*.py"))
ALL = sorted((ROOT / "factorwind").rglob("*.py")) + sorted((ROOT / "factors").glob("*.py"))


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _functions(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield node


@pytest.mark.parametrize("path", ESTIMATION, ids=lambda p: p.name)
def test_estimation_modules_and_functions_are_small(path):
    assert len(path.read_text().splitlines()) <= 310, path
    long = [(f.name, f.end_lineno - f.lineno + 1) for f in _functions(_tree(path)) if f.end_lineno - f.lineno >= 60]
    assert not long, long


def test_no_module_imports_private_names_of_another():
    found = []
    for path in ALL:
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("factorwind",
                                                                                                 "factors"):
                found += [f"{path.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, found


def _public_defs(path: Path):
    tree = _tree(path)
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            yield node.name, node
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and (not item.name.startswith("_") or item.name == "__init__"):
                    yield f"{node.name}.{item.name}", item


@pytest.mark.parametrize("path", sorted((ROOT / "factors").glob("*.py")) + ESTIMATION,
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_public_api_is_annotated(path):
    missing = []
    for name, fn in _public_defs(path):
        args = [a for a in fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs if a.arg not in ("self", "cls")]
        if any(a.annotation is None for a in args) or (fn.returns is None and fn.name != "__init__"):
            missing.append(name)
    assert not missing, missing


def test_factors_never_import_factorwind():
    for path in sorted((ROOT / "factors").glob("*.py")):
        for node in ast.walk(_tree(path)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split(".")[0] == "factorwind" for n in names), path
