"""The import graph of a package, read from its source with ``ast`` (nothing is imported).

Every import statement counts, at module level or inside a function (a lazy import is still an
arrow). ``python scripts/import_graph.py`` prints the arrows between the parts of
``fusion_core`` that ``docs/architecture.md`` draws (one line per part: what it imports);
``tests/core/test_architecture.py`` checks the same graph against the architecture's rules.
"""

from __future__ import annotations

import argparse
import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def module_files(package_dir: Path) -> dict[str, Path]:
    """Dotted module name → source file of every module under ``package_dir`` (itself a
    package: ``__init__.py`` is the package's own module)."""
    package_dir = Path(package_dir)
    modules = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir.parent).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """Module → what it imports: modules of the package (the longest known module a name
    resolves to; ``from P import m`` names submodule ``P.m`` when there is one) and, for
    anything outside it, the top-level name (``numpy``, ``PySide6``)."""
    files = module_files(package_dir)
    graph = {}
    for module, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        graph[module] = {
            _resolve(name, files) for name in _imported_names(tree, module, is_package)
        } - {module}
    return graph


def _imported_names(tree: ast.AST, module: str, is_package: bool) -> Iterable[str]:
    """Absolute dotted names every import statement of ``tree`` reaches."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                # relative: level 1 is the module's own package (the package itself for __init__)
                package = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join(package + ([base] if base else []))
            # ``from P import x``: submodule P.x when there is one (resolved later), else P
            yield from (base if a.name == "*" else f"{base}.{a.name}" for a in node.names)


def _resolve(name: str, modules: Mapping[str, Path]) -> str:
    """The longest module of ``modules`` that ``name`` is or lies in, else its top-level name."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in modules:
            return ".".join(parts[:end])
    return parts[0]


def find_cycle(graph: Mapping[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as ``[a, b, ..., a]``, or None when it has none."""
    state: dict[str, str] = {}  # "open" while on the current path, "done" once explored
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = "open"
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == "open":
                return path[path.index(target) :] + [target]
            if target in graph and target not in state and (cycle := visit(target)):
                return cycle
        state[node] = "done"
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def part_of(module: str, parts: Iterable[str]) -> str | None:
    """The longest of ``parts`` (dotted prefixes) that ``module`` is or lies in."""
    matches = [p for p in parts if module == p or module.startswith(p + ".")]
    return max(matches, key=len) if matches else None


def part_graph(graph: Mapping[str, set[str]], parts: Iterable[str]) -> dict[str, set[str]]:
    """The arrows between ``parts``: part → the other parts its modules import."""
    parts = list(parts)
    arrows: dict[str, set[str]] = {}
    for module, targets in graph.items():
        source = part_of(module, parts)
        if source is None:
            continue
        reached = {part_of(t, parts) for t in targets if t in graph}
        arrows.setdefault(source, set()).update(reached - {source, None})
    return arrows


def reachable(part: str, arrows: Mapping[str, Iterable[str]]) -> set[str]:
    """Every part ``part`` reaches through ``arrows`` (part → parts), directly or through others."""
    seen, todo = set(), [part]
    while todo:
        for target in arrows.get(todo.pop(), ()):
            if target not in seen:
                seen.add(target)
                todo.append(target)
    return seen


def default_parts(package_dir: Path) -> list[str]:
    """The parts docs/architecture.md draws: the subpackages and the top-level modules."""
    package = Path(package_dir).name
    return [
        f"{package}.{p.stem}" if p.is_file() else f"{package}.{p.name}"
        for p in sorted(Path(package_dir).iterdir())
        if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()
    ]


def dependency_lines(package_dir: Path) -> list[str]:
    """``PART → PARTS`` for each part of the package (``default_parts``), the parts reaching
    most first: the graph docs/architecture.md draws."""
    prefix = f"{Path(package_dir).name}."
    arrows = part_graph(import_graph(package_dir), default_parts(package_dir))
    lines = []
    for part in sorted(arrows, key=lambda p: (-len(reachable(p, arrows)), p)):
        targets = ", ".join(sorted(t.removeprefix(prefix) for t in arrows[part])) or "-"
        lines.append(f"{part.removeprefix(prefix)} → {targets}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("package", nargs="?", type=Path, default=PROJECT_ROOT / "fusion_core")
    package_dir = parser.parse_args().package
    print("\n".join(dependency_lines(package_dir)))
    cycle = find_cycle(import_graph(package_dir))
    print("no import cycle" if cycle is None else f"import cycle: {' → '.join(cycle)}")


if __name__ == "__main__":
    main()
