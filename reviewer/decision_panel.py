"""The decision panel: why the selected object, dropped candidate or finding is what it is
(the words come from :mod:`reviewer.explain`)."""

from __future__ import annotations

from html import escape

from PySide6.QtWidgets import QTextBrowser, QWidget

from reviewer.explain import Section


class DecisionPanel(QTextBrowser):
    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setOpenLinks(False)
        self.show_hint("Select an object to see why fusion made it.")

    def show_sections(self, sections: list[Section]) -> None:
        parts = []
        for k, section in enumerate(sections):
            tag = "h3" if k == 0 else "b"
            parts.append(f"<{tag}>{escape(section.heading)}</{tag}>")
            if section.lines:
                items = "".join(f"<li>{escape(line)}</li>" for line in section.lines)
                parts.append(f"<ul style='margin-top:0'>{items}</ul>")
        self.setHtml("".join(parts))

    def show_hint(self, text: str) -> None:
        self.setHtml(f"<p style='color:gray'>{escape(text)}</p>")

    def text_shown(self) -> str:
        return self.toPlainText()
