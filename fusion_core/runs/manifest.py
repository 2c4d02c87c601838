"""The run manifest ``run.json``: what a run fused, from where and how, read in one place.

Every reader of a run's setup goes through :class:`RunManifest`, so that all apply one policy:
a run's config or dataset that the manifest lacks is an error naming ``run.json`` (a folder not
written by ``fusion-review run``), never a silent default. The dataset is stored twice
(docs/formats.md): absolute (``dataset``), so that the run folder can be used from any
directory, and relative to the run folder (``dataset_relative``), so that a tree moved whole
(run folder and dataset together) still finds it. A manifest written before either held the
path as typed, relative to the directory ``run`` was started in; it is still read so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from fusion_core.config import FusionConfig, config_from_dict
from fusion_core.errors import ConfigError, DatasetError, InputFileError
from fusion_core.io_utils import read_json_object
from fusion_core.kitti import KittiDataset
from fusion_core.runs.pool import FrameFailure

_TEXT_KEYS = ("dataset", "dataset_relative", "split", "sequence", "camera", "lidar")


@dataclass(frozen=True, slots=True)
class RunManifest:
    """A run's ``run.json``; a key the file lacks is None (or empty).

    ``path``: the file. ``dataset``: the KITTI root, absolute (as typed in older manifests);
    ``dataset_relative``: the same relative to the run folder. ``split``: the split the run
    took its frames from; ``sequence``: the tracking or odometry sequence it fused (None for
    object frames). ``camera``, ``lidar``: the source specs. ``config``: the fusion config
    as written (``config_to_dict``; its canonical JSON fingerprints a review's inputs).
    ``frame_ids``: every frame the folder's runs were asked for; ``failed``: those that failed.
    """

    path: Path
    dataset: str | None = None
    dataset_relative: str | None = None
    split: str | None = None
    sequence: str | None = None
    camera: str | None = None
    lidar: str | None = None
    config: dict[str, Any] | None = None
    frame_ids: tuple[str, ...] = ()
    failed: tuple[FrameFailure, ...] = ()

    @classmethod
    def of_run(cls, path: Path, dataset: str | Path, **setup: Any) -> RunManifest:
        """The manifest a run writes at ``path`` (``RUN/run.json``), its ``dataset`` stored both
        ways."""
        return cls(path, **setup).with_dataset(dataset)

    @classmethod
    def read(cls, path: str | Path) -> RunManifest:
        """The manifest at ``path``; an empty one where there is no file. :class:`InputFileError`
        naming the file and the key when it is no run manifest."""
        path = Path(path)
        if not path.is_file():
            return cls(path)
        try:
            data = read_json_object(path)
        except InputFileError as error:
            raise InputFileError(path, f"not a run manifest ({error.problem})") from None
        values: dict[str, Any] = {}
        for key in _TEXT_KEYS:
            value = data.get(key)
            if value is not None and not isinstance(value, str):
                raise InputFileError(path, f"{key}: expected a string, got {value!r}")
            values[key] = value
        config = data.get("config")
        if config is not None and not isinstance(config, dict):
            raise InputFileError(path, f"config: expected an object, got {type(config).__name__}")
        frame_ids = data.get("frame_ids", [])
        if not isinstance(frame_ids, list) or not all(isinstance(i, str) for i in frame_ids):
            raise InputFileError(path, "frame_ids: expected a list of frame ids")
        try:
            failed = tuple(FrameFailure.from_dict(f) for f in data.get("failed", []))
        except (AttributeError, KeyError, TypeError) as error:
            raise InputFileError(
                path, f"failed: expected a list of failed frames ({error})"
            ) from None
        return cls(path, **values, config=config, frame_ids=tuple(frame_ids), failed=failed)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``run.json`` (keys the run did not set left out)."""
        data = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("path", "failed", "frame_ids") and getattr(self, f.name) is not None
        }
        data["frame_ids"] = list(self.frame_ids)
        if self.failed:
            data["failed"] = [f.to_dict() for f in sorted(self.failed, key=lambda f: f.frame_id)]
        return data

    def with_dataset(self, dataset: str | Path) -> RunManifest:
        """The manifest naming ``dataset`` (a path as given, relative to the working
        directory), absolute and relative to the run folder."""
        absolute = os.path.abspath(dataset)
        relative = os.path.relpath(absolute, os.path.abspath(self.path.parent))
        return replace(self, dataset=absolute, dataset_relative=relative)

    def moved_to(self, path: Path) -> RunManifest:
        """The manifest of another run folder over the same dataset (``path`` its run.json)."""
        if path == self.path or self.dataset is None:
            return replace(self, path=path)
        try:
            dataset: str | Path = self.dataset_root()
        except DatasetError:
            dataset = self.dataset  # not found from here either: kept as it is
        return replace(self, path=path).with_dataset(dataset)

    # --- what a run was made with ---------------------------------------------------------

    def fusion_config(self) -> FusionConfig:
        """The run's fusion config; :class:`InputFileError` naming the manifest where it has
        none or a bad one."""
        if self.config is None:
            raise InputFileError(self.path, "no config: not written by `fusion-review run`")
        try:
            return config_from_dict(self.config)
        except ConfigError as error:
            raise InputFileError(self.path, f"config: {error}") from None

    def dataset_root(self, given: str | Path | None = None) -> Path:
        """The root of :meth:`open_dataset`."""
        return self.open_dataset(given).root

    def open_dataset(self, given: str | Path | None = None) -> KittiDataset:
        """The run's KITTI dataset (its sequence, where it fused one): ``given`` where given (a
        dataset that has moved), else the manifest's, absolute or, failing that, relative to
        the run folder. :class:`DatasetError` naming the manifest and each path tried when
        none is a dataset."""
        if given is not None:
            return KittiDataset(given, sequence=self.sequence)
        if self.dataset is None:
            raise DatasetError(f"{self.path}: names no dataset; give the run's dataset")
        tried = [Path(self.dataset)]
        if self.dataset_relative is not None:
            tried.append(self.path.parent / self.dataset_relative)
        for root in tried:
            try:
                return KittiDataset(root, sequence=self.sequence)
            except DatasetError:
                continue
        where = " nor ".join(str(root) for root in tried)
        raise DatasetError(
            f"{self.path}: its dataset is not found ({where} is a KITTI dataset); give the "
            "run's dataset"
        )
