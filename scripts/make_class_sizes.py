"""Write resources/class_sizes.csv: the joint size distribution of each KITTI class.

For every class of the label_2 files (DontCare left out): each distinct labelled (h, w, l),
metres, and how many boxes have it. The labels of the frames the sample pack holds with their
scans (kitti/training, kitti/reduced/training) are left out, so that the fit
(:mod:`fusion_core.fusion.fit`) is measured on those frames with a distribution they did not make.

    python scripts/make_class_sizes.py [LABEL_DIR] [--out resources/class_sizes.csv]

LABEL_DIR defaults to the sample pack's kitti/labels_full/label_2 (all 7481 training frames).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from make_class_priors import PROJECT_ROOT, class_dimensions

from fusion_core.fusion.sizes import SIZES_HEADER
from fusion_core.io_utils import atomic_write_text
from fusion_core.samples import sample_root

#: the sample pack's folders whose frames have scans: the fit is measured on them
HELD_OUT = ("kitti/training/label_2", "kitti/reduced/training/label_2")


def sizes_csv(dimensions: dict[str, np.ndarray]) -> str:
    """The CSV text: a header, then one row per class and distinct size with its count."""
    rows = [SIZES_HEADER]
    for name, hwl in dimensions.items():
        distinct, count = np.unique(np.round(hwl, 2), axis=0, return_counts=True)
        rows += [
            f"{name},{h:.2f},{w:.2f},{ln:.2f},{n}"
            for (h, w, ln), n in zip(distinct, count, strict=True)
        ]
    return "\n".join(rows) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("label_dir", nargs="?", type=Path)
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "resources/class_sizes.csv")
    args = parser.parse_args()
    root = sample_root()
    label_dir = args.label_dir or root / "kitti/labels_full/label_2"
    held_out = {p.stem for folder in HELD_OUT for p in (root / folder).glob("*.txt")}
    dimensions = class_dimensions(label_dir, exclude=held_out)
    atomic_write_text(args.out, sizes_csv(dimensions))
    counts = ", ".join(f"{k} {len(v)}" for k, v in dimensions.items())
    print(f"wrote {args.out} ({counts} boxes; {len(held_out)} frames held out)")


if __name__ == "__main__":
    main()
