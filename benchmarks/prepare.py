"""What preparing a frame for the reviewer costs, without a window: the work behind a drive played.

Each frame of a run is prepared as the reviewer's loader prepares it (read with its labels as
they stand, the views' data derived, then completed: linted and its review queue read (while a
drive plays, only the frame it stops on is), then its camera and bird's-eye views drawn);
one line per stage, the median CPU ms of this thread over the frames (the work runs on one
worker thread in the reviewer). The run is ``benchmarks/gui.py --drive``'s (tracking 0001
frames 31–50, YOLOv8n-seg 640 live + PointRCNN's boxes), made in a temporary folder unless
``--run DIR`` names one to reuse or make.

    .venv/bin/python benchmarks/prepare.py [--run DIR]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from gui import make_drive_run

from fusion_core.render import BevOptions, BevView, CameraOptions, Layers, render_bev, render_camera
from fusion_core.samples import sample_root
from reviewer.frame_source import FrameSource
from reviewer.loader import TAG_SCALE
from reviewer.session_bridge import review_as_it_stands


def read(source: FrameSource, frame_id: str):
    """The frame, its run outputs and its labels as they stand (and the inputs dropped)."""
    frame = source.dataset.frame(frame_id)
    outputs = source.run.read(frame)
    labels, dropped = review_as_it_stands(source.results, frame_id, outputs.result)
    return frame, outputs, labels, dropped


def stage_ms(source: FrameSource) -> dict[str, list[float]]:
    """Each stage's CPU ms of this thread, per frame of ``source``."""
    times: dict[str, list[float]] = defaultdict(list)
    view, shown = BevView(), dict(selected=None, dimmed=frozenset(), candidate=None)
    camera_options = Layers().options(
        CameraOptions, mask_colours="object", tag_scale=TAG_SCALE, **shown
    )
    bev_options = Layers().options(BevOptions, **shown)

    def timed(stage: str, work, *args, **kwargs):
        start = time.thread_time()
        result = work(*args, **kwargs)
        times[stage].append(1e3 * (time.thread_time() - start))
        return result

    source.temporal_lint  # noqa: B018 - the drive's, once: not a frame's cost
    for frame_id in source.frame_ids:
        frame, outputs, labels, dropped = timed(
            "read (scan, record, labels)", read, source, frame_id
        )
        loaded = timed(
            "derived (image, points, findings)",
            source.assemble,
            *(frame, outputs.camera, outputs.result, outputs.baseline, labels, dropped),
            complete=False,
        )
        timed("completed (lint, margins' queue)", source.completed, loaded)
        timed("camera view", render_camera, loaded.data, camera_options)
        timed("bird's-eye view", render_bev, loaded.data, view, bev_options)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="run folder to reuse or make")
    args = parser.parse_args()
    tracking = sample_root() / "kitti_tracking"
    with tempfile.TemporaryDirectory(prefix="prepare-bench-") as scratch:
        run = args.run or Path(scratch) / "run"
        make_drive_run(tracking, run)
        source = FrameSource(tracking, run)
        times = stage_ms(source)
    total = 0.0
    for stage, values in times.items():
        total += statistics.median(values)
        print(f"{stage}: median {statistics.median(values):.1f} ms CPU a frame")
    print(f"a frame prepared ({len(source.frame_ids)} frames): {total:.0f} ms CPU (sum of medians)")


if __name__ == "__main__":
    main()
