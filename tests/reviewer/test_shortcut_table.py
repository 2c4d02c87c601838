"""The user guide's shortcut tables are the commands' own (scripts/shortcut_table.py)."""

from __future__ import annotations

import pytest
from shortcut_table import BEGIN, END, USER_GUIDE, shortcut_markdown, with_table

from fusion_core.errors import FusionReviewError
from reviewer.commands import COMMANDS


def test_the_user_guide_s_shortcut_tables_are_current():
    guide = USER_GUIDE.read_text(encoding="utf-8")
    assert with_table(guide) == guide, "run: python scripts/shortcut_table.py"


def test_every_command_s_keys_are_in_the_tables():
    tables = shortcut_markdown()
    for command in COMMANDS:
        if not command.id.startswith("class_"):
            assert f"`{' / '.join(command.keys)}` | {command.label.rstrip('…')}:" in tables


def test_the_tables_are_rewritten_between_the_markers_and_nothing_else_changes():
    stale = f"before\n{BEGIN}\n| `Q` | an old row |\n{END}\nafter\n"
    made = with_table(stale)
    assert made.startswith(f"before\n{BEGIN}\n") and made.endswith(f"{END}\nafter\n")
    assert "an old row" not in made and shortcut_markdown() in made
    with pytest.raises(FusionReviewError, match="guide.md: no"):
        with_table("no markers", USER_GUIDE.with_name("guide.md"))
