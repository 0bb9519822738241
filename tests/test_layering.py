"""The house: each package imports only those below it (bem <- meshes <- validation <- cli), and no
two modules of the project import each other, directly or in a loop.

Read from the source with ``ast`` (imports at any depth, deferred ones included, so a violation
is caught even where it would only run on some path); imports under ``if TYPE_CHECKING:`` are for
annotations only and run never, so they are left out.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("bem", "meshes", "validation", "cli")


def project_imports() -> dict[str, set[str]]:
    """module -> the project modules it imports."""
    graph = {}
    for package in LAYERS:
        for path in (ROOT / package).glob("*.py"):
            module = f"{package}.{path.stem}" if path.stem != "__init__" else package
            found = set()
            tree = ast.parse(path.read_text())
            typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
                           and getattr(block.test, "id", None) == "TYPE_CHECKING" for n in ast.walk(block)}
            for node in ast.walk(tree):
                if id(node) in typing_only:
                    continue
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                for name in names:
                    if name.split(".")[0] in LAYERS:
                        found.add(name)
            graph[module] = found
    modules = set(graph)
    return {m: {n for n in deps if n in modules and n != m} for m, deps in graph.items()}


def test_each_package_imports_only_the_ones_below() -> None:
    rank = {p: i for i, p in enumerate(LAYERS)}
    wrong = [(m, n) for m, deps in project_imports().items() for n in deps
             if rank[n.split(".")[0]] > rank[m.split(".")[0]]]
    assert not wrong, wrong


def test_no_import_cycles() -> None:
    graph = {m: {n for n in deps if n not in LAYERS} for m, deps in project_imports().items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                cycles.append(path[path.index(n):] + [n] if n in path else [m, n])
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def test_package_functions_are_not_shadowed_by_their_modules() -> None:
    """`bem.swim` and `bem.sweep` stay the functions after every module of the package is imported."""
    import importlib

    import bem
    for path in sorted((ROOT / "bem").glob("*.py")):
        importlib.import_module(f"bem.{path.stem}")
    assert callable(bem.swim) and callable(bem.sweep) and bem.swim.__module__ == "bem.swimming"
