"""The package's imports run one way, down the pipeline (docs/architecture.md).

Every import counts: module level, inside functions and under ``TYPE_CHECKING``.
The test builds the import graph of ``savgs_rig`` from the source (ast) and fails on
an import cycle between modules or on an import from a lower layer to a higher one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "savgs_rig"

#: Layers from the bottom up; a module may import its own layer and those below.
LAYERS = [
    ("savgs_rig.elementwise", "savgs_rig.errors", "savgs_rig.paths", "savgs_rig.signals",
     "savgs_rig.threads", "savgs_rig.yaml_input"),
    ("savgs_rig.vehicle",),
    ("savgs_rig.model",),
    ("savgs_rig.hardware",),
    ("savgs_rig.control",),
    ("savgs_rig.sim",),
    ("savgs_rig.results",),
    ("savgs_rig.scenario",),
    ("savgs_rig.runner",),
    ("savgs_rig.studies",),
    ("savgs_rig.bench",),
    ("savgs_rig.cli",),
]


def _modules() -> dict[str, Path]:
    out = {}
    for f in PKG.rglob("*.py"):
        parts = f.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = f
    return out


def _imports(name: str, f: Path, modules: dict[str, Path]) -> set[str]:
    package = name if f.name == "__init__.py" else name.rpartition(".")[0]
    deps = set()
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                full = f"{mod}.{a.name}"
                deps.add(full if full in modules else mod)
        elif isinstance(node, ast.Import):
            deps.update(a.name for a in node.names)
    return {d for d in deps if d in modules and d != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, f, modules) for name, f in modules.items()}


def _layer(name: str) -> int | None:
    for i, prefixes in enumerate(LAYERS):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            return i
    return None


def test_every_module_has_a_layer():
    # The package's own __init__ is the only module outside the layers (it imports
    # nothing of the package).
    unplaced = [m for m in _graph() if m != "savgs_rig" and _layer(m) is None]
    assert unplaced == []
    assert _graph()["savgs_rig"] == set()


def test_no_import_runs_up_the_layers():
    upward = [(m, d) for m, deps in _graph().items() for d in deps
              if m != "savgs_rig" and _layer(d) > _layer(m)]
    assert upward == [], "imports from a lower layer to a higher one: " + ", ".join(
        f"{m} -> {d}" for m, d in upward)


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for d in sorted(graph[n]):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state and (cycle := visit(d)):
                return cycle
        state[n] = 2
        stack.pop()
        return None

    for n in sorted(graph):
        if n not in state and (cycle := visit(n)):
            pytest.fail("import cycle: " + " -> ".join(cycle))


def test_the_checks_see_imports_inside_functions_and_type_checking(tmp_path):
    # The graph must count an import inside a function and one under TYPE_CHECKING:
    # check the parser on a module written here.
    src = tmp_path / "m.py"
    src.write_text("from typing import TYPE_CHECKING\n"
                   "if TYPE_CHECKING:\n    from savgs_rig import cli\n"
                   "def f():\n    from savgs_rig.runner import execute\n")
    mods = {"savgs_rig.cli": src, "savgs_rig.runner": src, "savgs_rig.x": src}
    assert _imports("savgs_rig.x", src, mods) == {"savgs_rig.cli", "savgs_rig.runner"}
