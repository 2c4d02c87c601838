"""``fusion-review export RUN --format kitti|openlabel --out DIR``: a run's labels as files.

Exports the labels of every frame of a ``fusion-review run`` output folder as they stand (a
frame's review where it has one, else its fused objects), all but the rejected ones, with the
image fields KITTI derives from the 3D box:

* ``kitti``: ``DIR/label_2/NNNNNN.txt``, one complete label_2 file a frame (15 fields, no
  score); ``eval`` and ``compare`` read such a folder as results of score 1;
* ``openlabel``: ``DIR/openlabel.json``, ASAM OpenLABEL 1.0 of all frames, checked and validated
  against the sample pack's JSON schema (or ``--schema``);
* ``kitti-tracking`` (a run over a sequence): ``DIR/label_02/SSSS.txt``, the same labels in the
  KITTI tracking label format, each with the track id of its fused object (the run's sequence
  pass); a label no track holds (drawn by hand, or a track too short to keep) gets an id of its
  own after the largest, a DontCare region -1.

Calibration and image sizes come from the run's dataset (its ``run.json``) or ``--dataset``.
Every frame of the run (those with a record, those ``run.json`` lists, those with a review) is
exported, or nothing is: a frame without a record is an error naming it. The export is written
aside and put in place whole (``label_2/`` renamed in, ``openlabel.json`` and
``label_02/SSSS.txt`` written atomically); an earlier export there is refused unless
``--force``, which replaces it entirely.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path

from tqdm import tqdm

from fusion_core.annotation.kitti_labels import write_kitti_labels
from fusion_core.annotation.kitti_tracking import write_tracking_labels
from fusion_core.annotation.openlabel.checks import sample_schema_path
from fusion_core.annotation.openlabel.export import FrameLabels, write_openlabel
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.errors import InputFileError, OutputFileError
from fusion_core.io_utils import atomic_folder
from fusion_core.runs import RunFolder

FORMATS = ("kitti", "openlabel", "kitti-tracking")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export",
        help="write a run's labels as KITTI label_2 or label_02 files or ASAM OpenLABEL 1.0 JSON",
        description="Export the labels of every frame of a `fusion-review run` output folder "
        "(rejected ones left out) as complete KITTI label_2 files or one OpenLABEL 1.0 file.",
    )
    parser.add_argument("run", type=Path, help="output folder of `fusion-review run`")
    parser.add_argument("--format", required=True, choices=FORMATS, help="file format")
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        help="folder for label_2/, label_02/ or openlabel.json",
    )
    parser.add_argument(
        "--dataset", help="KITTI root of the run's frames (default: the dataset in run.json)"
    )
    parser.add_argument(
        "--schema",
        type=Path,
        help="OpenLABEL JSON schema to validate against (default: the sample pack's)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier export in --out entirely (default: refuse to write over it)",
    )
    parser.set_defaults(func=export)


def export(args: argparse.Namespace) -> int:
    run = RunFolder(args.run)
    dataset = run.manifest().open_dataset(args.dataset)
    dataset_root = dataset.root
    frame_ids = _frame_ids(run)
    sequence = run.sequence()
    if args.format == "kitti-tracking" and sequence is None:
        raise InputFileError(run.manifest_path, "no sequence: kitti-tracking needs a sequence run")
    target = (
        args.out
        / {
            "kitti": "label_2",
            "openlabel": "openlabel.json",
            "kitti-tracking": f"label_02/{sequence}.txt",
        }[args.format]
    )
    _check_destination(target, args.force)
    counts = {"exported": 0, "rejected": 0}

    def frames() -> Iterator[FrameLabels]:
        for frame_id in tqdm(frame_ids, unit="frame", desc="export"):
            frame = dataset.frame(frame_id)
            labels = labels_as_they_stand(args.run, frame_id, dataset_root)
            counts["exported"] += sum(label.exported for label in labels)
            counts["rejected"] += sum(not label.exported for label in labels)
            yield FrameLabels(frame, labels, run.read(frame).camera)

    if args.format == "kitti":
        with atomic_folder(target) as staged:
            for item in frames():
                write_kitti_labels(
                    staged / f"{item.frame.frame_id}.txt", item.labels, item.frame, item.camera
                )
    elif args.format == "kitti-tracking":
        write_tracking_labels(target, frames())
    else:
        schema = args.schema or sample_schema_path()
        if schema is None:
            print(
                "fusion-review: warning: no OpenLABEL schema found (give --schema); the file "
                "is checked but not validated against the schema",
                file=sys.stderr,
            )
        write_openlabel(target, frames(), schema)
    print(
        f"exported {counts['exported']} labels of {len(frame_ids)} frames to {target} "
        f"({counts['rejected']} rejected left out)"
    )
    return 0


def _frame_ids(run: RunFolder) -> list[str]:
    """Every frame of the run: those with a record, those its manifest lists, those with a
    review; :class:`InputFileError` naming each of them that has no record."""
    recorded = run.frame_ids()
    reviewed = run.reviewed_frame_ids()
    failed = {failure.frame_id for failure in run.failed_frames()}
    listed = list(run.manifest().frame_ids)
    missing = sorted(set(listed + reviewed) - set(recorded))
    if not missing:
        return recorded
    reasons = [
        f"{frame_id} ({'reviewed' if frame_id in reviewed else 'listed in run.json'}"
        f"{', failed in the run' if frame_id in failed else ''})"
        for frame_id in missing
    ]
    raise InputFileError(
        run.record_path(missing[0]),
        f"missing: {'frames' if len(missing) > 1 else 'frame'} {', '.join(reasons)} of the run "
        f"{'have' if len(missing) > 1 else 'has'} no record and cannot be exported "
        "(`fusion-review run` redoes a frame); nothing was exported",
    )


def _check_destination(target: Path, force: bool) -> None:
    """Refuse to write over an earlier export at ``target`` (a non-empty ``label_2/``, an
    ``openlabel.json``) unless ``force``."""
    earlier = any(target.iterdir()) if target.is_dir() else target.exists()
    if earlier and not force:
        raise OutputFileError(
            target,
            "holds an earlier export; give --force to replace it entirely, or another --out",
        )
