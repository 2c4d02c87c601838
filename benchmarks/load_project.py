"""Median time to load one KITTI frame and project its scan into image_2.

Run: ``.venv/bin/python benchmarks/load_project.py [--runs N]``. Each run builds a fresh
:class:`~fusion_core.model.Frame` (calib read, velodyne memory-mapped, image read for its shape)
and computes ``frame.projected`` for its ~120k points; the files stay in the OS page cache
after the first run, as when a user steps through frames. Target: ≤ 15 ms.
Also prints the median of each part (calib, image, projection alone) to show where time goes,
and each median's CPU time.
"""

from __future__ import annotations

import argparse

from timing import median_ms

from fusion_core.geometry import project_velo_to_image
from fusion_core.samples import sample_dataset

FRAME_ID = "000008"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="timed runs (default 50, min 20)")
    runs = max(parser.parse_args().runs, 20)
    dataset = sample_dataset()
    loaded = dataset.frame(FRAME_ID)
    points, shape = loaded.points_velo[:, :3], loaded.image_shape
    parts = {
        "load_project_ms_median": lambda: dataset.frame(FRAME_ID).projected,
        "calib_ms_median": lambda: dataset.frame(FRAME_ID),
        "image_ms_median": lambda: dataset.frame(FRAME_ID).image_shape,
        "project_ms_median": lambda: project_velo_to_image(points, loaded.calib, shape),
    }
    print(f"frame {FRAME_ID}: {len(points)} points, {len(loaded.projected.index)} in the image")
    for name, run in parts.items():
        wall, cpu = median_ms(lambda _, run=run: run(), range(runs))
        print(f"{name}: {wall:.2f} (cpu {cpu:.2f})", flush=True)


if __name__ == "__main__":
    main()
