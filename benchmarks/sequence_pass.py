"""The sequence pass of ``run`` per frame on KITTI tracking 0001, frames 31-50.

Run: ``.venv/bin/python benchmarks/sequence_pass.py [--repeats N]``. Fuses the 20 frames once
into a temporary run folder (PointRCNN's boxes, ``pointrcnn.toml``, no camera detections: the
pass reads records, whatever made them), then times the pass (``runs.sequence_pass.track_run``:
the records read, every candidate tracked, the temporal rule, the decisions tracked,
``tracking/0001.txt`` and ``tracks.json`` written) ``--repeats`` times on the records it wrote
(nothing left to rewrite: a resumed run's case), and once on fresh records (every record
rewritten with its track ids: a first run's case). Prints the medians per frame, wall and CPU.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from timing import median_ms

from fusion_core.config import PAPER_CONFIG, load_config
from fusion_core.kitti import KittiDataset
from fusion_core.model import Detections2D
from fusion_core.runs import RunFolder, RunSetup, fuse_frames
from fusion_core.runs.sequence_pass import track_run
from fusion_core.samples import sample_root
from fusion_core.sources.coco_json import detections_path, write_detections
from fusion_core.tracking.temporal import own_decisions

FRAMES = [f"{i:06d}" for i in range(31, 51)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    root = sample_root() / "kitti_tracking"
    dataset = KittiDataset(root, sequence="0001")
    config = load_config(PAPER_CONFIG.parent / "pointrcnn.toml")
    with tempfile.TemporaryDirectory() as temp:
        camera, out = Path(temp) / "camera", Path(temp) / "run"
        for frame_id in FRAMES:
            frame = dataset.frame(frame_id)
            empty = Detections2D.empty(frame.image_shape)
            write_detections(detections_path(camera, frame_id), empty, frame.image_shape, frame_id)
        lidar = f"file3d:tracking={root / 'detections' / 'pointrcnn'}"
        setup = RunSetup(str(root), None, f"file2d:{camera}", lidar, config, out, "0001")
        fuse_frames(setup, FRAMES, progress=False)
        folder = RunFolder(out)
        wall, cpu = median_ms(
            lambda _: track_run(folder, dataset, FRAMES, config), range(args.repeats)
        )
        fresh = RunFolder(shutil.copytree(out, Path(temp) / "fresh"))
        for frame_id in FRAMES:  # each record as its frame alone wrote it
            record = fresh.read_record(frame_id)
            own = own_decisions(record.result)
            fresh.write_fusion(own, record.lidar, record.decision_inputs, record.sequence)
        start, start_cpu = time.perf_counter(), time.process_time()
        track_run(fresh, dataset, FRAMES, config)
        first_wall = (time.perf_counter() - start) * 1e3
        first_cpu = (time.process_time() - start_cpu) * 1e3
    print(f"# {len(FRAMES)} frames")
    print(f"sequence_pass_ms_per_frame_median: {wall / len(FRAMES):.2f}")
    print(f"sequence_pass_cpu_ms_per_frame_median: {cpu / len(FRAMES):.2f}")
    print(f"sequence_pass_first_ms_per_frame: {first_wall / len(FRAMES):.2f}")
    print(f"sequence_pass_first_cpu_ms_per_frame: {first_cpu / len(FRAMES):.2f}")


if __name__ == "__main__":
    main()
