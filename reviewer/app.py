"""Start the reviewer: the Qt application and its window, interactive or for one screenshot."""

from __future__ import annotations

import os
import signal
import socket
import sys
from contextlib import contextmanager
from pathlib import Path

from PySide6.QtCore import (
    QBuffer,
    QByteArray,
    QEventLoop,
    QIODevice,
    QSocketNotifier,
    QTimer,
    qInstallMessageHandler,
)
from PySide6.QtWidgets import QApplication

from fusion_core.errors import ConfigError
from fusion_core.io_utils import atomic_write_bytes
from reviewer.frame_source import FrameSource
from reviewer.main_window import MainWindow

SCREENSHOT_TIMEOUT_S = 300
#: what Qt's offscreen platform says of every window it cannot resize as a desktop would
_HARMLESS_QT_MESSAGES = ("This plugin does not support propagateSizeHints()",)


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run_review(
    dataset: str | Path,
    results: str | Path,
    labels_dir: str | Path | None = None,
    frame_id: str | None = None,
    select: int | None = None,
    screenshot: str | Path | None = None,
    annotator: str | None = None,
    scene_3d: bool = True,
) -> int:
    """Open the window on the run; with ``screenshot``, draw the state asked for, save the
    whole window as that PNG and return instead of waiting for the user; ``scene_3d`` False:
    the 3D view starts off. Returns the exit
    status (1: the screenshot was taken before loading finished)."""
    if screenshot is not None and not has_display():
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    elif not has_display() and os.environ.get("QT_QPA_PLATFORM") != "offscreen":
        raise ConfigError("review: no display (DISPLAY is not set); use --screenshot PNG")
    source = FrameSource(dataset, results, labels_dir)  # a folder that is not one: refused
    qInstallMessageHandler(_print_qt_message)
    app = QApplication.instance() or QApplication([sys.argv[0]])
    window = MainWindow(dataset, results, labels_dir, frame_id, select, annotator, source, scene_3d)
    window.show()
    if screenshot is None:
        with closed_on_sigterm(window) as terminated:
            status = app.exec()
        if terminated:
            print("fusion-review: terminated; the review is saved", file=sys.stderr)
            return 128 + signal.SIGTERM
        return status
    settled = wait_until_settled(window, SCREENSHOT_TIMEOUT_S)
    path = save_screenshot(window, screenshot)
    window.close()
    if not settled:
        print(f"review: {path}: taken before loading finished", file=sys.stderr)
        return 1
    print(f"screenshot: {path}")
    return 0


@contextmanager
def closed_on_sigterm(window: MainWindow):
    """While in it, SIGTERM closes ``window`` as Quit does (the review saved, its lock given
    back); yields a list that holds the signal once it came. The signal wakes Qt's event loop
    through a socket, so that Python runs its handler at once."""
    receive, send = socket.socketpair()
    for end in (receive, send):
        end.setblocking(False)
    notifier = QSocketNotifier(receive.fileno(), QSocketNotifier.Type.Read)
    notifier.activated.connect(lambda: receive.recv(64))
    terminated: list[int] = []

    def close(signum, _frame) -> None:
        terminated.append(signum)
        window.close()

    previous_fd = signal.set_wakeup_fd(send.fileno())
    previous = signal.signal(signal.SIGTERM, close)
    try:
        yield terminated
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.set_wakeup_fd(previous_fd)
        notifier.setEnabled(False)
        receive.close()
        send.close()


def wait_until_settled(window: MainWindow, timeout_s: float) -> bool:
    """Run the event loop until the window has nothing left to load or render (True), or
    ``timeout_s`` passes (False)."""
    loop = QEventLoop()
    timer = QTimer(singleShot=True, interval=int(1000 * timeout_s))
    timer.timeout.connect(loop.quit)
    window.settled.connect(loop.quit)
    if not window.is_settled():
        timer.start()
        loop.exec()
    window.settled.disconnect(loop.quit)
    QApplication.processEvents()  # paint what the last answers brought
    return window.is_settled()


def save_screenshot(window: MainWindow, path: str | Path) -> Path:
    """The whole window as a PNG at ``path``, written atomically."""
    data = QByteArray()
    buffer = QBuffer(data)
    buffer.open(QIODevice.OpenModeFlag.WriteOnly)
    window.grab().save(buffer, "PNG")
    buffer.close()
    return atomic_write_bytes(path, bytes(data.data()))


def _print_qt_message(mode, context, message: str) -> None:
    if message not in _HARMLESS_QT_MESSAGES:
        print(message, file=sys.stderr)
