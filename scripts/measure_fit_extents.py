"""Measure how a face's points extend past the labelled box: ``fit.EXTENT_MODELS``.

For every labelled object of a class with a size prior in a labelled drive with scans: its
points as ``fit_to_points`` gathers them (the label as the box, the frame's ground removed),
its :func:`~fusion_core.fusion.fit.footprint`, and, along each of the (length, width) axes
whose face the fit takes as seen whole (by the class's model as it stands: run it again after
changing the model, until what it prints is the model), the points' extent minus the label's
size. Prints per class
and axis the count, the median and the robust spread (1.4826 × the median absolute deviation)
of those excesses, and the share of them more than ``CUT_SPREADS`` spreads below the median
(faces an occluder cut short); and the median error of the footprint's heading.

    python scripts/measure_fit_extents.py [ROOT] [--sequence 0001]

ROOT defaults to the sample pack's kitti_tracking (sequence 0001, frames 31–50), a drive the
fit's figures (the 33 object frames of kitti/training) are not measured on.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.fusion.engine import class_priors
from fusion_core.fusion.fit import (
    CUT_SPREADS,
    EXTENT_MODELS,
    UNMEASURED_EDGES,
    footprint,
    gather_points,
)
from fusion_core.fusion.points_in_view import scan_above_ground
from fusion_core.kitti import KittiDataset
from fusion_core.samples import sample_root

MAD_TO_SIGMA = 1.4826


def measured(dataset: KittiDataset, config: FusionConfig) -> dict[str, dict[str, list[float]]]:
    """Per class: the extent − size of every face seen whole, by axis ("length", "width"), and
    the footprint's heading error (degrees, modulo 180°) of every object ("heading")."""
    priors = class_priors(config)
    found: dict[str, dict[str, list[float]]] = {}
    for frame_id in dataset.available_ids:
        above, _ = scan_above_ground(dataset.frame(frame_id), config.lifting)
        labels = dataset.labels(frame_id)
        for box7, name in zip(labels.array7, labels.class_name, strict=True):
            if name not in priors:
                continue
            _, kept = gather_points(box7, above, priors[name], config.refinement)
            if len(kept) < config.refinement.min_points:
                continue
            model = EXTENT_MODELS.get(str(name), UNMEASURED_EDGES)
            shape = footprint(kept, float(box7[6]), priors[name], model)
            span = shape.extent[:, 1] - shape.extent[:, 0] - box7[[5, 4]]
            values = found.setdefault(str(name), {"length": [], "width": [], "heading": []})
            for axis, key in enumerate(("length", "width")):
                if shape.measured[axis]:
                    values[key].append(float(span[axis]))
            error = np.degrees(shape.yaw - box7[6])
            values["heading"].append(float(abs((error + 90.0) % 180.0 - 90.0)))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", type=Path)
    parser.add_argument("--sequence", default="0001")
    args = parser.parse_args()
    root = args.root or sample_root() / "kitti_tracking"
    dataset = KittiDataset(root, sequence=args.sequence)
    for name, values in sorted(measured(dataset, FusionConfig()).items()):
        for axis in ("length", "width"):
            if values[axis]:
                v = np.array(values[axis])
                median = np.median(v)
                spread = MAD_TO_SIGMA * np.median(np.abs(v - median))
                cut = np.mean(v < median - CUT_SPREADS * spread)
                print(
                    f"{name} {axis}: {len(v)} faces, excess {median:+.3f} m, "
                    f"spread {spread:.3f} m, cut {cut:.3f}"
                )
        heading = np.median(values["heading"])
        print(f"{name} heading: {len(values['heading'])} objects, median error {heading:.2f}°")


if __name__ == "__main__":
    main()
