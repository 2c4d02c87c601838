"""The effort on a sequence run with track operations beside frame by frame (docs/results.md):
tracking 0001 frames 31–50, PointRCNN (pointrcnn.toml), empty camera detections; then the
tracks exported after the track script and the frame-by-frame corrections, scored against
label_02 (HOTA, AssA, IDF1, MOTA, ID switches, Car, through trackeval).

    python -m scripts.track_effort WORK_DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fusion_core.annotation.effort import total
from fusion_core.annotation.track_effort import measure_track_effort
from fusion_core.cli import main as cli
from fusion_core.evaluation.tracking import SIMILARITIES, evaluate_tracking
from fusion_core.kitti import KittiDataset, SequenceBoxes, read_tracking_file
from fusion_core.samples import sample_root

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from sequence_run import run_sequence, sequence_inputs  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path, help="a new folder for the run and its copies")
    work = parser.parse_args().work
    dataset = KittiDataset(sample_root() / "kitti_tracking")
    inputs = sequence_inputs(dataset, work / "inputs")
    run = run_sequence(dataset, inputs, work / "run")
    labels = dataset.layout.labels_path
    effort = measure_track_effort(run, labels, work / "effort")
    print("track script:", "; ".join(op.describe() for op in effort.track_script) or "none")
    after = total(effort.after.fused)
    print(
        f"corrections: frame by frame {effort.without_tracks}; with track operations "
        f"{effort.with_tracks} ({len(effort.track_script)} track operations + "
        f"{after['corrections']} frame operations); per-frame exact after: {after['exact']}"
    )
    out = work / "export"
    assert (
        cli(["export", str(effort.corrected), "--format", "kitti-tracking", "--out", str(out)]) == 0
    )
    gt = read_tracking_file(labels)
    shown = (gt.frame_index >= 31) & (gt.frame_index <= 50)
    gt = SequenceBoxes(gt.frame_index[shown], gt.track_id[shown], gt.boxes[shown])
    tracked = read_tracking_file(out / "label_02" / f"{dataset.sequence}.txt")
    for similarity in SIMILARITIES:
        car = evaluate_tracking({dataset.sequence: (gt, tracked)}, similarity, ("car",))["car"]
        print(
            f"{similarity}: HOTA {car.hota:.3f} AssA {car.assa:.3f} IDF1 {car.idf1:.3f} "
            f"MOTA {car.mota:.3f} ID switches {car.id_switches}"
        )


if __name__ == "__main__":
    main()
