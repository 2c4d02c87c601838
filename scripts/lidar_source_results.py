"""Write a LiDAR source's boxes as KITTI result files, one per frame, for ``fusion-review eval``.

Usage: ``.venv/bin/python scripts/lidar_source_results.py SPEC OUT [--data KITTI_ROOT]``, e.g.
``scripts/lidar_source_results.py clusters out/clusters`` then
``fusion-review eval out/clusters --gt ../shared/kitti/training``. The dataset defaults to the
shared sample frames (``fusion_core.samples.sample_dataset``). The files are the same as the
``baseline/`` folder of a ``fusion-review run`` with this LiDAR spec, which also needs a camera
source and runs the fusion.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from fusion_core.kitti import KittiDataset, write_results
from fusion_core.samples import sample_dataset
from fusion_core.sources import lidar_source


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", help="LiDAR source spec, e.g. clusters or file3d:DIR")
    parser.add_argument("out", type=Path, help="folder for the NNNNNN.txt result files")
    parser.add_argument("--data", help="KITTI root (default: the shared sample frames)")
    args = parser.parse_args(argv)
    dataset = KittiDataset(args.data) if args.data else sample_dataset()
    source = lidar_source(args.spec)
    for frame in tqdm(dataset, total=len(dataset), unit="frame"):
        write_results(args.out / f"{frame.frame_id}.txt", source(frame))


if __name__ == "__main__":
    main()
