"""A run's fused boxes, each fitted by ``fit_box`` as ``fit_to_points`` fits it, as result files.

Run: ``.venv/bin/python benchmarks/fit_in_fusion.py RUN OUT``, then ``fusion-review eval`` of
``RUN/fused`` and of ``OUT`` against the same labels: the fit used as fusion's refinement (after
the decisions, on every kept box, with the whole scan's points and the camera mask it was made
from; a box it cannot fit, and every 2D box, kept as fused), measured both ways. For a run
whose config refines, ``run --set refinement.fit_size=true`` measures the same inside the
engine.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.kitti_labels import LABEL_DECIMALS
from fusion_core.fusion.fit import fit_box
from fusion_core.kitti import write_results
from fusion_core.model import Boxes3D
from fusion_core.runs import RunFolder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    fitted_count = total = 0
    for frame_id in RunFolder(args.run).frame_ids():
        inputs, _ = load_inputs(args.run, frame_id)
        boxes = inputs.result.boxes()
        ground = inputs.fusion.in_view.ground
        points = inputs.points_rect
        points = points[ground.height(points) > inputs.config.lifting.ground_clearance_m]
        array7 = boxes.array7.copy()
        for i, class_name in enumerate(boxes.class_name):
            prior = inputs.fusion.priors.get(str(class_name))
            if prior is None:
                continue
            box7, refinement = fit_box(
                array7[i],
                points,
                ground,
                prior,
                inputs.config.refinement,
                inputs.silhouette(inputs.result.objects[i].provenance.camera_index),
                inputs.points_rect,
                str(class_name),
            )
            total += 1
            if refinement.applied:
                array7[i] = np.round(box7, LABEL_DECIMALS)
                fitted_count += 1
        refit = Boxes3D.create(
            boxes.class_name, array7[:, :3], array7[:, 3:6], array7[:, 6], boxes.score, boxes.box2d
        )
        write_results(args.out / f"{frame_id}.txt", refit)
    print(f"{fitted_count} of {total} fused boxes fitted into {args.out}")


if __name__ == "__main__":
    main()
