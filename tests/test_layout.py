"""The package layout: layers that import only what they may, no cycles, modules of one job."""

from __future__ import annotations

import ast
import graphlib
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

import qpshare

ROOT = Path(qpshare.__file__).resolve().parent
MAX_LINES = 500
FORBIDDEN = ("qpshare.sim", "qpshare.apps", "matplotlib", "pandas", "tqdm")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}
LAZY = {
    n for n, p in MODULES.items() if p.name == "__init__.py" and "lazy_exports(" in p.read_text()
}
"""Packages whose names are re-exported lazily: importing from them hides the real module."""


def _loaded_by(layer: str) -> list[str]:
    """Every module in ``sys.modules`` after importing each module of ``layer`` afresh."""
    names = sorted(m for m in MODULES if m == layer or m.startswith(layer + "."))
    code = (
        "import importlib, json, sys\n"
        f"for name in {names!r}:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded: list[str] = json.loads(out.stdout)
    return loaded


@pytest.mark.parametrize("layer", ["qpshare.control", "qpshare.planning"])
def test_what_runs_on_a_chair_imports_no_simulator_apps_or_plotting(layer: str) -> None:
    loaded = _loaded_by(layer)
    assert any(m.startswith(layer + ".") for m in loaded)
    bad = [m for m in loaded if any(m == f or m.startswith(f + ".") for f in FORBIDDEN)]
    assert bad == [], f"{layer} pulls in {bad}"


def _type_checking_blocks(tree: ast.Module) -> set[int]:
    return {
        id(n)
        for block in tree.body
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for n in ast.walk(block)
    }


def _lazy_name(package: str, name: str) -> str | None:
    """The module a lazy package re-exports ``name`` from, or None."""
    names: dict[str, str] = getattr(importlib.import_module(package), "_NAMES", {})
    module = names.get(name)
    if module is None:
        return None
    return package + module if module.startswith(".") else module


def _imports(path: Path) -> set[str]:
    """The qpshare modules one file imports, anywhere in it (functions and TYPE_CHECKING too).

    A name imported from a lazy package counts as an import of the module it comes from; a lazy
    package's own TYPE_CHECKING block only declares its re-exports and is left out.
    """
    out: set[str] = set()
    tree = ast.parse(path.read_text())
    skip = _type_checking_blocks(tree) if _module_name(path) in LAZY else set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("qpshare"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("qpshare"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                lazy = _lazy_name(node.module, alias.name) if node.module in LAZY else None
                out.add(sub if sub in MODULES else lazy or node.module)
    return out


def _lazy_imports(path: Path) -> list[str]:
    """Names this file imports through a lazy package's re-exports."""
    return [
        f"{node.module}.{alias.name}"
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.ImportFrom) and node.module in LAZY
        for alias in node.names
        if _lazy_name(node.module, alias.name) is not None
    ]


def test_modules_import_modules_not_the_lazy_re_exports_of_a_layer() -> None:
    offenders = {name: _lazy_imports(path) for name, path in MODULES.items() if name not in LAZY}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_no_import_cycles() -> None:
    graph = {name: {t for t in _imports(path) if t != name} for name, path in MODULES.items()}
    graphlib.TopologicalSorter(graph).prepare()  # raises CycleError naming the cycle


def test_the_cycle_check_finds_a_cycle() -> None:
    with pytest.raises(graphlib.CycleError):
        graphlib.TopologicalSorter({"a": {"b"}, "b": {"c"}, "c": {"a"}}).prepare()


def test_no_module_over_the_size_rule() -> None:
    sizes = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    assert {n: s for n, s in sizes.items() if s > MAX_LINES} == {}


def test_every_layer_re_exports_what_its_modules_define() -> None:
    for package in ("qpshare", "qpshare.control", "qpshare.planning", "qpshare.sim"):
        mod = __import__(package, fromlist=["__all__"])
        for name in mod.__all__:
            assert getattr(mod, name) is not None, f"{package}.{name}"
