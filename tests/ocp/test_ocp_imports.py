"""The engine's modules import each other without a circle.

Every import counts: at module level, under ``TYPE_CHECKING`` and inside functions (a
deferred import hides a circle from the interpreter, not from the reader).
"""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

import pytest

import gpmform.ocp

OCP = Path(gpmform.ocp.__file__).parent


def import_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (relative or absolute), by AST."""
    mods = {p.stem for p in package.glob("*.py")}
    absolute = f"gpmform.{package.name}."
    graph: dict[str, set[str]] = {}
    for path in package.glob("*.py"):
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                names = [node.module] if node.module else [a.name for a in node.names]
                deps.update(n.split(".")[0] for n in names)
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(absolute):
                deps.add(node.module[len(absolute) :].split(".")[0])
            elif isinstance(node, ast.Import):
                deps.update(
                    a.name[len(absolute) :].split(".")[0]
                    for a in node.names
                    if a.name.startswith(absolute)
                )
        graph[path.stem] = (deps & mods) - {path.stem}
    return graph


def test_the_graph_sees_every_kind_of_import(tmp_path):
    pkg = tmp_path / "ocp"
    pkg.mkdir()
    (pkg / "a.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n"
    )
    (pkg / "b.py").write_text("def f():\n    from gpmform.ocp.c import C\n")
    (pkg / "c.py").write_text("from . import a\n")
    graph = import_graph(pkg)
    assert graph == {"a": {"b"}, "b": {"c"}, "c": {"a"}}
    with pytest.raises(graphlib.CycleError):
        graphlib.TopologicalSorter(graph).prepare()


def test_no_import_circle_in_the_engine():
    graph = import_graph(OCP)
    assert {"transcription", "solution"} <= set(graph)
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        pytest.fail(f"import circle in gpmform.ocp: {' -> '.join(exc.args[1])}")
