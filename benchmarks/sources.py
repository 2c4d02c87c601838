"""Median per-frame time of each detection-source stage on the shared KITTI frames.

Run: ``.venv/bin/python benchmarks/sources.py``. Prints one ``NAME_ms_median: X (cpu Y)`` line
per stage: the median wall time per frame and its CPU time (all threads).
Targets: YOLO 640 ≤ 150 ms, PointPillars pre+post ≤ 60 ms, clusters ≤ 150 ms.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from timing import median_ms

from fusion_core.samples import sample_dataset, sample_root


def yolo640_ms_median() -> tuple[float, float]:
    """YOLOv8n-seg 640 on full frames: letterbox, network, decode, NMS, full-image masks."""
    from fusion_core.sources.yolo_seg import YoloSegSource

    source = YoloSegSource(sample_root() / "models" / "yolov8n-seg-640.onnx")
    frames = list(sample_dataset())
    for frame in frames:
        frame.image  # noqa: B018 - load images before timing
    return median_ms(source, frames)


def random_pointpillars_state_dict(seed: int = 0) -> dict:
    """Random weights in zhulf0804/PointPillars' state_dict layout (no pretrained weights exist)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    state: dict = {}

    def conv(key: str, shape: tuple[int, ...], fan_in: int) -> None:
        state[key] = (rng.standard_normal(shape) * (2.0 / fan_in) ** 0.5).astype(np.float32)

    def norm(prefix: str, n: int) -> None:
        state[f"{prefix}.weight"] = rng.uniform(0.5, 1.5, n).astype(np.float32)
        state[f"{prefix}.bias"] = (rng.standard_normal(n) * 0.1).astype(np.float32)
        state[f"{prefix}.running_mean"] = (rng.standard_normal(n) * 0.1).astype(np.float32)
        state[f"{prefix}.running_var"] = rng.uniform(0.5, 1.5, n).astype(np.float32)

    conv("pillar_encoder.conv.weight", (64, 9, 1), 9)
    norm("pillar_encoder.bn", 64)
    width = 64
    for i, (channels, depth, up) in enumerate(((64, 3, 1), (128, 5, 2), (256, 5, 4))):
        for j in range(depth + 1):
            source = width if j == 0 else channels
            conv(f"backbone.multi_blocks.{i}.{3 * j}.weight", (channels, source, 3, 3), 9 * source)
            norm(f"backbone.multi_blocks.{i}.{3 * j + 1}", channels)
        conv(f"neck.decoder_blocks.{i}.0.weight", (channels, 128, up, up), channels)
        norm(f"neck.decoder_blocks.{i}.1", 128)
        width = channels
    for name, channels in (("cls", 18), ("reg", 42), ("dir_cls", 12)):
        conv(f"head.conv_{name}.weight", (channels, 384, 1, 1), 384)
        state[f"head.conv_{name}.bias"] = (rng.standard_normal(channels) * 0.5).astype(np.float32)
    return state


@functools.cache
def _pointpillars_runs(frame_count: int = 8):
    """A random-weight PointPillars source (ONNX in a temp dir) and the first frames' inputs:
    (source, frames with scans loaded, the network's outputs per frame)."""
    import tempfile
    from pathlib import Path

    import onnx

    from fusion_core.sources.pointpillars import PointPillarsConfig, PointPillarsSource
    from fusion_core.sources.pointpillars.onnx_export import build_onnx, network_weights
    from fusion_core.sources.pointpillars.pillars import pillarise

    config = PointPillarsConfig()
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "pointpillars_random.onnx"
        weights = network_weights(random_pointpillars_state_dict(), "zhulf0804", path)
        onnx.save(build_onnx(weights, config, "zhulf0804"), path)
        source = PointPillarsSource(path, config)
    frames = list(sample_dataset())[:frame_count]
    for frame in frames:
        frame.points_velo, frame.image  # noqa: B018 - load the scan and image before timing
    outputs = {}
    for frame in frames:
        pillars = pillarise(frame.points_velo, config)
        feeds = {"pillar_features": pillars.features, "pillar_coords": pillars.coords}
        outputs[frame.frame_id] = (feeds, source.session.run(None, feeds))
    return source, frames, outputs


def pointpillars_prepost_ms_median() -> tuple[float, float]:
    """PointPillars without the network: pillarisation, decoding, NMS, rect conversion."""
    from fusion_core.sources.pointpillars import detections_to_rect
    from fusion_core.sources.pointpillars.decode import decode_head
    from fusion_core.sources.pointpillars.pillars import pillarise

    source, frames, outputs = _pointpillars_runs()

    def prepost(frame) -> None:
        pillarise(frame.points_velo, source.config)
        cls_logits, box_deltas, dir_logits = outputs[frame.frame_id][1]
        detections = decode_head(
            cls_logits[0],
            box_deltas[0],
            dir_logits[0],
            source.anchors,
            source.config,
            source.convention,
        )
        detections_to_rect(detections, frame.calib, frame.image_shape, source.config)

    return median_ms(prepost, frames)


def pointpillars_network_ms_median() -> tuple[float, float]:
    """The PointPillars network alone (random weights, ONNX Runtime on the CPU)."""
    source, frames, outputs = _pointpillars_runs()
    return median_ms(lambda frame: source.session.run(None, outputs[frame.frame_id][0]), frames)


def clusters_ms_median() -> tuple[float, float]:
    """The clusters detector on full scans (~120k points): camera-view crop, ground, clustering,
    box fitting. Each call gets a fresh Frame, so the cached projection is timed too."""
    import numpy as np

    from fusion_core.model import Frame
    from fusion_core.sources.clusters import ClustersSource

    source = ClustersSource()
    frames = [
        Frame.from_arrays(f.frame_id, f.calib, f.image, np.array(f.points_velo))
        for f in sample_dataset()
    ]
    return median_ms(
        lambda f: source(Frame.from_arrays(f.frame_id, f.calib, f.image, f.points_velo)), frames
    )


STAGES: dict[str, Callable[[], tuple[float, float]]] = {
    "yolo640_ms_median": yolo640_ms_median,
    "pointpillars_prepost_ms_median": pointpillars_prepost_ms_median,
    "pointpillars_network_ms_median": pointpillars_network_ms_median,
    "clusters_ms_median": clusters_ms_median,
}


def main() -> None:
    for name, stage in STAGES.items():
        wall, cpu = stage()
        print(f"{name}: {wall:.1f} (cpu {cpu:.1f})", flush=True)


if __name__ == "__main__":
    main()
