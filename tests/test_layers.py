"""The package's layers only point down, there is no import cycle, and every subpackage says what it is for."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "package_graph.py"


@pytest.fixture(scope="module")
def graph_tool():
    if not TOOL.exists():
        pytest.skip("tools/package_graph.py is not in this checkout")
    spec = importlib.util.spec_from_file_location("package_graph", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_imports_only_point_down_and_form_no_cycle(graph_tool) -> None:
    mods = graph_tool.modules()
    graph = graph_tool.imports(mods)
    assert graph_tool.problems(graph) == []
    # the hardware client never imports the emulator; batch and ports never the CLI layer
    for mod, deps in graph.items():
        pkg = graph_tool.package(mod)
        for dep in deps:
            if pkg == "hardware":
                assert graph_tool.package(dep) != "emulator", (mod, dep)
            if pkg in ("batch", "ports", "workflows"):
                assert graph_tool.package(dep) != "commands", (mod, dep)


def test_checker_sees_upward_lazy_imports_and_cycles(graph_tool) -> None:
    """The check is not vacuous: an upward import inside a function and a two-module cycle are both found."""
    graph = {"suturecli.planning.arc": {"suturecli.figures.kit"},
             "suturecli.figures.kit": {"suturecli.figures.pool"}, "suturecli.figures.pool": {"suturecli.figures.kit"}}
    found = graph_tool.problems(graph)
    assert any("planning.arc -> suturecli.figures.kit" in p for p in found)
    assert any(p.startswith("import cycle") and "figures.pool" in p for p in found)


def test_no_module_over_400_lines_and_every_subpackage_documented(graph_tool) -> None:
    for name, path in graph_tool.modules().items():
        lines = len(path.read_text(encoding="utf-8").splitlines())
        assert lines <= 400, f"{name}: {lines} lines"
        if path.name == "__init__.py":
            doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
            assert doc and len(doc.split()) >= 6, f"{name}: its __init__ states no job"
