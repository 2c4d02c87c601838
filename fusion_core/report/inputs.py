"""Reading one frame of a ``fusion-review run`` output folder (see the run output contract).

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
from fusion_core.sources import camera_source


@dataclass(frozen=True, slots=True)
class RunFrame:
    """One frame's fusion outputs: the fused and baseline (LiDAR stream) result boxes, the
    FusionResult whose ``lidar_index`` values index ``baseline``, the camera detections."""

    fused: Boxes3D
    baseline: Boxes3D
    result: FusionResult
    camera: Detections2D | None


class RunFolder:
    """The output folder of ``fusion-review run``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not (self.root / "fused").is_dir() or not (self.root / "frames").is_dir():
            raise InputFileError(
                self.root, "not a `fusion-review run` output folder: expected fused/ and frames/"
            )
        self._camera = None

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
            self.root / "camera" / f"{frame_id}.json",
        ]

    def read(self, frame: Frame) -> RunFrame:
        fused_path, baseline_path, result_path, _ = self.input_paths(frame.frame_id)
        baseline = read_results(baseline_path) if baseline_path.is_file() else Boxes3D.empty()
        if not result_path.is_file():
            raise InputFileError(result_path, "missing: every fused frame needs its record")
        result = result_from_dict(_read_json(result_path), source=str(result_path))
        if result.frame_id != frame.frame_id:
            raise InputFileError(
                result_path, f"frame_id {result.frame_id!r}: expected {frame.frame_id!r}"
            )
        return RunFrame(read_results(fused_path), baseline, result, self._detections(frame))

    def _detections(self, frame: Frame) -> Detections2D | None:
        folder = self.root / "camera"
        if not (folder / f"{frame.frame_id}.json").is_file():
            return None
        if self._camera is None:
            self._camera = camera_source(f"file2d:{folder}")
        return self._camera(frame)


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise InputFileError(path, f"cannot read it: {error}") from None
    except json.JSONDecodeError as error:
        raise InputFileError(path, f"not JSON: {error.msg}", line=error.lineno) from None
