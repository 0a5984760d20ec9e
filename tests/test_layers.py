"""The house's floors: each package imports only the ones below it, and no two modules import each other.

protocol/ (the contract) and scenarios/ (the built-in files and their catalogue) are below every process;
simulator/, coordinator/ and robot_agent/ import those and never each other; quadteam/ is on top.
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "scenarios", "simulator", "coordinator", "robot_agent", "quadteam")
ALLOWED = {
    "protocol": {"protocol"},
    "scenarios": {"scenarios", "protocol"},
    "simulator": {"simulator", "scenarios", "protocol"},
    "coordinator": {"coordinator", "scenarios", "protocol"},
    "robot_agent": {"robot_agent", "scenarios", "protocol"},
    "quadteam": set(PACKAGES),
}


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """The project modules ``path`` imports, anywhere in the file (a deferred import counts too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {name for name in found if name.split(".")[0] in PACKAGES}


SOURCES = {_module(p): p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))}
GRAPH = {m: {t for t in _imports(path) if t in SOURCES and t != m} for m, path in SOURCES.items()}
"""module -> the project modules it imports"""


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_packages_below_it(package: str) -> None:
    upward = sorted(
        f"{module} -> {target}"
        for module, targets in GRAPH.items()
        if module.split(".")[0] == package
        for target in targets
        if target.split(".")[0] not in ALLOWED[package]
    )
    assert upward == []


def test_no_two_modules_import_each_other() -> None:
    pairs = [(a, b) for a, b in itertools.combinations(sorted(GRAPH), 2) if b in GRAPH[a] and a in GRAPH[b]]
    assert pairs == []
