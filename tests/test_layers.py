"""The package's floors (docs/design.md §9): every import between sub-packages points down.

A sub-package may import only the sub-packages listed for it here (and the utility modules at
the package root); a new arrow is a design change and is added here and in the design document.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "mcstn"
UTILITIES = {"errors", "atomic", "progress", "runtime", "hardware", "__version__"}
ALLOWED = {
    "geometry": set(),
    "config": set(),
    "data": {"config", "geometry"},
    "model": {"config", "geometry"},
    "samples": {"config", "geometry", "data"},
    "simulator": {"config", "geometry", "data"},
    "mining": {"config", "geometry", "data"},
    "tracking": {"config", "geometry", "data", "model", "samples"},
    "export": {"config", "geometry", "model", "tracking"},
    "evaluation": {"config", "geometry", "data", "model", "tracking"},
    "training": {"config", "geometry", "data", "model", "samples", "tracking", "evaluation"},
    "viz": {"config", "geometry", "data", "tracking", "evaluation"},
    "experiments": {
        "config",
        "geometry",
        "data",
        "model",
        "samples",
        "simulator",
        "mining",
        "tracking",
        "evaluation",
        "training",
    },
}


def _imports() -> dict[str, set[tuple[str, str]]]:
    """Sub-package -> {(imported sub-package, importing file)}."""
    found: dict[str, set[tuple[str, str]]] = defaultdict(set)
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if len(rel.parts) == 1:
            continue
        pkg = rel.parts[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
                if node.module == "mcstn":
                    names = [f"mcstn.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                parts = name.split(".")
                if parts[0] == "mcstn" and len(parts) > 1 and parts[1] != pkg:
                    found[pkg].add((parts[1], str(rel)))
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_point_down(package):
    wrong = sorted(
        (dep, f)
        for dep, f in _imports().get(package, set())
        if dep not in ALLOWED[package] and dep not in UTILITIES
    )
    assert not wrong, f"{package} imports from a higher or unrelated floor: {wrong}"


def test_every_subpackage_has_a_floor():
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages - {"cli", "weights"} <= set(ALLOWED)
