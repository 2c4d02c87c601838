"""Run folders: their layout, the frame record, the per-frame pipeline and the worker pool.

:class:`RunFolder` (:mod:`.folder`) is the one owner of a run folder's paths, reads and writes;
:class:`FrameRecord` (:mod:`.frame_record`) is ``frames/NNNNNN.json``; :func:`fuse_frames`
(:mod:`.pipeline`) fuses a dataset into one; :func:`map_frames` (:mod:`.pool`) is the worker pool
of ``run`` and ``report``.
"""

from fusion_core.runs.folder import RunFolder, RunFrame, recorded_boxes
from fusion_core.runs.frame_record import FrameRecord
from fusion_core.runs.manifest import RunManifest
from fusion_core.runs.pipeline import RunOutcome, RunSetup, fuse_frames
from fusion_core.runs.pool import FrameFailure, map_frames

__all__ = [
    "FrameFailure",
    "FrameRecord",
    "RunFolder",
    "RunFrame",
    "RunManifest",
    "RunOutcome",
    "RunSetup",
    "fuse_frames",
    "map_frames",
    "recorded_boxes",
]
