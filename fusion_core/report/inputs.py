"""Reading one frame of a ``fusion-review run`` output folder (docs/formats.md, "Run output
folder").

``DIR/fused/NNNNNN.txt`` and ``DIR/baseline/NNNNNN.txt``: KITTI result files;
``DIR/frames/NNNNNN.json``: the FusionResult; ``DIR/camera/NNNNNN.json``: the camera
detections (optional: without them the camera view has no masks); ``DIR/run.json``: the setup.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fusion_core.errors import InputFileError
from fusion_core.fusion.record import result_from_dict
from fusion_core.kitti import read_results
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult
from fusion_core.sources.coco_json import detections_path, read_detections


@dataclass(frozen=True, slots=True)
class RunFrame:
    """One frame's fusion outputs: the fused and baseline (LiDAR stream) result boxes (rect, as
    read back from the KITTI result files), the FusionResult whose ``lidar_index`` values index
    ``baseline``, the camera detections (None when the run wrote none)."""

    fused: Boxes3D
    baseline: Boxes3D
    result: FusionResult
    camera: Detections2D | None


class RunFolder:
    """The output folder of ``fusion-review run``; every reader raises :class:`InputFileError`
    naming the file that is missing or malformed."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        missing = [name for name in ("fused", "frames") if not (self.root / name).is_dir()]
        if missing:
            raise InputFileError(
                self.root,
                "not a `fusion-review run` output folder: expected fused/ and frames/, "
                f"no {' or '.join(f'{name}/' for name in missing)}",
            )

    def frame_ids(self) -> list[str]:
        """The ids of the frames with a fused result file, sorted."""
        ids = sorted(path.stem for path in (self.root / "fused").glob("*.txt"))
        if not ids:
            raise InputFileError(self.root / "fused", "no result files (NNNNNN.txt) in it")
        return ids

    def run_record(self) -> dict:
        """The run's ``run.json`` (config, source specs, frame ids); empty if absent."""
        path = self.root / "run.json"
        return _read_json(path) if path.is_file() else {}

    def input_paths(self, frame_id: str) -> list[Path]:
        """The files one frame's outputs are read from (for staleness checks)."""
        return [
            self.root / "fused" / f"{frame_id}.txt",
            self.root / "baseline" / f"{frame_id}.txt",
            self.root / "frames" / f"{frame_id}.json",
            detections_path(self.root / "camera", frame_id),
        ]

    def result(self, frame_id: str) -> FusionResult:
        """The frame's fusion record (``frames/NNNNNN.json``), which every fused frame has."""
        result_path = self.input_paths(frame_id)[2]
        if not result_path.is_file():
            raise InputFileError(result_path, "missing: every fused frame needs its record")
        result = result_from_dict(_read_json(result_path), source=str(result_path))
        if result.frame_id != frame_id:
            raise InputFileError(
                result_path, f"frame_id {result.frame_id!r}: expected {frame_id!r}"
            )
        return result

    def read(self, frame: Frame, with_camera: bool = True) -> RunFrame:
        """The frame's outputs (the camera detections only ``with_camera``); baseline and camera
        files are optional, the others not."""
        fused_path, baseline_path, _, camera_path = self.input_paths(frame.frame_id)
        baseline = read_results(baseline_path) if baseline_path.is_file() else Boxes3D.empty()
        result = self.result(frame.frame_id)
        camera = None
        if with_camera and camera_path.is_file():
            camera = read_detections(camera_path, frame.image_shape)
        return RunFrame(read_results(fused_path), baseline, result, camera)


def _read_json(path: Path) -> dict:
    """The JSON object in ``path``; :class:`InputFileError` naming it when it holds none."""
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise InputFileError(path, f"cannot read it: {error}") from None
    except json.JSONDecodeError as error:
        raise InputFileError(path, f"not JSON: {error.msg}", line=error.lineno) from None
    if not isinstance(document, dict):
        raise InputFileError(path, f"expected a JSON object, found a {type(document).__name__}")
    return document
