"""Everything slow happens here, off the GUI thread: reading frames, rendering the camera and
bird's-eye views (a thread pool), and the Open3D 3D view (two processes of its own, one for the
full renders and one for the previews while the view moves, :mod:`reviewer.scene_server`,
talked to from one thread).

Requests are answered by signals on the GUI thread. The newest request wins: an answer to a
frame or a render that was asked for before a newer one of its kind is dropped, not shown.
:attr:`FrameLoader.idle` is emitted whenever no work is left (the screenshot mode waits on it).

While a frame is shown, its neighbours are prepared behind the work asked for: read with their
labels as their review files hold them, and their camera and bird's-eye views drawn. Opening one
then only opens its review: the prepared frame is used when the review's labels are those it was
made from (else the frame is derived again), and the views drawn of that very
:class:`LoadedFrame` are shown at once. A correction makes a new :class:`LoadedFrame` and drops
the frame's prepared one, so nothing prepared can show labels that no longer stand. Preparing
starts once the frame opened has its views answered, one neighbour at a time, the one onwards in
the direction of travel first (Python's threads share one interpreter: work beside the frame
being shown slows it); :attr:`FrameLoader.frame_prepared` says when one is ready. While a drive
plays, only the few frames onwards are prepared, without their lint and review queue (no step
shows them): the frame the drive stops on is completed then (:attr:`FrameLoader.frame_completed`).
"""

from __future__ import annotations

import json
import threading
import traceback
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from PySide6.QtCore import QObject, QRunnable, Qt, QThread, QThreadPool, Signal, Slot

from fusion_core.annotation.codec import label_to_dict
from fusion_core.annotation.labels import Label
from fusion_core.annotation.session import ReviewSession
from fusion_core.errors import FusionReviewError
from fusion_core.model import Candidate
from fusion_core.render import (
    BevOptions,
    BevView,
    CameraOptions,
    Layers,
    SceneOptions,
    Viewpoint,
    render_bev,
    render_bev_base,
    render_camera,
)
from reviewer.frame_source import FrameFlags, FrameSource, LoadedFrame
from reviewer.scene_server import SceneServer
from reviewer.session_bridge import (
    frame_inputs,
    frame_review_state,
    open_review,
    prepare,
    review_as_it_stands,
)

FLAG_BATCH = 16  # frames per flag-scanning job
LOW_PRIORITY = -1  # behind the work asked for: preparing the frames next to the one shown
FLAGS_PRIORITY = -2  # behind those: the navigator's flags of every frame
TAG_SCALE = 0.7  # the camera tags' font scale: about 12 image pixels high, legible shrunk
PREPARE_RADIUS = 10  # frames prepared either side of the one shown: a second of a drive
PLAY_AHEAD = 3  # frames prepared onwards of the one shown while a drive plays: the next is
# ready before its beat, the ones after it read while the window waits for that beat
FRAMES_KEPT = 2 * PREPARE_RADIUS + 4  # prepared frames kept, the least recently used forgotten
VIEWS_KEPT = 2 * FRAMES_KEPT + 8  # drawn views kept (camera or bird's-eye of a frame, selection,
# layers): both of every kept frame, and a few selections more
BASES_KEPT = FRAMES_KEPT  # bird's-eye bases kept (grid and points of a frame)
VIEWS = ("camera", "bev")  # the views drawn on the pool, in the order they are asked for
PREVIEW_SHARE = 0.5  # the sides of a 3D render while the view moves, a share of the full one's


@dataclass(frozen=True, slots=True)
class FrameOpened:
    """A frame read for the window: what it shows, and its review (None: view only, with
    ``problem`` saying why, naming the file; ``review_file``: an unusable review file)."""

    frame: LoadedFrame
    review: ReviewSession | None
    problem: str | None = None
    review_file: Path | None = None
    prepared: bool = False  # the frame prepared in the background while another was shown
    labels_key: str | None = None  # the review's labels, as :func:`labels_key` (None: no review)


