"""The package's shape, checked: module and function sizes, one-way imports, typed scene reads.

The layers, lowest first (docs/architecture.md): a module may import its own layer and the ones
below it, never one above. Imports inside functions count too: deferring an import does not
change which layer depends on which.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from helpers import ROOT

PACKAGE = ROOT / "tmill"
#: Layers, lowest first: the top-level module or subpackage names of each.
LAYERS: list[set[str]] = [
    {"__version__", "errors", "frame", "schema", "neighbours_np", "paths", "progress", "runtime",
     "fracture"},
    {"scene"},
    {"engine"},
    {"io"},
    {"runner", "validation"},
    {"analysis"},
    {"render"},
    {"reproduce", "studies", "bench"},
    {"commands", "cli", "__main__"},
]
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 100


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _top(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0].removesuffix(".py")


def _layer(name: str) -> int | None:
    for k, names in enumerate(LAYERS):
        if name in names:
            return k
    return None


def _imported(tree: ast.AST) -> set[str]:
    """The tmill subpackages or modules (first name after ``tmill.``) a module imports."""
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "tmill":
                names = [f"tmill.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "tmill" and len(parts) > 1:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_is_small_and_its_functions_short(path):
    text = path.read_text()
    assert len(text.splitlines()) <= MAX_MODULE_LINES
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            assert length <= MAX_FUNCTION_LINES, f"{node.name}: {length} lines"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_the_layers(path):
    own = _layer(_top(path))
    if path.parent == PACKAGE and path.name == "__init__.py":
        return  # the package's lazy public names
    assert own is not None, f"{_top(path)} is in no layer: add it to LAYERS and the docs"
    for name in _imported(ast.parse(path.read_text())):
        other = _layer(name)
        assert other is not None, f"imports tmill.{name}, which is in no layer"
        assert other <= own, f"imports tmill.{name} from a higher layer"


SECTIONS = ("grains|species|contact|contact_pairs|mill|walls|gravity|integrator|run|output|engine"
            "|breakage")
#: Section reads of a scene by string key: ``scene.data[...]``, ``rf.scene["mill"]``,
#: ``scene.get("contact")``, ``scene.contact["mu"]`` ... (building an input dict is fine).
SECTION_KEY = re.compile(
    rf"""scene\w*\.data\b|scene\w*(\[["']|\.get\(["'])({SECTIONS})["']"""
    rf"""|scene\w*\.({SECTIONS})\[["']""")


@pytest.mark.parametrize("path", [p for p in _modules() if _top(p) != "scene"],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_scene_sections_are_read_as_typed_fields(path):
    bad = [f"line {k}: {line.strip()}" for k, line in enumerate(path.read_text().splitlines(), 1)
           if SECTION_KEY.search(line)]
    assert not bad, "; ".join(bad)
