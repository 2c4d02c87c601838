"""The 3D view's renderer, in a process of its own.

Open3D's offscreen render holds Python's GIL for its whole length (hundreds of milliseconds on
a CPU renderer), so on a thread of the reviewer's process it would freeze the window. The
server process holds the one renderer (:func:`fusion_core.render.build_scene3d`); the client,
called from the loader's 3D thread, sends it a frame's scene once and then viewpoints (and, for
another selection of the same frame, only the scene's options), and waits for each image
without holding the GIL.
"""

from __future__ import annotations

import multiprocessing
from multiprocessing.connection import Connection

import numpy as np

from fusion_core.model import Frame
from fusion_core.render import SceneOptions, ViewData, Viewpoint, build_scene3d

BUILD, RENDER, QUIT = "build", "render", "quit"


class SceneServer:
    """A 3D rendering process, started on first use (spawned: the window's threads must not be
    forked). Not thread-safe: one thread talks to it."""

    def __init__(self):
        self._process: multiprocessing.Process | None = None
        self._connection: Connection | None = None
        self._sent: ViewData | None = None  # the data the server holds

    def build(self, data: ViewData, options: SceneOptions) -> None:
        """Build the scene of ``data`` (its scan and boxes; no image, no masks are sent; the
        same ``data`` again, e.g. another selection: only the options, the server's derived
        points reused)."""
        if data is self._sent and self._process is not None and self._process.is_alive():
            self._call(BUILD, None, options)
            return
        frame = data.frame
        scan = Frame.from_arrays(
            frame.frame_id,
            frame.calib,
            np.zeros((0, 0, 3), np.uint8),
            np.asarray(frame.points_velo),
        )
        light = ViewData(scan, None, data.result, data.lidar, data.ground_truth)
        self._sent = None
        self._call(BUILD, light, options)
        self._sent = data

    def render(self, viewpoint: Viewpoint, coarse: bool) -> np.ndarray:
        """(H, W, 3) uint8 BGR: the scene last built, seen from ``viewpoint``."""
        return self._call(RENDER, viewpoint, coarse)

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

    def _call(self, *request):
        if self._process is None or not self._process.is_alive():
            self._start()
        self._connection.send(request)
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
