"""Where each file of a report lives, relative to the report folder.

``index.html``, ``gallery.html``, ``sequence.html`` (a sequence run's tracks), ``report.css``,
``summary.json`` (the compare JSON), ``plots/*.png``, ``frames/NNNNNN.html`` (a page per
frame) with ``frames/NNNNNN.json`` (what was rendered, for resuming),
``images/NNNNNN/{camera,bev,scene3d}.jpg`` (the frame's views) and
``images/NNNNNN/finding-K-{camera,bev,scene3d}.jpg`` (crops around its K-th finding), and
``report.lock`` while a report writes the folder.
"""

from __future__ import annotations

VIEWS = ("camera", "bev", "scene3d")
VIEW_TITLES = {"camera": "camera", "bev": "bird's-eye", "scene3d": "3D"}
STYLESHEET = "report.css"
INDEX = "index.html"
GALLERY = "gallery.html"
#: a sequence run's tracks: timeline, trajectories, provenance (:mod:`.sequence_page`)
SEQUENCE = "sequence.html"
SUMMARY = "summary.json"
LOCK = "report.lock"


def frame_page(frame_id: str) -> str:
    return f"frames/{frame_id}.html"


def frame_stamp(frame_id: str) -> str:
    return f"frames/{frame_id}.json"


def view_image(frame_id: str, view: str) -> str:
    return f"images/{frame_id}/{view}.jpg"


def finding_image(frame_id: str, index: int, view: str) -> str:
    return f"images/{frame_id}/finding-{index}-{view}.jpg"


def plot(name: str) -> str:
    return f"plots/{name}.png"


def from_frame_page(path: str) -> str:
    """A report-relative path as seen from a page in ``frames/``."""
    return f"../{path}"
