"""Package-level checks: public names, isolation from the rest of the project, tested docstrings."""

from __future__ import annotations

import ast
import doctest
import importlib
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import identification

PACKAGE_DIR = Path(identification.__file__).parent
MODULES = sorted(m.name for m in pkgutil.iter_modules([str(PACKAGE_DIR)]))
ALLOWED_ROOTS = {"numpy", "scipy", "identification", "__future__"} | set(sys.stdlib_module_names)


def test_all_names_exist_and_are_documented() -> None:
    for name in identification.__all__:
        obj = getattr(identification, name)
        assert inspect.getdoc(obj), f"{name} has no docstring"


def test_imports_nothing_from_the_rest_of_the_project() -> None:
    code = (
        "import sys, identification\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in {'physinv', 'casadi', 'cvxpy'})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("module", MODULES)
def test_sources_import_only_numpy_scipy_stdlib(module: str) -> None:
    tree = ast.parse((PACKAGE_DIR / f"{module}.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            roots = {"identification"} if node.level else {(node.module or "").split(".")[0]}
        else:
            continue
        assert roots <= ALLOWED_ROOTS, f"{module}.py imports {roots - ALLOWED_ROOTS}"


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples(module: str) -> None:
    mod = importlib.import_module(f"identification.{module}")
    result = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
