"""Library errors name parameters, not command-line flags: only ``fusion_core/cli/`` knows the
flags, so that a message is true for every caller (a script, the reviewer, a Ray worker)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[2] / "fusion_core"
FLAG = re.compile(r"(^|[\s(`'\"])--[a-z][a-z-]*")
#: a whole command given as the remedy (``rerun it with `fusion-review run --force` ``)
COMMAND = re.compile(r"`fusion-review [^`]*`")


def _raised_texts(tree: ast.AST):
    """(line, text) of every string constant in a ``raise`` statement."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            for part in ast.walk(node.exc):
                if isinstance(part, ast.Constant) and isinstance(part.value, str):
                    yield part.lineno, part.value


def test_no_library_error_names_a_command_line_flag():
    found = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if "cli" in path.relative_to(PACKAGE_DIR).parts:
            continue
        for line, text in _raised_texts(ast.parse(path.read_text(encoding="utf-8"))):
            if FLAG.search(COMMAND.sub("", text)):
                found.append(f"{path.relative_to(PACKAGE_DIR)}:{line}: {text!r}")
    assert not found, "\n".join(found)
