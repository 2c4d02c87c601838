"""Write resources/class_priors.toml: the size of each KITTI class from the ground truth.

For every class of the label_2 files (DontCare left out): the median and the robust spread
(1.4826 × median absolute deviation, the standard deviation for normal data) of the box height,
width and length in metres, and the number of boxes. Fusion uses them for camera-only boxes and
for the depth of a mask from its 2D height.

    python scripts/make_class_priors.py [LABEL_DIR] [--out resources/class_priors.toml]

LABEL_DIR defaults to the sample pack's kitti/labels_full/label_2 (all 7481 training frames).
"""

from __future__ import annotations

import argparse
from collections.abc import Collection
from pathlib import Path

import numpy as np

from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import read_label
from fusion_core.samples import sample_root

PROJECT_ROOT = Path(__file__).resolve().parents[1]
MAD_TO_SIGMA = 1.4826


def class_dimensions(label_dir: Path, exclude: Collection[str] = ()) -> dict[str, np.ndarray]:
    """Per class, the (N, 3) (h, w, l) of every labelled box in ``label_dir``, metres, but those
    of the frames named in ``exclude``."""
    rows: dict[str, list[np.ndarray]] = {}
    for path in sorted(label_dir.glob("*.txt")):
        if path.stem in exclude:
            continue
        boxes = read_label(path)
        for name in np.unique(boxes.class_name):
            if name != "DontCare":
                rows.setdefault(str(name), []).append(boxes.dimensions[boxes.class_name == name])
    return {name: np.concatenate(parts) for name, parts in sorted(rows.items())}


def priors_toml(dimensions: dict[str, np.ndarray], source: str) -> str:
    lines = [
        "# Class size priors from KITTI label_2 ground truth, metres; written by",
        "# scripts/make_class_priors.py (do not edit by hand).",
        f"# source: {source}",
        "# median_*: median; spread_*: 1.4826 x median absolute deviation.",
        "",
    ]
    for name, hwl in dimensions.items():
        median = np.median(hwl, axis=0)
        spread = MAD_TO_SIGMA * np.median(np.abs(hwl - median), axis=0)
        lines.append(f"[{name}]")
        lines.append(f"count = {len(hwl)}")
        for axis, key in enumerate(("h", "w", "l")):
            lines.append(f"median_{key}_m = {median[axis]:.3f}")
        for axis, key in enumerate(("h", "w", "l")):
            lines.append(f"spread_{key}_m = {spread[axis]:.3f}")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("label_dir", nargs="?", type=Path)
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "resources/class_priors.toml")
    args = parser.parse_args()
    label_dir = args.label_dir or sample_root() / "kitti/labels_full/label_2"
    dimensions = class_dimensions(label_dir)
    count = len(list(label_dir.glob("*.txt")))
    source = f"{count} files of {label_dir.name}/ in {label_dir.parent.name}/"
    atomic_write_text(args.out, priors_toml(dimensions, source))
    print(f"wrote {args.out} ({', '.join(f'{k} {len(v)}' for k, v in dimensions.items())})")


if __name__ == "__main__":
    main()
