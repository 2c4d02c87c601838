"""Playback of a drive: the run's frames shown one after the other, at the sensor's 10 Hz or as
fast as they are ready (Play / Pause).

The next frame is opened once the one shown has its camera and bird's-eye views drawn, its time
in the drive has come (a frame period after the one before was due: a step opened late does not
delay the ones after it), and the next one is prepared (read, its views drawn,
by the loader behind the frame shown; after :data:`MAX_WAIT_MS` it is opened unprepared), so
that each step shows a frame at once. Playback stops at the run's last frame, when a frame
cannot be loaded, when another frame is asked for (a key, the timeline, the frame list), and
when paused.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6.QtCore import QObject, Qt, QTimer, Signal

from fusion_core.poses import FRAME_PERIOD_S

MAX_WAIT_MS = 2000  # for the next frame to be prepared, before it is opened anyway


class Playback(QObject):
    """Plays the frames ``frame_ids()`` from ``current()`` on through ``open_frame``; ``ready``:
    whether a frame is prepared. The window tells it what it shows (:meth:`opened`,
    :meth:`shown`, :meth:`failed`) and what the loader prepared (:meth:`prepared`).
    ``step_ms``: each step's wall ms, from asking for a frame to its views drawn."""

    playing_changed = Signal(bool)

    def __init__(
        self,
        frame_ids: Callable[[], list[str]],
        current: Callable[[], str | None],
        open_frame: Callable[[str], None],
        ready: Callable[[str], bool],
        parent: QObject | None = None,
        period_s: float = FRAME_PERIOD_S,
    ):
        super().__init__(parent)
        self._frame_ids, self._current = frame_ids, current
        self._open, self._ready = open_frame, ready
        self.period_s = period_s
        self.playing = False
        self.step_ms: list[float] = []
        self._asked: tuple[str, float] | None = None  # the frame asked for, and when
        self._beat: float | None = None  # when the step last asked for was due
        self._waiting: str | None = None  # the next frame, due but not yet prepared
        self._due = QTimer(self, singleShot=True, timerType=Qt.TimerType.PreciseTimer)
        self._due.timeout.connect(self._step)
        self._gave_up = QTimer(self, singleShot=True)
        self._gave_up.timeout.connect(lambda: self._waiting and self._ask(self._waiting))

    def toggle(self) -> None:
        """Play from the frame shown on (from the first, at the last), or pause."""
        if self.playing:
            self.pause()
            return
        ids = self._frame_ids()
        if not ids:
            return
        self._set_playing(True)
        if self._current() == ids[-1]:
            self._ask(ids[0])
        else:
            self._step()

    def pause(self) -> None:
        self._due.stop()
        self._gave_up.stop()
        self._asked = self._waiting = self._beat = None
        self._set_playing(False)

    def opened(self, frame_id: str) -> None:
        """The window opens ``frame_id``: a frame playback did not ask for pauses it."""
        if self.playing and (self._asked is None or self._asked[0] != frame_id):
            self.pause()

    def shown(self, frame_id: str) -> None:
        """The frame ``frame_id``'s views are drawn: the next step is due a period after this
        one was (at once when it is past)."""
        if not self.playing or self._asked is None or self._asked[0] != frame_id:
            return
        asked_at, now = self._asked[1], time.perf_counter()
        self.step_ms.append(1e3 * (now - asked_at))
        self._asked = None
        self._due.start(max(0, round(1e3 * (self._beat + self.period_s - now))))

    def prepared(self, frame_id: str) -> None:
        """The loader prepared ``frame_id``: opened now if it is the step waiting."""
        if self._waiting == frame_id:
            self._ask(frame_id)

    def failed(self, frame_id: str) -> None:
        """Frame ``frame_id`` could not be loaded: playback stops there."""
        if self._asked is not None and self._asked[0] == frame_id:
            self.pause()

    def _step(self) -> None:
        ids, current = self._frame_ids(), self._current()
        at = ids.index(current) if current in ids else -1
        if at + 1 >= len(ids):
            self.pause()
        elif self._ready(ids[at + 1]):
            self._ask(ids[at + 1])
        else:
            self._waiting = ids[at + 1]
            self._gave_up.start(MAX_WAIT_MS)

    def _ask(self, frame_id: str) -> None:
        """Open ``frame_id``: on the beat when it comes less than half a period late (a
        timer's or a busy turn's lateness, made up by the next step), else (it waited to be
        prepared) the beat starts again now."""
        self._gave_up.stop()
        self._waiting = None
        now = time.perf_counter()
        due = None if self._beat is None else self._beat + self.period_s
        self._beat = due if due is not None and now - due < self.period_s / 2 else now
        self._asked = (frame_id, now)
        self._open(frame_id)

    def _set_playing(self, playing: bool) -> None:
        if playing != self.playing:
            self.playing = playing
            self.playing_changed.emit(playing)
