"""The 3D view's renderer, in a process of its own.

Open3D's offscreen render holds Python's GIL for its whole length (hundreds of milliseconds on
a CPU renderer), so on a thread of the reviewer's process it would freeze the window. The
server process holds the one renderer (:func:`fusion_core.render.build_scene3d`); the client,
called from the loader's 3D thread, sends it a frame's scene once and then viewpoints (and, for
another selection of the same frame, only the scene's options), and waits for each image
without holding the GIL.

A preview server (``preview_share``) renders while the view follows the mouse: the cloud
decimated, at a share of the image's sides, scaled up. On a CPU renderer a render's cost grows
with its pixels, and one process holds one Open3D renderer (a second one aborts the process
when either goes), so the previews have a process of their own.
"""

from __future__ import annotations

import contextlib
import multiprocessing
from multiprocessing.connection import Connection

import cv2
import numpy as np

from fusion_core.model import Frame
from fusion_core.render import SceneOptions, ViewData, Viewpoint, build_scene3d

BUILD, RENDER, QUIT = "build", "render", "quit"


class SceneServer:
    """A 3D rendering process, started on first use (spawned: the window's threads must not be
    forked); with ``preview_share``, a preview server: its scenes hold the cloud decimated to
    ``SceneOptions.coarse_points`` and render at that share of the image's sides. Not
    thread-safe: one thread talks to it."""

    def __init__(self, preview_share: float | None = None):
        self._preview_share = preview_share
        self._process: multiprocessing.Process | None = None
        self._connection: Connection | None = None
        self._sent: ViewData | None = None  # the data the server holds
        self._size_px = (0, 0)  # (width, height) of the images asked for
        self._building = False  # a build sent, its answer not read yet

    def build(self, data: ViewData, options: SceneOptions) -> None:
        """Build the scene of ``data`` (its scan and boxes; no image, no masks are sent; the
        same ``data`` again, e.g. another selection: only the options, the server's derived
        points reused)."""
        self.send_build(data, options)
        self.wait()

    def send_build(self, data: ViewData, options: SceneOptions) -> None:
        """:meth:`build`, not waiting for it: :meth:`wait` or the next render does (another
        server may build meanwhile)."""
        with contextlib.suppress(RuntimeError):  # a build not waited for: this one replaces it
            self.wait()
        self._size_px = (options.width_px, options.height_px)
        if self._preview_share is not None:
            options = options.scaled(self._preview_share)
        if data is self._sent and self._process is not None and self._process.is_alive():
            self._send(BUILD, None, options)
            return
        points = np.asarray(data.frame.points_velo)
        if self._preview_share is not None:
            points = points[:: max(1, -(-len(points) // max(options.coarse_points, 1)))]
        scan = Frame.from_arrays(
            data.frame.frame_id, data.frame.calib, np.zeros((0, 0, 3), np.uint8), points
        )
        light = ViewData(scan, None, data.result, data.lidar, data.ground_truth)
        self._sent = None
        self._send(BUILD, light, options)
        self._sent = data

    def wait(self) -> None:
        """Wait for the build sent, if any (raises ``RuntimeError`` with why it failed)."""
        if not self._building:
            return
        self._building = False
        try:
            self._receive()
        except RuntimeError:
            self._sent = None
            raise

    def render(self, viewpoint: Viewpoint, coarse: bool = False) -> np.ndarray:
        """(H, W, 3) uint8 BGR: the scene last built, seen from ``viewpoint`` (``coarse``: its
        decimated cloud); a preview server's scaled up to the size its options asked for."""
        self.wait()
        self._send(RENDER, viewpoint, coarse)
        image = self._receive()
        if self._preview_share is None:
            return image
        return cv2.resize(image, self._size_px, interpolation=cv2.INTER_LINEAR)

    def close(self) -> None:
        if self._process is None:
            return
        try:
            self._connection.send((QUIT,))
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.kill()
        self._connection.close()
        self._process = self._connection = None

    def _send(self, *request) -> None:
        if self._process is None or not self._process.is_alive():
            self._start()
        self._connection.send(request)
        self._building = request[0] == BUILD

    def _receive(self):
        try:
            ok, answer = self._connection.recv()
        except EOFError:
            self._process = None
            raise RuntimeError("the 3D rendering process ended unexpectedly") from None
        if not ok:
            raise RuntimeError(answer)
        return answer

    def _start(self) -> None:
        self._sent = None
        context = multiprocessing.get_context("spawn")
        self._connection, theirs = context.Pipe()
        self._process = context.Process(target=_serve, args=(theirs,), daemon=True)
        self._process.start()
        theirs.close()


def _serve(connection: Connection) -> None:
    """The server's loop: build a scene, render it, until told to quit. Errors go back as
    messages (a render that fails must not end the server)."""
    scene = data = None
    while True:
        try:
            request = connection.recv()
        except EOFError:
            return
        if request[0] == QUIT:
            return
        try:
            if request[0] == BUILD:
                data = request[1] or data  # None: the data last sent
                scene = build_scene3d(data, request[2])
                connection.send((True, None))
            elif scene is None:
                connection.send((False, "no 3D scene was built"))
            else:
                connection.send((True, scene.render(*request[1:])))
        except Exception as error:  # the window shows it; the next request may succeed
            connection.send((False, f"{type(error).__name__}: {error}"))