@dataclass(frozen=True, slots=True)
class ViewRequest:
    """What the camera and bird's-eye views are asked to draw: a frame, its selection, and
    the layers shown (the model's: which, the point colours; its rejected labels are drawn
    dimmed)."""

    frame: LoadedFrame
    selected: int | None
    layers: Layers = Layers()
    candidate: tuple[str, int] | None = None  # the dropped candidate chosen, drawn highlighted

    def key(self) -> tuple:
        """What the drawn views depend on besides the frame itself."""
        return (self.frame.frame_id, self.selected, self.layers, self.candidate)


def labels_key(labels: tuple[Label, ...], dropped: tuple[Candidate, ...]) -> str:
    """The labels and the inputs that are no label, as one comparable value (their JSON)."""
    return json.dumps(
        [[label_to_dict(label) for label in labels], [asdict(c) for c in dropped]],
        sort_keys=True,
    )


def error_text(error: BaseException) -> str:
    """What the window says of an error: a FusionReviewError's message names the file; anything
    else is a bug, shown with where it happened."""
    if isinstance(error, FusionReviewError):
        return str(error)
    where = traceback.extract_tb(error.__traceback__)[-1]
    return f"{type(error).__name__}: {error} ({where.filename}:{where.lineno})"


def _ignore(_result) -> None:
    pass


def _drawn_of(kept: LoadedFrame | None, frame: LoadedFrame) -> bool:
    """Whether views drawn of ``kept`` are ``frame``'s: both show the same ``data`` (its scan
    and the labels a frame is assembled with; its lint is not drawn)."""
    return kept is not None and kept.data is frame.data


class _Relay(QObject):
    """Carries a job's outcome to the GUI thread (it lives there; its signals are queued)."""

    done = Signal(object, object)  # callback, result
    failed = Signal(object, str)  # callback, message
    soon = Signal(object, object)  # callback, result: at the GUI thread's next turn, before it
    # repaints (a posted call goes before Qt's low-priority update requests; a zero timer after)


class _Job(QRunnable):
    def __init__(self, work: Callable, on_done: Callable, on_error: Callable, relay: _Relay):
        super().__init__()
        self._work, self._on_done, self._on_error, self._relay = work, on_done, on_error, relay

    def run(self) -> None:
        try:
            result = self._work()
        except Exception as error:  # shown in the window, never lost on a worker thread
            self._relay.failed.emit(self._on_error, error_text(error))
        else:
            self._relay.done.emit(self._on_done, result)


class _SceneWorker(QObject):
    """Talks to the 3D rendering processes from a thread of its own (waiting on them releases
    the GIL, so the window stays live while they render): one for full renders, one for the
    coarse ones while the view follows the mouse (:data:`PREVIEW_SHARE` of the size)."""

    rendered = Signal(object, object)  # key, (H, W, 3) uint8 BGR
    failed = Signal(object, str)  # key (None for a build), message

    def __init__(self):
        super().__init__()
        self._server = SceneServer()
        self._preview = SceneServer(preview_share=PREVIEW_SHARE)
        self._built = False
        self._unbuilt: tuple[LoadedFrame, SceneOptions] | None = None  # the full one's, due

    @Slot(object, object, bool)
    def build(self, frame: LoadedFrame, options: SceneOptions, full: bool) -> None:
        """Both servers build the scene at once (each in its process); the full one's answer
        is read by its first render, so that the preview need not wait for it. ``full``
        False: the full server builds it only when a full render is asked for."""
        try:
            self._preview.send_build(frame.data, options)
            self._unbuilt = (frame, options)
            if full:
                self._build_full()
            self._preview.wait()
            self._built = True
        except Exception as error:
            self._built = False
            self.failed.emit(None, error_text(error))

    def _build_full(self) -> None:
        frame, options = self._unbuilt
        self._unbuilt = None
        self._server.send_build(frame.data, options)

    @Slot()
    def close(self) -> None:
        self._preview.close()
        self._server.close()

    @Slot(object, object, bool)
    def render(self, key: object, viewpoint: Viewpoint, coarse: bool) -> None:
        if not self._built:
            self.failed.emit(key, "no 3D scene to render")
            return
        try:
            if not coarse and self._unbuilt is not None:
                self._build_full()
            server = self._preview if coarse else self._server
            self.rendered.emit(key, server.render(viewpoint))
        except Exception as error:
            self.failed.emit(key, error_text(error))


