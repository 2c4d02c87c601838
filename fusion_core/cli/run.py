"""``fusion-review run DATASET --camera SPEC --lidar SPEC --out DIR``: fuse a dataset's frames.

Per frame NNNNNN it writes, each file atomically:

* ``DIR/fused/NNNNNN.txt``: the fused objects, a KITTI result file;
* ``DIR/baseline/NNNNNN.txt``: the LiDAR stream alone, a KITTI result file;
* ``DIR/camera/NNNNNN.json``: the camera detections (COCO-style JSON, RLE masks; the spec
  ``file2d:DIR/camera`` reads them back);
* ``DIR/frames/NNNNNN.json``: the FusionResult with provenance and dropped candidates
  (:func:`fusion_core.fusion.record.result_to_dict`);

and ``DIR/run.json``: the config (``--config``, default ``resources/configs/paper.toml``, with
any ``--set SECTION.KEY=VALUE`` applied), the source specs and the frame ids. A rerun skips the
frames whose four files all exist (``--force`` redoes them); it refuses an output folder made
with another config or other sources, which would mix two setups in one result set.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

from tqdm import tqdm

from fusion_core.config import (
    PAPER_CONFIG,
    FusionConfig,
    config_to_dict,
    load_config,
    with_overrides,
)
from fusion_core.errors import ConfigError, DatasetError, InputFileError
from fusion_core.fusion import fuse, result_to_dict
from fusion_core.fusion.engine import class_priors
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset, write_results
from fusion_core.sources import camera_source, coco_json, lidar_source

OUTPUTS = (("fused", ".txt"), ("baseline", ".txt"), ("camera", ".json"), ("frames", ".json"))


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="fuse camera and LiDAR detections over a dataset's frames",
        description="Fuse a camera source with a LiDAR source frame by frame; write fused and "
        "baseline KITTI result files, the camera detections and every frame's provenance.",
    )
    parser.add_argument("dataset", help="KITTI root (training/, ImageSets/) or a data folder")
    parser.add_argument("--camera", required=True, help="camera source spec, e.g. yolo:M.onnx")
    parser.add_argument("--lidar", required=True, help="LiDAR source spec, e.g. file3d:DIR")
    parser.add_argument(
        "--config", type=Path, help=f"fusion config TOML (default {PAPER_CONFIG.name})"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one config value (a TOML value), e.g. decisions.rescue=false; repeatable",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--frames", help="frame ids, comma-separated (e.g. 000134,7)")
    which.add_argument("--split", help="a split name in ImageSets/ or a split file")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument("--force", action="store_true", help="redo frames already written")
    parser.set_defaults(func=run)


@dataclass(frozen=True, slots=True)
class RunSetup:
    """What one run fuses: the dataset, the two source specs and the config."""

    dataset_root: str
    split: str | None
    camera: str
    lidar: str
    config: FusionConfig
    out: Path


def run(args: argparse.Namespace) -> int:
    config = with_settings(load_config(args.config or PAPER_CONFIG), args.set)
    class_priors(config)  # a missing or incomplete priors file fails before anything is written
    if args.workers < 1:
        raise ConfigError(f"--workers: expected a positive number, got {args.workers}")
    dataset = KittiDataset(args.dataset, split=args.split)
    frame_ids = _selected_ids(dataset, args.frames)
    setup = RunSetup(str(dataset.root), args.split, args.camera, args.lidar, config, args.out)
    _start_worker(setup)  # builds both sources: a bad spec fails before anything is written
    _write_run_record(setup, frame_ids, args.force)
    todo = [i for i in frame_ids if args.force or not frame_done(args.out, i)]
    skipped = len(frame_ids) - len(todo)
    with tqdm(total=len(todo), unit="frame", desc="fusion") as progress:
        if args.workers == 1 or len(todo) <= 1:
            for frame_id in todo:
                _process(frame_id)
                progress.update()
        else:
            # spawn, not fork: a forked child inherits ONNX Runtime's thread pool locked
            with ProcessPoolExecutor(
                args.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker,
                initargs=(setup,),
            ) as pool:
                for _ in pool.map(_process, todo):
                    progress.update()
    print(f"fused {len(todo)} frames into {args.out} ({skipped} already done)")
    return 0


def with_settings(config: FusionConfig, settings: list[str]) -> FusionConfig:
    """``config`` with ``SECTION.KEY=VALUE`` settings applied (VALUE in TOML syntax)."""
    sections_of = {f.name for f in fields(config) if is_dataclass(getattr(config, f.name))}
    sections: dict[str, dict] = {}
    for setting in settings:
        key, equals, value = setting.partition("=")
        section, _, name = key.strip().partition(".")
        if not (equals and name and value.strip() and section in sections_of):
            raise ConfigError(
                f"--set {setting!r}: expected SECTION.KEY=VALUE with SECTION one of "
                f"{', '.join(sorted(sections_of))}, e.g. matching.match_distance_m=1.5"
            )
        try:
            parsed = tomllib.loads(f"value = {value.strip()}")["value"]
        except tomllib.TOMLDecodeError:
            raise ConfigError(f"--set {setting!r}: VALUE must be a TOML value") from None
        sections.setdefault(section, {})[name] = parsed
    try:
        return with_overrides(config, **sections)
    except ConfigError as exc:
        raise ConfigError(f"--set: {exc}") from None


def output_path(out: Path, folder: str, frame_id: str) -> Path:
    """``out/FOLDER/NNNNNN.txt|.json``: one of a frame's files of :data:`OUTPUTS`."""
    suffix = dict(OUTPUTS)[folder]
    return Path(out) / folder / f"{frame_id}{suffix}"


