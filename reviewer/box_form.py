"""The box form: the selected label's box as typed values (rect x, bottom y, z, h, w, l in
metres, heading in degrees); a value typed and confirmed (Enter, or leaving the field) asks for
the box with it, e.g. a bottom 0.30 m too high set right. The form changes nothing itself: it
emits :attr:`BoxForm.edited`."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QDoubleSpinBox, QGridLayout, QLabel, QWidget

#: (label, tooltip, lowest, highest) of each field, in box7 order
FIELDS = (
    ("x", "rect x of the bottom centre (right), m", -200.0, 200.0),
    ("y", "rect y of the bottom centre (down: the ground is at about +1.65), m", -20.0, 20.0),
    ("z", "rect z of the bottom centre (forward), m", -200.0, 200.0),
    ("h", "height, m", 0.05, 50.0),
    ("w", "width, m", 0.05, 50.0),
    ("l", "length, m", 0.05, 50.0),
    ("ry °", "heading rotation_y, degrees", -180.0, 180.0),
)


class BoxForm(QWidget):
    edited = Signal(object)  # (7,) rect box asked for

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        layout = QGridLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        self.fields: list[QDoubleSpinBox] = []
        for k, (name, tip, low, high) in enumerate(FIELDS):
            field = QDoubleSpinBox()
            field.setRange(low, high)
            field.setDecimals(1 if k == 6 else 2)
            field.setSingleStep(1.0 if k == 6 else 0.05)
            field.setToolTip(tip)
            field.setKeyboardTracking(False)  # a value counts once confirmed
            field.editingFinished.connect(self._confirmed)
            row, column = divmod(k, 4)
            layout.addWidget(QLabel(name), row, 2 * column)
            layout.addWidget(field, row, 2 * column + 1)
            self.fields.append(field)
        self._box: np.ndarray | None = None
        self.show_box(None, False)

    def show_box(self, box7: np.ndarray | None, editable: bool) -> None:
        """Show ``box7`` (None: no label selected); typing is allowed when ``editable``."""
        self._box = None if box7 is None else np.array(box7, np.float64)
        shown = np.zeros(7) if box7 is None else self._box.copy()
        shown[6] = np.degrees(shown[6])
        for field, value in zip(self.fields, shown, strict=True):
            field.blockSignals(True)
            field.setValue(float(value))
            field.blockSignals(False)
            field.setEnabled(box7 is not None and editable)

    def box(self) -> np.ndarray | None:
        """(7,) the box the fields say now (None: no label selected)."""
        if self._box is None:
            return None
        box = np.array([field.value() for field in self.fields])
        box[6] = np.radians(box[6])
        return box

    def _confirmed(self) -> None:
        box = self.box()
        if box is None:
            return
        before = np.append(self._box[:6], np.degrees(self._box[6]))
        shown = np.array([round(v, f.decimals()) for v, f in zip(before, self.fields, strict=True)])
        typed = np.array([field.value() for field in self.fields])
        changed = ~np.isclose(typed, shown)
        if changed.any():  # only the fields typed in: the others keep their exact values
            asked = self._box.copy()
            asked[changed] = box[changed]
            self.edited.emit(asked)
