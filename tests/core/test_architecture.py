"""The import rules of docs/architecture.md, checked on the source (nothing is imported).

Every import counts, a lazy one inside a function too. ``fusion_core`` imports no Qt and
nothing of ``reviewer``; ``fusion_core.fusion`` nothing of ``sources``, ``report`` or ``cli``;
nothing imports ``cli`` but ``cli``; no module imports itself through others; and each part of
the package imports only the parts :data:`LAYERS` puts below it.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from pathlib import Path

import pytest
from import_graph import dependency_lines, find_cycle, import_graph, part_of, reachable

PROJECT_ROOT = Path(__file__).resolve().parents[2]
PACKAGE_DIR = PROJECT_ROOT / "fusion_core"

#: part → the parts directly below it; a part may import what it reaches through them. This is
#: docs/architecture.md's arrow: cli on top; report (which reads the reviews and the lint);
#: annotation and lint (which reads a run and its scans); runs
#: (a run folder: sources → fuse → write); evaluation and render; fusion and sources side by
#: side over the point-cloud layer; kitti, config and the data model; errors at the bottom.
LAYERS: dict[str, set[str]] = {
    "fusion_core.cli": {"fusion_core.report", "fusion_core.annotation", "fusion_core.tracking"},
    "fusion_core.report": {
        "fusion_core.annotation",
        "fusion_core.lint",
        "fusion_core.whatif",
        "fusion_core.runs",
        "fusion_core.evaluation",
        "fusion_core.render",
    },
    "fusion_core.lint": {"fusion_core.runs", "fusion_core.evaluation"},
    "fusion_core.whatif": {"fusion_core.runs", "fusion_core.evaluation"},
    "fusion_core.annotation": {"fusion_core.runs", "fusion_core.evaluation"},
    "fusion_core.runs": {
        "fusion_core.fusion",
        "fusion_core.tracking",
        "fusion_core.sources",
        "fusion_core.samples",
        "fusion_core.lockfile",
    },
    "fusion_core.evaluation": {"fusion_core.classes", "fusion_core.kitti"},
    "fusion_core.render": {"fusion_core.classes", "fusion_core.kitti"},
    "fusion_core.fusion": {"fusion_core.config", "fusion_core.pointcloud"},
    "fusion_core.sources": {
        "fusion_core.pointcloud",
        "fusion_core.kitti",
        "fusion_core.settings",
        "fusion_core.cpus",
    },
    "fusion_core.pointcloud": {"fusion_core.model", "fusion_core.settings"},
    "fusion_core.tracking": {"fusion_core.kitti", "fusion_core.config"},
    "fusion_core.samples": {"fusion_core.kitti"},
    "fusion_core.classes": {"fusion_core.model"},
    "fusion_core.kitti": {
        "fusion_core.model",
        "fusion_core.io_utils",
        "fusion_core.kitti_layouts",
        "fusion_core.poses",
        "fusion_core.box_ranges",
    },
    "fusion_core.kitti_layouts": {"fusion_core.errors"},
    "fusion_core.poses": {"fusion_core.errors"},
    "fusion_core.box_ranges": {"fusion_core.classes", "fusion_core.settings"},
    "fusion_core.config": {"fusion_core.settings"},
    "fusion_core.settings": {"fusion_core.errors"},
    "fusion_core.lockfile": {"fusion_core.errors"},
    "fusion_core.cpus": set(),
    "fusion_core.io_utils": {"fusion_core.errors"},
    "fusion_core.model": {"fusion_core.geometry"},
    "fusion_core.geometry": {"fusion_core.calibration"},
    "fusion_core.calibration": set(),
    "fusion_core.errors": set(),
}

#: (importer, imported) parts that must never meet whatever LAYERS says
FORBIDDEN = {
    ("fusion_core.fusion", "fusion_core.report"),
    ("fusion_core.fusion", "fusion_core.cli"),
}
QT_MODULES = {"PySide6", "PySide2", "PyQt6", "PyQt5", "shiboken6", "shiboken2", "reviewer"}


def upward_arrows(
    graph: Mapping[str, set[str]],
    layers: Mapping[str, set[str]],
    forbidden: set[tuple[str, str]] = frozenset(),
) -> dict[tuple[str, str], list[str]]:
    """(importer part, imported part) → the module imports drawing that arrow, for every arrow
    from a part to one it does not reach in ``layers``, or in ``forbidden``."""
    arrows: dict[tuple[str, str], list[str]] = {}
    for module, targets in graph.items():
        source = part_of(module, layers)
        for target in sorted(t for t in targets if t in graph):
            part = part_of(target, layers)
            if source is None or part is None or part == source:
                continue
            if part not in reachable(source, layers) or (source, part) in forbidden:
                arrows.setdefault((source, part), []).append(f"{module} → {target}")
    return arrows


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(PACKAGE_DIR)


def test_every_module_has_its_place_in_the_layers(graph):
    """A new part of the package must be placed in LAYERS (and docs/architecture.md)."""
    assert [m for m in sorted(graph) if m != "fusion_core" and part_of(m, LAYERS) is None] == []
    assert set().union(*LAYERS.values()) <= set(LAYERS)


#: the one door from fusion_core to the reviewer: the ``review`` subcommand, which imports the
#: application (and so Qt, after asking whether PySide6 is installed) inside the function that
#: runs it, never at module level
REVIEWER_ENTRY = "fusion_core.cli.review"


def test_fusion_core_imports_no_qt_and_not_the_reviewer(graph):
    reaching = {m: sorted(t & QT_MODULES) for m, t in graph.items() if t & QT_MODULES}
    assert reaching == {REVIEWER_ENTRY: ["PySide6", "reviewer"]}
    module = ast.parse((PACKAGE_DIR / "cli" / "review.py").read_text(encoding="utf-8"))
    top_level = [
        node
        for node in module.body
        if isinstance(node, ast.Import | ast.ImportFrom)
        and any(
            (getattr(node, "module", None) or alias.name).split(".")[0] in QT_MODULES
            for alias in node.names
        )
    ]
    assert top_level == []


def test_nothing_imports_the_cli_but_the_cli(graph):
    cli = "fusion_core.cli"
    importers = {
        m for m, targets in graph.items() if any(part_of(t, LAYERS) == cli for t in targets)
    }
    assert {m for m in importers if part_of(m, LAYERS) != cli} == set()


def test_no_import_cycle(graph):
    assert find_cycle(graph) is None


def test_no_arrow_points_upward(graph):
    arrows = upward_arrows(graph, LAYERS, FORBIDDEN)
    assert arrows == {}


def test_the_architecture_doc_draws_the_imports_as_they_are():
    """docs/architecture.md's import graph is scripts/import_graph.py's output for today's code."""
    text = (PROJECT_ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    drawn = text.split("<!-- import graph: begin -->\n```\n")[1].split("\n```")[0]
    assert drawn.splitlines() == dependency_lines(PACKAGE_DIR)


# --- the checker itself, on a tiny package --------------------------------------------------


FAKE_LAYERS = {"pkg.app": {"pkg.core"}, "pkg.core": {"pkg.base"}, "pkg.base": set()}


def _fake_package(root: Path, files: dict[str, str]) -> Path:
    for name, text in {"__init__.py": "", **files}.items():
        path = root / "pkg" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "pkg"


@pytest.fixture
def layered(tmp_path) -> dict[str, str]:
    """A package whose imports all point down: app → core → base."""
    return {
        "app/__init__.py": "from pkg.app import main\n",
        "app/main.py": "import numpy\nfrom ..core import engine\n",
        "core/__init__.py": "",
        "core/engine.py": "from pkg.base import value\nfrom . import helpers\n",
        "core/helpers.py": "import pkg.base.value as value\n",
        "base/__init__.py": "",
        "base/value.py": "import math\n",
    }


def test_the_checker_passes_a_package_whose_arrows_point_down(tmp_path, layered):
    graph = import_graph(_fake_package(tmp_path, layered))
    assert graph["pkg.app.main"] == {"numpy", "pkg.core.engine"}
    assert graph["pkg.core.engine"] == {"pkg.base.value", "pkg.core.helpers"}
    assert upward_arrows(graph, FAKE_LAYERS) == {}
    assert find_cycle(graph) is None


@pytest.mark.parametrize(
    ("module", "text", "arrow"),
    [
        ("base/value.py", "from pkg.core.engine import run\n", ("pkg.base", "pkg.core")),
        ("base/value.py", "def late():\n    import pkg.app.main\n", ("pkg.base", "pkg.app")),
        ("core/helpers.py", "from ..app import main\n", ("pkg.core", "pkg.app")),
    ],
)
def test_the_checker_finds_an_added_upward_arrow(tmp_path, layered, module, text, arrow):
    layered[module] += text
    graph = import_graph(_fake_package(tmp_path, layered))
    assert list(upward_arrows(graph, FAKE_LAYERS)) == [arrow]


def test_the_checker_finds_a_forbidden_arrow_and_a_cycle(tmp_path, layered):
    layered["base/value.py"] += "def f():\n    from pkg.base import other\n"
    layered["base/other.py"] = "from pkg.base.value import f\n"
    graph = import_graph(_fake_package(tmp_path, layered))
    assert find_cycle(graph) in (
        ["pkg.base.other", "pkg.base.value", "pkg.base.other"],
        ["pkg.base.value", "pkg.base.other", "pkg.base.value"],
    )
    forbidden = {("pkg.app", "pkg.base")}
    layered["app/main.py"] += "from pkg.base import value\n"
    graph = import_graph(_fake_package(tmp_path, layered))
    assert list(upward_arrows(graph, FAKE_LAYERS, forbidden)) == [("pkg.app", "pkg.base")]


def test_the_checker_sees_qt_in_a_function(tmp_path, layered):
    layered["core/engine.py"] += "def show():\n    from PySide6.QtWidgets import QWidget\n"
    graph = import_graph(_fake_package(tmp_path, layered))
    assert "PySide6" in graph["pkg.core.engine"]


#: the reviewer's modules that hold its state and logic: they import no Qt, directly or
#: through the reviewer's other modules (docs/architecture.md, "The reviewer")
QT_FREE_REVIEWER = (
    "reviewer.model",
    "reviewer.commands",
    "reviewer.session_bridge",
    "reviewer.frame_source",
    "reviewer.explain",
    "reviewer.picking",
    "reviewer.box_edit",
    "reviewer.box_sides",
    "reviewer.zoom",
    "reviewer.orbit",
    "reviewer.track_view",
    "reviewer.track_choices",
    "reviewer.adapting",
)


def test_the_reviewer_model_and_commands_import_no_qt():
    graph = import_graph(PROJECT_ROOT / "reviewer")
    assert set(QT_FREE_REVIEWER) <= set(graph)
    qt = QT_MODULES - {"reviewer"}
    for module in QT_FREE_REVIEWER:
        seen, todo = set(), [module]
        while todo:  # every module it reaches inside the reviewer
            current = todo.pop()
            seen.add(current)
            todo += [t for t in graph.get(current, ()) if t in graph and t not in seen]
        reached = {m: sorted(graph[m] & qt) for m in seen if graph[m] & qt}
        assert reached == {}, module