class FrameLoader(QObject):
    """The window's worker: frames, flags, views and the 3D scene of one :class:`FrameSource`."""

    frame_loaded = Signal(object)  # FrameOpened
    frame_relabelled = Signal(object)  # LoadedFrame
    frame_failed = Signal(str, str)  # frame id, message
    flags_ready = Signal(object)  # FrameFlags
    camera_rendered = Signal(int, object)  # generation, (H, W, 3) uint8 BGR
    bev_rendered = Signal(int, object)
    render_failed = Signal(str)  # message
    scene_rendered = Signal(object, object)  # key, image
    scene_failed = Signal(str)
    frame_prepared = Signal(str)  # frame id: read, and its views drawn, behind the one shown
    frame_completed = Signal(object)  # LoadedFrame: a frame opened incomplete, completed
    idle = Signal()

    _scene_build = Signal(object, object, bool)
    _scene_render = Signal(object, object, bool)
    _scene_close = Signal()

    def __init__(
        self,
        source: FrameSource | None,
        bev_view: BevView,
        annotator: str | None = None,
        parent: QObject | None = None,
    ):
        super().__init__(parent)
        self.source = source
        self.annotator = annotator
        self._relabels = 0
        self.bev_view = bev_view
        self._pool = QThreadPool(self)
        self._pool.setMaxThreadCount(2)
        self._open_pool = QThreadPool(self)  # frame loads, one at a time (each takes a lock)
        self._open_pool.setMaxThreadCount(1)
        self._loads = 0
        self._closing = False
        self._relay = _Relay(self)
        self._relay.done.connect(self._finish)
        self._relay.failed.connect(self._finish)
        self._relay.soon.connect(self._finish, Qt.ConnectionType.QueuedConnection)
        self._pending = 0
        self._generation = 0
        #: frame id: a frame read with its review's labels, and that labels key; the most
        #: recently used last
        self._prepared: OrderedDict[str, tuple[LoadedFrame, str]] = OrderedDict()
        self._shown_at: int | None = None  # the index of the frame opened last
        self._onwards = 1  # the direction of the last step
        self._to_prepare: list[str] = []  # the frames to prepare, in this order
        self._preparing = False  # one is being prepared
        self._drawing: set[str] = set()  # the frames prepared whose views are being drawn
        #: the frame opened last, with its labels key, while it waits for its lint and queue
        #: (it was prepared while a drive played)
        self._incomplete: tuple[LoadedFrame, str] | None = None
        self._unprepared: ReviewSession | None = None  # the review opened last, its fusion
        # state not prepared yet (while a drive plays)
        self._onwards_only = False
        self._views: OrderedDict[tuple, tuple[LoadedFrame, object]] = OrderedDict()
        self._bev_bases: OrderedDict[tuple, tuple[LoadedFrame, object]] = OrderedDict()
        self._bases_lock = threading.Lock()  # the bases are drawn on the pool's threads
        self._layers = Layers()  # as the views asked for last
        self.prepared_opens = 0  # frames opened from what was prepared (for tests, benchmarks)
        #: the label a prepared frame's views are drawn selected (the window's selected track's
        #: label there), so that they are those the frame shows when opened
        self.selection_of: Callable[[LoadedFrame], int | None] = lambda _frame: None
        self._scene_thread = QThread(self)
        self._scene_worker = _SceneWorker()
        self._scene_worker.moveToThread(self._scene_thread)
        self._scene_build.connect(self._scene_worker.build)
        self._scene_render.connect(self._scene_worker.render)
        self._scene_close.connect(
            self._scene_worker.close, Qt.ConnectionType.BlockingQueuedConnection
        )
        self._scene_worker.rendered.connect(self._scene_done)
        self._scene_worker.failed.connect(self._scene_error)
        self._scene_thread.start()

    # -- frames -------------------------------------------------------------------------------

    def load(self, frame_id: str) -> None:
        """Read frame ``frame_id`` and open its review; answered by :attr:`frame_loaded`
        (a :class:`FrameOpened`) or :attr:`frame_failed`, for the newest load only. Loads run
        one at a time, and a review opened for a load no longer wanted is closed at once on the
        worker: a frame asked for again never meets its own earlier lock."""
        self._loads += 1
        token = self._loads

        def done(opened: FrameOpened | None) -> None:
            if opened is not None and token == self._loads:
                self.prepared_opens += opened.prepared
                if opened.labels_key is not None:
                    self._keep(opened.frame, opened.labels_key)
                incomplete = not opened.frame.complete and opened.labels_key is not None
                self._incomplete = (opened.frame, opened.labels_key) if incomplete else None
                self.frame_loaded.emit(opened)
                # after the views it asked for are answered: work that would share the
                # interpreter with showing them
                self._soon(lambda: token == self._loads and self._prepare_behind(opened))
            elif opened is not None and opened.review is not None:
                opened.review.close()  # superseded while its answer travelled

        def failed(message: str) -> None:
            if token == self._loads:
                self.frame_failed.emit(frame_id, message)

        self._submit(lambda: self._open(frame_id, token), done, failed, pool=self._open_pool)

    def _open(self, frame_id: str, token: int) -> FrameOpened | None:
        """The frame and its review (None when the load was superseded or the window closes)."""
        if not self._wanted(token):
            return None
        source = self.source
        opened = open_review(source.results, frame_id, source.dataset.root, self.annotator)
        if opened.session is None:
            return FrameOpened(source.load(frame_id), None, opened.problem, opened.review_file)
        review = opened.session
        try:
            prepared, kept_key = self._prepared.get(frame_id, (None, None))
            key = labels_key(review.labels, review.dropped)
            if kept_key != key:
                prepared = None  # its review changed since (another window's correction)
            frame = prepared or source.assemble(
                *frame_inputs(review), review.labels, review.dropped
            )
        except BaseException:
            review.close()
            raise
        if not self._wanted(token):
            review.close()
            return None
        return FrameOpened(frame, review, prepared=prepared is not None, labels_key=key)

    def _prepare_behind(self, opened: FrameOpened) -> None:
        """Behind the work asked for: the review's fusion state (while a drive plays, once it
        stops: no correction is made while it plays), and the frames next to it."""
        self._unprepared = opened.review
        if not self.onwards_only:
            self._prepare_review()
        self._prepare_neighbours(opened.frame.frame_id)

    def _prepare_review(self) -> None:
        """The fusion state of the review opened last, if it is not prepared yet."""
        review, self._unprepared = self._unprepared, None
        if review is not None:
            self._submit(lambda: prepare(review), _ignore, self.render_failed.emit, LOW_PRIORITY)

    def _wanted(self, token: int) -> bool:
        return token == self._loads and not self._closing

    def relabel(self, frame: LoadedFrame, review: ReviewSession) -> None:
        """``frame`` with the review's labels as they stand now (after a correction); answered
        by :attr:`frame_relabelled`, the newest request only."""
        self._relabels += 1
        wanted = self._relabels
        self._prepared.pop(frame.frame_id, None)  # prepared from labels that no longer stand
        if self._incomplete is not None and self._incomplete[0].frame_id == frame.frame_id:
            self._incomplete = None  # the frame made anew is complete
        labels, dropped = review.labels, review.dropped

        def done(relabelled: tuple[LoadedFrame, str]) -> None:
            if wanted == self._relabels:
                self._keep(*relabelled)
                self.frame_relabelled.emit(relabelled[0])

        self._submit(
            lambda: (self.source.relabel(frame, labels, dropped), labels_key(labels, dropped)),
            done,
            self.render_failed.emit,
        )

    def _prepare_neighbours(self, frame_id: str) -> None:
        """Prepare the frames around ``frame_id``, up to :data:`PREPARE_RADIUS` either side,
        nearest first and the one onwards in the direction of the last step before the one
        behind (a drive played, scrubbed), or only the :data:`PLAY_AHEAD` onwards
        (:attr:`onwards_only`: the frame being shown shares the interpreter with any one
        preparing, and a drive played needs none behind): each read
        with its review's labels as they stand, then its views drawn, behind the work asked
        for. Frames prepared before are kept (:data:`FRAMES_KEPT`): only their views are drawn,
        where those kept are not of that frame, selection and layers."""
        at = self.source.frame_ids.index(frame_id)
        if self._shown_at is not None and self._shown_at != at:
            self._onwards = -1 if self._shown_at > at else 1
        self._shown_at = at
        self._queue_preparing()

    @property
    def onwards_only(self) -> bool:
        """Whether only the :data:`PLAY_AHEAD` frames onwards are prepared (a drive played:
        any other would only slow it); set, the frames to prepare are chosen again at once."""
        return self._onwards_only

    @onwards_only.setter
    def onwards_only(self, onwards_only: bool) -> None:
        self._onwards_only = onwards_only
        if not onwards_only:  # paused: the frame shown is completed before any is prepared
            self._complete_shown(priority=0)
            self._prepare_review()
        if self._shown_at is not None:
            self._queue_preparing()

    def _queue_preparing(self) -> None:
        ids, at, onwards = self.source.frame_ids, self._shown_at, self._onwards
        if self.onwards_only:
            steps = [onwards * k for k in range(1, PLAY_AHEAD + 1)]
        else:
            steps = [s * k for k in range(1, PREPARE_RADIUS + 1) for s in (onwards, -onwards)]
        order = dict.fromkeys(ids[(at + step) % len(ids)] for step in steps)
        self._to_prepare = [f for f in order if f != ids[at]]
        if not self._preparing:
            self._prepare_next()

    def _prepare_next(self) -> None:
        """Prepare the first frame still to prepare, one at a time (the nearest is ready
        sooner for not sharing the interpreter with the others); once none is left, complete
        the frame shown if it waits for it. While a drive plays, frames are prepared
        incomplete (no lint, no queue) and none is completed: the frame it stops on is, first
        (:attr:`onwards_only` set False), so that the drive's frames are not held up by the lint
        of frames it passes."""
        while self._to_prepare and (
            self._is_done(self._to_prepare[0]) or self._to_prepare[0] in self._drawing
        ):
            self._to_prepare.pop(0)
        self._preparing = bool(self._to_prepare)
        if not self._to_prepare:
            if not self.onwards_only:
                self._complete_shown()
            return
        frame_id = self._to_prepare.pop(0)
        kept = self._prepared.get(frame_id)
        if kept is not None and (kept[0].complete or self.onwards_only):
            self._draw_prepared(kept[0], then=self._prepare_next)  # read before: its views
            return

        def failed(_message: str) -> None:  # an unreadable frame says so when it is opened
            self._prepare_next()

        def read(prepared: tuple[LoadedFrame, str]) -> None:
            self._keep(*prepared)
            self._draw_prepared(prepared[0], then=lambda: None)
            self._prepare_next()  # read while its views are drawn: no turn of the window between

        if kept is None:
            self._submit(lambda: self._read_prepared(frame_id), read, failed, LOW_PRIORITY)
        else:  # read incomplete while a drive played: completed now
            completed = self.source.completed
            self._submit(lambda: (completed(kept[0]), kept[1]), read, failed, LOW_PRIORITY)

    def _is_done(self, frame_id: str) -> bool:
        """Whether ``frame_id`` needs no more preparing: prepared, and complete unless a drive
        plays."""
        if not self.is_prepared(frame_id):
            return False
        return self.onwards_only or self._prepared[frame_id][0].complete

    def _read_prepared(self, frame_id: str) -> tuple[LoadedFrame, str]:
        """``frame_id`` read with its review's labels as they stand (incomplete while a drive
        plays), and that labels key."""
        source = self.source
        frame = source.dataset.frame(frame_id)
        outputs = source.run.read(frame)
        labels, dropped = review_as_it_stands(source.results, frame_id, outputs.result)
        loaded = source.assemble(
            frame,
            outputs.camera,
            outputs.result,
            outputs.baseline,
            labels,
            dropped,
            complete=not self.onwards_only,
        )
        return loaded, labels_key(labels, dropped)

    def _complete_shown(self, priority: int = LOW_PRIORITY) -> None:
        """Complete the frame opened last if it waits for it (its lint, its queue); answered
        by :attr:`frame_completed` (the window shows it if it still shows that frame's labels).
        The frame kept is replaced by the completed one where it is still the one completed (a
        correction meanwhile made another)."""
        if self._incomplete is None:
            return
        (frame, key), self._incomplete = self._incomplete, None

        def done(completed: LoadedFrame) -> None:
            kept = self._prepared.get(completed.frame_id, (None,))[0]
            if kept is not None and kept.data is completed.data:
                self._keep(completed, key)
            self.frame_completed.emit(completed)

        completed = self.source.completed
        self._submit(lambda: completed(frame), done, self.render_failed.emit, priority)

    def _keep(self, frame: LoadedFrame, key: str) -> None:
        """Keep ``frame``, read with the labels ``key``, for opening it again."""
        self._prepared[frame.frame_id] = (frame, key)
        self._prepared.move_to_end(frame.frame_id)
        while len(self._prepared) > FRAMES_KEPT:
            self._prepared.popitem(last=False)

    def _draw_prepared(self, frame: LoadedFrame, then: Callable[[], None]) -> None:
        """Draw a prepared frame's views with the selection it will show; then it is ready."""
        waiting = set(VIEWS)
        self._drawing.add(frame.frame_id)

        def view_drawn(view: str) -> None:
            waiting.discard(view)
            if waiting:
                return
            self._drawing.discard(frame.frame_id)
            if self.is_prepared(frame.frame_id):
                self.frame_prepared.emit(frame.frame_id)
            then()

        answers = {view: lambda _image, view=view: view_drawn(view) for view in VIEWS}
        self._draw(self._prepared_request(frame), answers, LOW_PRIORITY)

    def _prepared_request(self, frame: LoadedFrame) -> ViewRequest:
        """The views ``frame`` will show when opened: with the selection of its own."""
        return ViewRequest(frame, self.selection_of(frame), self._layers)

    def selection_changed(self) -> None:
        """:attr:`selection_of` answers otherwise now (another track selected): the prepared
        frames' views are drawn again with it, nearest first."""
        if self._shown_at is not None:
            self._queue_preparing()

    def is_prepared(self, frame_id: str) -> bool:
        """Whether ``frame_id`` is read and its views drawn (with the selection it will show),
        ready to be shown at once."""
        frame = self._prepared.get(frame_id, (None,))[0]
        if frame is None:
            return False
        request = self._prepared_request(frame)
        return all(
            _drawn_of(self._views.get(key, (None,))[0], frame) for key in self._view_keys(request)
        )

    def scan_flags(self, frame_ids: list[str]) -> None:
        """The navigator's flags of every frame, in batches behind the frames and views."""
        for start in range(0, len(frame_ids), FLAG_BATCH):
            batch = frame_ids[start : start + FLAG_BATCH]
            self._submit(
                lambda batch=batch: [self._flags(i) for i in batch],
                lambda flags: [self.flags_ready.emit(f) for f in flags],
                self.render_failed.emit,
                FLAGS_PRIORITY,
            )

    def _flags(self, frame_id: str) -> FrameFlags:
        review = frame_review_state(self.source.results, frame_id)
        try:
            return replace(self.source.flags(frame_id), review=review)
        except Exception as error:
            return FrameFlags(frame_id, None, error_text(error), review)

    # -- camera and bird's-eye views -----------------------------------------------------------

    def render_views(self, request: ViewRequest) -> int:
        """Render the camera and bird's-eye views of ``request`` (two jobs side by side, or
        views already drawn of that very frame); returns the request's generation, which the
        answers carry."""
        self._generation += 1
        generation = self._generation
        self._layers = request.layers

        def answer(signal):
            def emit(image):
                if generation == self._generation:
                    signal.emit(generation, image)

            return emit

        self._draw(
            request, {"camera": answer(self.camera_rendered), "bev": answer(self.bev_rendered)}
        )
        return generation

    def _draw(self, request: ViewRequest, answers: dict[str, Callable], priority=0) -> None:
        """Draw the camera and bird's-eye views of ``request``, keep them, and pass each to
        ``answers[view]``. Views kept of the same :class:`LoadedFrame` are answered from the
        GUI thread's next turn, without drawing."""
        frame, selected = request.frame, request.selected
        shown = dict(selected=selected, dimmed=frame.rejected_ids, candidate=request.candidate)
        camera_options = request.layers.options(
            CameraOptions, mask_colours="object", tag_scale=TAG_SCALE, **shown
        )
        bev_options = request.layers.options(BevOptions, **shown)
        bev_view = self.bev_view
        work = {
            "camera": lambda: render_camera(frame.data, camera_options),
            "bev": lambda: render_bev(
                frame.data, bev_view, bev_options, self._bev_base(frame, bev_view, bev_options)
            ),
        }
        for (view, render), key in zip(work.items(), self._view_keys(request), strict=True):
            kept_frame, image = self._views.get(key, (None, None))
            answer = answers[view]
            if _drawn_of(kept_frame, frame):
                self._views.move_to_end(key)
                self._soon(lambda answer=answer, image=image: answer(image))
                continue

            def keep(image, key=key, answer=answer):
                self._views[key] = (frame, image)
                while len(self._views) > VIEWS_KEPT:
                    self._views.popitem(last=False)
                answer(image)

            self._submit(render, keep, self.render_failed.emit, priority)

    def _view_keys(self, request: ViewRequest) -> tuple[tuple, ...]:
        """The keys of ``request``'s views drawn (:data:`VIEWS` in order) among those kept."""
        return tuple(
            (view, self.bev_view if view == "bev" else None, *request.key()) for view in VIEWS
        )

    def _bev_base(self, frame: LoadedFrame, view: BevView, options: BevOptions):
        """The frame's bird's-eye grid and points (:func:`render_bev_base`), drawn once for
        every selection of it (on a worker thread; kept for :data:`BASES_KEPT` frames)."""
        key = (frame.frame_id, view, replace(options, selected=None, candidate=None))
        with self._bases_lock:
            kept_frame, base = self._bev_bases.get(key, (None, None))
        if not _drawn_of(kept_frame, frame):
            base = render_bev_base(frame.data, view, options)
            with self._bases_lock:
                self._bev_bases[key] = (frame, base)
                while len(self._bev_bases) > BASES_KEPT:
                    self._bev_bases.popitem(last=False)
        return base

    # -- 3D -----------------------------------------------------------------------------------

    def build_scene(self, frame: LoadedFrame, options: SceneOptions, full: bool = True) -> None:
        """Build ``frame``'s 3D scene (then :meth:`render_scene` it from any viewpoint);
        ``full`` False: its decimated cloud only, until a full render is asked for (the full
        scene built then)."""
        self._scene_build.emit(frame, options, full)

    def render_scene(self, key: object, viewpoint: Viewpoint, coarse: bool) -> None:
        """Render the scene last built; answered by :attr:`scene_rendered` with ``key``."""
        self._pending += 1
        self._scene_render.emit(key, viewpoint, coarse)

    def _scene_done(self, key: object, image) -> None:
        self.scene_rendered.emit(key, image)
        self._settle()

    def _scene_error(self, key: object, message: str) -> None:
        self.scene_failed.emit(message)
        if key is not None:
            self._settle()

    # -- bookkeeping --------------------------------------------------------------------------

    def busy(self) -> bool:
        return self._pending > 0

    def shutdown(self) -> None:
        """Drop queued work, wait for running jobs, end the 3D process and its thread."""
        self._closing = True
        for pool in (self._open_pool, self._pool):
            pool.clear()
            pool.waitForDone()
        if self._scene_thread.isRunning():
            self._scene_close.emit()
            self._scene_thread.quit()
            self._scene_thread.wait()

    def _submit(
        self,
        work: Callable,
        on_done: Callable,
        on_error: Callable,
        priority: int = 0,
        pool: QThreadPool | None = None,
    ) -> None:
        self._pending += 1
        (pool or self._pool).start(_Job(work, on_done, on_error, self._relay), priority)

    def _soon(self, call: Callable[[], object]) -> None:
        """Call ``call`` at the GUI thread's next turn, after the calls posted before it and
        before the window repaints."""
        self._pending += 1
        self._relay.soon.emit(lambda _none: call(), None)

    def _finish(self, callback: Callable, result) -> None:
        try:
            callback(result)
        finally:
            self._settle()

    def _settle(self) -> None:
        self._pending -= 1
        if self._pending == 0:
            self.idle.emit()
