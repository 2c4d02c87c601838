"""``fusion-review review`` where the GUI extra is not installed: one line saying how to get it,
before anything else is read (headless and Ray worker nodes install no Qt)."""

from __future__ import annotations

import sys

from fusion_core.cli import main
from fusion_core.cli.review import GUI_INSTALL


def test_review_without_pyside6_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "PySide6", None)  # as if not installed: its import fails
    assert main(["review", str(tmp_path), "--results", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err
    assert error == f"fusion-review: error: {GUI_INSTALL}\n"
    assert "pip install 'fusion-review[gui]'" in error
