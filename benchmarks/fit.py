"""Share of a run's geometry corrections that one ``fit_to_points`` resolves.

Run: ``.venv/bin/python benchmarks/fit.py RUN [RUN ...] --gt ../shared/kitti/training``. A
*geometry case* is a fused label of an evaluated class whose nearest ground-truth object of the
same class (BEV centre within 2 m) it misses at the strict criterion (3D IoU ≥ 0.7 Car, 0.5
Pedestrian / Cyclist): the labels `fusion-review effort` fixes with ``fit_to_points`` or
``set_box``. Each is fitted once (``FitToPoints`` on the label as fusion wrote it) and its 3D IoU
with the object compared with the strict and the loose (0.5 / 0.25 / 0.25) thresholds. Prints
per run: cases, resolved strict, resolved loose, the median IoU before and after; with
``--verbose`` one line a case; with ``--oracle``, for the cases one fit leaves below the strict
criterion, how many it would resolve with one group of the fitted box's fields replaced by the
truth's (the centre, the bottom, the height, the footprint's width and length, the yaw): which
cue, made exact, would pay most.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.operations import FitToPoints
from fusion_core.annotation.review import FrameReview
from fusion_core.errors import OperationError
from fusion_core.geometry import iou_3d
from fusion_core.kitti import read_label
from fusion_core.runs import RunFolder

STRICT = {"Car": 0.7, "Pedestrian": 0.5, "Cyclist": 0.5}
LOOSE = {"Car": 0.5, "Pedestrian": 0.25, "Cyclist": 0.25}
REACH_M = 2.0
#: the fitted box's fields (x, y, z, h, w, l, ry) that ``--oracle`` replaces by the truth's
ORACLE_FIELDS = {
    "centre": [0, 2],
    "bottom": [1],
    "height": [3],
    "footprint size": [4, 5],
    "centre and footprint size": [0, 2, 4, 5],
    "yaw": [6],
}


def cases(run_root: Path, gt_dir: Path, verbose: bool) -> list[tuple]:
    """(class, IoU before, IoU after, (7,) fitted box or None, (7,) truth) of every geometry
    case of the run."""
    found = []
    for frame_id in RunFolder(run_root).frame_ids():
        inputs, _ = load_inputs(run_root, frame_id)
        review = FrameReview.start(inputs.result)
        gt = read_label(gt_dir / "label_2" / f"{frame_id}.txt")
        for label in review.labels:
            cls = label.class_name
            rows = np.flatnonzero(gt.class_name == cls)
            if cls not in STRICT or not len(rows):
                continue
            box = label.box.array7
            distance = np.hypot(*(gt.array7[rows][:, [0, 2]] - box[0, [0, 2]]).T)
            row = rows[int(np.argmin(distance))]
            if distance.min() > REACH_M:
                continue
            before = float(iou_3d(box, gt.array7[[row]])[0, 0])
            if before >= STRICT[cls]:
                continue
            try:
                fitted = FitToPoints(label.label_id).apply(review, inputs).label(label.label_id)
                after = float(iou_3d(fitted.box.array7, gt.array7[[row]])[0, 0])
            except OperationError:
                fitted, after = None, before
            if verbose:
                shown = None if fitted is None else np.round(fitted.box.array7[0], 2)
                print(
                    f"{frame_id} {cls:10s} {before:.2f} -> {after:.2f}  "
                    f"gt {np.round(gt.array7[row], 2)}  box {np.round(box[0], 2)}  fit {shown}"
                )
            found.append(
                (
                    cls,
                    before,
                    after,
                    None if fitted is None else fitted.box.array7[0],
                    gt.array7[row],
                )
            )
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--gt", type=Path, required=True)
    parser.add_argument("--verbose", action="store_true")
    parser.add_argument("--oracle", action="store_true")
    args = parser.parse_args()
    for run in args.runs:
        found = cases(run, args.gt, args.verbose)
        strict = sum(after >= STRICT[c] for c, _, after, *_ in found)
        loose = sum(after >= LOOSE[c] for c, _, after, *_ in found)
        before = np.median([b for _, b, *_ in found]) if found else float("nan")
        after = np.median([a for _, _, a, *_ in found]) if found else float("nan")
        print(
            f"{run}: {len(found)} geometry cases; one fit resolves {strict} strict "
            f"({100 * strict / max(len(found), 1):.0f} %), {loose} loose "
            f"({100 * loose / max(len(found), 1):.0f} %); median 3D IoU {before:.2f} -> {after:.2f}"
        )
        if args.oracle:
            print(oracle(found))


def oracle(found: list[tuple]) -> str:
    """How many of the cases left below the strict criterion each exact cue would resolve."""
    left = [(c, f, t) for c, _, after, f, t in found if after < STRICT[c] and f is not None]
    counts = []
    for name, fields in ORACLE_FIELDS.items():
        resolved = 0
        for cls, fitted, truth in left:
            box = fitted.copy()
            box[fields] = truth[fields]
            resolved += float(iou_3d(box[None], truth[None])[0, 0]) >= STRICT[cls]
        counts.append(f"{name} {resolved}")
    return f"  of {len(left)} unresolved, exact " + ", ".join(counts)


if __name__ == "__main__":
    main()
