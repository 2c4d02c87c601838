"""The user guide's shortcut tables, made from the reviewer's command values
(:func:`reviewer.commands.shortcut_sections`, the same the Help → Keyboard shortcuts sheet
shows): ``python scripts/shortcut_table.py`` writes them between the markers in
``docs/user-guide.md``; ``tests/reviewer/test_shortcut_table.py`` checks that they are current.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.errors import FusionReviewError
from fusion_core.io_utils import atomic_write_text
from reviewer.commands import shortcut_sections

USER_GUIDE = Path(__file__).resolve().parents[1] / "docs" / "user-guide.md"
BEGIN = "<!-- shortcuts: made by scripts/shortcut_table.py from reviewer/commands.py -->"
END = "<!-- shortcuts: end -->"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def shortcut_markdown() -> str:
    """The tables, one per section of the sheet, in markdown."""
    parts = []
    for title, rows in shortcut_sections():
        lines = [f"**{title}**", "", "| keys | what it does |", "|---|---|"]
        lines += [f"| `{_cell(keys)}` | {_cell(what)} |" for keys, what in rows]
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def with_table(guide_text: str, path: Path = USER_GUIDE) -> str:
    """``guide_text`` with the tables between :data:`BEGIN` and :data:`END` made anew."""
    start, end = guide_text.find(BEGIN), guide_text.find(END)
    if start < 0 or end < start:
        raise FusionReviewError(f"{path}: no {BEGIN!r} … {END!r} markers, in that order")
    return f"{guide_text[: start + len(BEGIN)]}\n\n{shortcut_markdown()}\n\n{guide_text[end:]}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("guide", nargs="?", type=Path, default=USER_GUIDE)
    guide = parser.parse_args(argv).guide
    atomic_write_text(guide, with_table(guide.read_text(encoding="utf-8"), guide))
    print(f"wrote the shortcut tables into {guide}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