def frame_done(out: Path, frame_id: str) -> bool:
    """Whether all of a frame's output files exist."""
    return all(output_path(out, folder, frame_id).is_file() for folder, _ in OUTPUTS)


def _selected_ids(dataset: KittiDataset, frames: str | None) -> list[str]:
    if frames is None:
        return list(dataset.frame_ids)
    ids = []
    for text in frames.replace(" ", ",").split(","):
        if not text:
            continue
        if not text.isdigit():
            raise ConfigError(f"--frames: expected frame ids (digits), got {text!r}")
        frame_id = f"{int(text):06d}"
        if frame_id not in dataset:
            raise DatasetError(f"--frames: frame {frame_id} is not in {dataset.root}")
        ids.append(frame_id)
    if not ids:
        raise ConfigError(f"--frames: expected comma-separated frame ids, got {frames!r}")
    return ids


def _write_run_record(setup: RunSetup, frame_ids: list[str], force: bool) -> None:
    record = {
        "dataset": setup.dataset_root,
        "split": setup.split,
        "camera": setup.camera,
        "lidar": setup.lidar,
        "config": config_to_dict(setup.config),
        "frame_ids": frame_ids,
    }
    path = setup.out / "run.json"
    if path.is_file() and not force:
        previous = _read_run_record(path)
        for key in ("camera", "lidar", "config"):
            if previous.get(key) != record[key]:
                raise ConfigError(
                    f"{path}: this folder holds a run with another {key}; use --force to "
                    "redo it with the new setup, or another --out"
                )
        record["frame_ids"] = sorted(set(previous.get("frame_ids", [])) | set(frame_ids))
    atomic_write_text(path, json.dumps(record, indent=2) + "\n")


def _read_run_record(path: Path) -> dict:
    """The ``run.json`` of an earlier run in the same output folder."""
    hint = "use --force to redo the run, or another --out"
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(path, f"not a run record ({exc}); {hint}") from None
    if not isinstance(record, dict):
        raise InputFileError(path, f"not a run record (expected a JSON object); {hint}")
    return record


_WORKER: dict = {}


def _start_worker(setup: RunSetup) -> None:
    """Per process: the dataset and both sources, built once."""
    _WORKER.update(
        setup=setup,
        dataset=KittiDataset(setup.dataset_root, split=setup.split),
        camera=camera_source(setup.camera),
        lidar=lidar_source(setup.lidar),
    )


def _process(frame_id: str) -> str:
    setup: RunSetup = _WORKER["setup"]
    frame = _WORKER["dataset"].frame(frame_id)
    detections = _WORKER["camera"](frame)
    boxes = _WORKER["lidar"](frame)
    result = fuse(frame, detections, boxes, setup.config)
    out = setup.out
    write_results(output_path(out, "fused", frame_id), result.boxes())
    write_results(output_path(out, "baseline", frame_id), boxes)
    coco_json.write_detections(
        output_path(out, "camera", frame_id), detections, frame.image_shape, frame_id
    )
    atomic_write_text(
        output_path(out, "frames", frame_id), json.dumps(result_to_dict(result), indent=1) + "\n"
    )
    return frame_id
