"""The frame navigator: every frame of the run with its flags (failures against the labels,
review state, a load error), previous / next, previous / next unreviewed, jump to an id."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QBrush, QColor, QKeySequence, QShortcut
from PySide6.QtWidgets import (
    QHBoxLayout,
    QLineEdit,
    QPushButton,
    QTreeWidget,
    QTreeWidgetItem,
    QVBoxLayout,
    QWidget,
)

from reviewer.frame_source import FrameFlags
from reviewer.session_bridge import REVIEWED, UNREVIEWED

COLUMNS = ("frame", "fails", "review")
#: the longest text each column shows: its width is made for it, so that none is cut off
WIDEST = ("000000", "unreadable", "in-progress")
FAILED_COLOUR = QColor(190, 40, 40)


class FrameNavigator(QWidget):
    frame_requested = Signal(str)
    message = Signal(str)  # e.g. a jump to an id that is not in the run
    typing_done = Signal()  # the frame-id box is left (Esc, or a jump made): keys are commands

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.tree = QTreeWidget()
        self.tree.setHeaderLabels(list(COLUMNS))
        self.tree.setRootIsDecorated(False)
        self.tree.setUniformRowHeights(True)
        metrics = self.tree.fontMetrics()
        padding = 2 * metrics.horizontalAdvance("M")
        widths = [metrics.horizontalAdvance(text) + padding for text in WIDEST]
        for column, width in enumerate(widths):
            self.tree.setColumnWidth(column, width)
        scrollbar = self.tree.verticalScrollBar().sizeHint().width()
        self.tree.setMinimumWidth(sum(widths) + scrollbar + 2 * self.tree.frameWidth())
        self.jump = QLineEdit()
        self.jump.setPlaceholderText("frame id (Esc: back)")
        self.jump.setToolTip("type a frame id and press Enter to go to it; Esc: back to the views")
        self.jump.setFocusPolicy(Qt.FocusPolicy.ClickFocus)  # keys start as commands
        self.jump.returnPressed.connect(self._jump)
        leave = QShortcut(QKeySequence(Qt.Key.Key_Escape), self.jump)
        leave.setContext(Qt.ShortcutContext.WidgetShortcut)
        leave.activated.connect(self._leave_jump)
        buttons = QHBoxLayout()
        buttons.setContentsMargins(0, 0, 0, 0)
        for text, tip, delta, unreviewed in (
            ("◀", "previous frame", -1, False),
            ("▶", "next frame", 1, False),
            ("◀◀", "previous unreviewed frame", -1, True),
            ("▶▶", "next unreviewed frame", 1, True),
        ):
            button = QPushButton(text)
            button.setMinimumWidth(30)
            button.setToolTip(tip)
            button.clicked.connect(lambda _=False, d=delta, u=unreviewed: self.step(d, u))
            buttons.addWidget(button)
        buttons.setSpacing(2)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.jump)
        layout.addLayout(buttons)
        layout.addWidget(self.tree, 1)
        self._items: dict[str, QTreeWidgetItem] = {}
        self._current: str | None = None
        self.tree.itemActivated.connect(self._item_chosen)
        self.tree.itemClicked.connect(self._item_chosen)

    def set_frames(self, frame_ids: list[str]) -> None:
        self.tree.clear()
        self._items = {}
        for frame_id in frame_ids:
            item = QTreeWidgetItem([frame_id, "…", UNREVIEWED])
            self.tree.addTopLevelItem(item)
            self._items[frame_id] = item

    def set_flags(self, flags: FrameFlags) -> None:
        item = self._items.get(flags.frame_id)
        if item is None:
            return
        if flags.error is not None:
            self.set_failed(flags.frame_id, flags.error)
        elif flags.failures is None:
            item.setText(1, "no labels")
        else:
            item.setText(1, str(flags.failure_count) if flags.failures else "none")
            item.setToolTip(
                1,
                ", ".join(f"{n} {kind}" for kind, n in flags.failures.items())
                or "no failure against the labels",
            )

    def set_review_state(self, frame_id: str, state: str) -> None:
        if frame_id in self._items:
            self._items[frame_id].setText(2, state)

    def set_failed(self, frame_id: str, message: str) -> None:
        item = self._items.get(frame_id)
        if item is not None:
            item.setText(1, "unreadable")
            for column in range(len(COLUMNS)):
                item.setForeground(column, QBrush(FAILED_COLOUR))
                item.setToolTip(column, message)

    def set_current(self, frame_id: str) -> None:
        self._current = frame_id
        item = self._items.get(frame_id)
        if item is not None:
            self.tree.blockSignals(True)
            self.tree.setCurrentItem(item)
            self.tree.scrollToItem(item)
            self.tree.blockSignals(False)

    def current(self) -> str | None:
        return self._current

    def frame_ids(self) -> list[str]:
        return list(self._items)

    def step(self, delta: int, unreviewed: bool = False) -> None:
        """Ask for the frame ``delta`` (±1) away, or the nearest unreviewed one that way."""
        ids = self.frame_ids()
        if not ids:
            return
        position = ids.index(self._current) if self._current in ids else -delta
        for k in range(position + delta, len(ids) if delta > 0 else -1, delta):
            if not unreviewed or self._items[ids[k]].text(2) != REVIEWED:
                self.frame_requested.emit(ids[k])
                return
        self.message.emit("no unreviewed frame that way" if unreviewed else "no frame that way")

    def _jump(self) -> None:
        text = self.jump.text().strip()
        frame_id = f"{int(text):06d}" if text.isdigit() else text
        if frame_id in self._items:
            self.frame_requested.emit(frame_id)
            self._leave_jump()
        else:
            self.message.emit(f"frame {text!r} is not in this run")

    def _leave_jump(self) -> None:
        self.jump.clear()
        self.typing_done.emit()

    def _item_chosen(self, item: QTreeWidgetItem, _column: int = 0) -> None:
        frame_id = item.text(0)
        if frame_id != self._current:
            self.frame_requested.emit(frame_id)
