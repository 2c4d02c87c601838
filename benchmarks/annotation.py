"""Median time of one review correction applied and autosaved, and of a 500-operation replay.

Run: ``.venv/bin/python benchmarks/annotation.py [--runs N]``. Untimed setup: frame 000008 is
fused (YOLOv8n-seg-640 + clusters, ``clusters.toml``) into a temporary run folder, and its
review is brought to 30 labels with hand-drawn boxes. Then:

* *apply + autosave*: ``session.apply`` of one ``set_box`` move (validated, journalled, the
  review file rewritten atomically with fsync), on a label chosen in turn; target ≤ 20 ms;
* *replay*: ``replay`` of a 500-operation journal of that frame, from the fusion record's
  labels, the frame already loaded: the 24 hand-drawn boxes, then gestures drawn at random in
  the proportions of :data:`MIX` (moves, rotations and resizes the most, some fits to points,
  undos and redos; a refused one, e.g. accepting an accepted label, is drawn again); target
  ≤ 200 ms.

Prints each median (wall, and this process's CPU time), one figure a line.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
from timing import median_ms

from fusion_core.annotation import operations as ops
from fusion_core.annotation.journal import JournalEntry, replay
from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main as cli
from fusion_core.config import RESOURCES
from fusion_core.errors import OperationError
from fusion_core.samples import sample_root

FRAME_ID = "000008"
LABELS = 30


def fused_run(out: Path) -> Path:
    root = sample_root()
    arguments = ["run", str(root / "kitti"), "--frames", FRAME_ID, "--lidar", "clusters"]
    arguments += ["--camera", f"yolo:{root / 'models' / 'yolov8n-seg-640.onnx'}"]
    arguments += ["--config", str(RESOURCES / "configs" / "clusters.toml"), "--out", str(out)]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert cli(arguments) == 0
    return out


def with_labels(session: ReviewSession, count: int) -> None:
    """Hand-drawn cars in a grid in front of the camera until the review has ``count`` labels."""
    k = 0
    while len(session.labels) < count:
        x, z = -12.0 + 4.0 * (k % 7), 10.0 + 6.0 * (k // 7)
        session.apply(ops.AddBox("Car", (x, 1.7, z), (1.5, 1.6, 3.9), -np.pi / 2))
        k += 1


#: the gestures of the replayed journal and their weights
MIX = {
    "move": 30, "rotate": 15, "resize": 10, "accept": 10, "reject": 10, "set_class": 5,
    "flip": 5, "fit": 1, "undo": 5, "redo": 4, "drag": 5,
}  # fmt: skip


def move(session: ReviewSession, k: int) -> ops.Operation:
    label = session.labels[k % len(session.labels)]
    x, y, z = label.box.location[0]
    return ops.SetBox(label.label_id, location=(x + 0.01, y, z))


def gesture(session: ReviewSession, kind: str, k: int) -> None:
    """One gesture of ``kind`` on label ``k`` (modulo their number)."""
    label = session.labels[k % len(session.labels)]
    h, w, length = label.box.dimensions[0]
    if kind == "undo":
        return session.undo()
    if kind == "redo":
        return session.redo()
    if kind == "drag":
        with session.group("drag"):
            session.apply(move(session, k))
            session.apply(move(session, k))
        return None
    session.apply(
        {
            "move": lambda: move(session, k),
            "rotate": lambda: ops.SetBox(label.label_id, rotation_y=(k % 60) / 10 - 3.0),
            "resize": lambda: ops.SetBox(label.label_id, dimensions=(h, w, length + 0.01)),
            "accept": lambda: ops.Accept(label.label_id),
            "reject": lambda: ops.Reject(label.label_id),
            "set_class": lambda: ops.SetClass(
                label.label_id, "Cyclist" if label.class_name == "Car" else "Car"
            ),
            "flip": lambda: ops.FlipHeading(label.label_id),
            "fit": lambda: ops.FitToPoints(label.label_id),
        }[kind]()
    )


def operation_count(session: ReviewSession) -> int:
    return sum(entry.op not in ("begin_group", "end_group") for entry in session.journal)


def journal_of(session: ReviewSession, count: int) -> list[JournalEntry]:
    """The session's journal after random gestures of :data:`MIX` until it holds ``count``
    operations (undo and redo count)."""
    rng = np.random.default_rng(0)
    kinds, weights = list(MIX), np.array(list(MIX.values()), np.float64)
    while operation_count(session) < count:
        kind = str(rng.choice(kinds, p=weights / weights.sum()))
        if kind == "drag" and operation_count(session) > count - 2:
            continue
        with contextlib.suppress(OperationError):
            gesture(session, kind, int(rng.integers(1000)))
    return list(session.journal)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="timed runs (default 50, min 20)")
    runs = max(parser.parse_args().runs, 20)
    with tempfile.TemporaryDirectory() as tmp:
        run = fused_run(Path(tmp) / "run")
        with ReviewSession.open(run, FRAME_ID, annotator="benchmark") as session:
            with_labels(session, LABELS)
            wall, cpu = median_ms(lambda k: session.apply(move(session, k)), range(runs))
            labels = len(session.labels)
        print(f"labels: {labels}, runs: {runs}")
        print(
            f"median apply + autosave of one operation: {wall:.1f} ms wall, {cpu:.1f} ms CPU "
            "(target <= 20 ms)"
        )
        review_path(run, FRAME_ID).unlink()
        with ReviewSession.open(run, FRAME_ID, annotator="benchmark") as session:
            with_labels(session, LABELS)
            journal = journal_of(session, 500)
            inputs = session.inputs
        wall, cpu = median_ms(lambda _: replay(journal, inputs), range(max(runs // 5, 7)))
        kinds = Counter(e.op for e in journal if e.op not in ("begin_group", "end_group"))
        mix = ", ".join(f"{kind} {n}" for kind, n in kinds.most_common())
        print(f"journal: {sum(kinds.values())} operations ({mix})")
        print(
            f"median replay of the journal: {wall:.1f} ms wall, {cpu:.1f} ms CPU (target <= 200 ms)"
        )


if __name__ == "__main__":
    main()
