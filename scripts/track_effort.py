"""The effort on a sequence run with track operations beside frame by frame (docs/results.md):
tracking 0001 frames 31–50, PointRCNN (pointrcnn.toml), empty camera detections; then the
tracks exported after each script (frame by frame; the track script and the frame-by-frame
corrections after it), scored against label_02 on Car through trackeval (HOTA averaged over
α and at α = 0.7, AssA, LocA, IDF1, MOTA, ID switches), on every object and on the objects
``eval`` counts (:func:`~fusion_core.evaluation.tracking.counted_only`).

    python -m scripts.track_effort WORK_DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fusion_core.annotation.effort import KINDS, total
from fusion_core.annotation.track_effort import measure_track_effort
from fusion_core.cli import main as cli
from fusion_core.evaluation.tracking import SIMILARITIES, counted_only, evaluate_tracking
from fusion_core.kitti import KittiDataset, SequenceBoxes, read_tracking_file
from fusion_core.samples import sample_root

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from sequence_run import run_sequence, sequence_inputs  # noqa: E402

#: the localisation threshold of ``eval``'s Car criteria (2D, BEV and 3D IoU ≥ 0.7): where a
#: label the effort counts right is a true positive
CRITERION = 0.7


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
        f"{effort.with_tracks} ({len(effort.track_script)} track operations costing "
        f"{effort.track_corrections} + {after['corrections']} frame operations "
        f"{ {k: after[k] for k in KINDS if after[k] and k != 'accept'} } + "
        f"{len(effort.track_ids)} box track ids); per-frame exact after: {after['exact']}; "
        f"frame by frame: {effort.frame_by_frame_operations} + "
        f"{len(effort.frame_by_frame_ids)} box track ids"
    )
    gt = read_tracking_file(labels)
    shown = (gt.frame_index >= 31) & (gt.frame_index <= 50)
    gt = SequenceBoxes(gt.frame_index[shown], gt.track_id[shown], gt.boxes[shown])
    corrected = {"frame by frame": work / "effort/frames/fused", "tracks": effort.corrected}
    for script, folder in corrected.items():
        out = work / "export" / script.replace(" ", "-")
        args = ["export", str(folder), "--format", "kitti-tracking", "--out", str(out)]
        assert cli(args) == 0
        tracked = read_tracking_file(out / "label_02" / f"{dataset.sequence}.txt")
        for scored, truth in (("every object", gt), ("counted objects", counted_only(gt))):
            for similarity in SIMILARITIES:
                sequences = {dataset.sequence: (truth, tracked)}
                car = evaluate_tracking(sequences, similarity, ("car",))["car"]
                print(
                    f"{script}, {scored}, {similarity}: HOTA {car.hota:.3f} (at α = {CRITERION}: "
                    f"{car.hota_at(CRITERION):.3f}) AssA {car.assa:.3f} LocA {car.loca:.3f} "
                    f"IDF1 {car.idf1:.3f} MOTA {car.mota:.3f} ID switches {car.id_switches} "
                    f"({car.gt_boxes} boxes of {car.gt_tracks} tracks)"
                )


if __name__ == "__main__":
    main()
