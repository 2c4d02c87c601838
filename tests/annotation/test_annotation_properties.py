"""Properties of random correction sequences on real frame 000008 (hypothesis): undoing every
step gives back the original review, redoing every step the review before the undo, and the
journal replays into both, byte for byte."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from fusion_core.annotation import operations as ops
from fusion_core.annotation.history import History
from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.journal import JournalEntry, play, replay
from fusion_core.annotation.review import FrameReview
from fusion_core.annotation.review_file import review_document
from fusion_core.errors import OperationError


@pytest.fixture(scope="module")
def frame8(review_run):
    """The frame's inputs (fusion's per-frame state computed once) and fingerprint."""
    inputs, made_from = load_inputs(review_run, "000008")
    assert inputs.fusion.lifted  # computed here, not in the first example
    return inputs, made_from


def _operation(kind: str, pick: int, amount: float, review: FrameReview, inputs):
    """An operation of ``kind`` on the label (or input) ``pick`` chooses, ``amount`` in
    [-1, 1] scaling a change."""
    labels = review.labels
    label = labels[pick % len(labels)] if labels else None
    if kind == "add_box" or label is None:
        return ops.AddBox("Car", (4 * amount, 1.6, 20 + 10 * amount), (1.5, 1.6, 3.9), amount)
    x, y, z = label.box.location[0]
    lifted, lidar = sorted(inputs.fusion.lifted), inputs.fusion.lidar_rows
    return {
        "accept": lambda: ops.Accept(label.label_id),
        "reject": lambda: ops.Reject(label.label_id),
        "reject_where": lambda: ops.RejectWhere(ops.LabelFilter(max_score=0.5 + amount / 2)),
        "accept_where": lambda: ops.AcceptWhere(ops.LabelFilter(classes=(label.class_name,))),
        "set_class": lambda: ops.SetClass(label.label_id, ("Car", "Pedestrian")[pick % 2]),
        "move": lambda: ops.SetBox(label.label_id, location=(x + amount, y, z - amount)),
        "rotate": lambda: ops.SetBox(label.label_id, rotation_y=3 * amount),
        "resize": lambda: ops.SetBox(label.label_id, dimensions=(1.5, 1.6 + amount / 2, 4.0)),
        "flip": lambda: ops.FlipHeading(label.label_id),
        "fit": lambda: ops.FitToPoints(label.label_id),
        "unmatch": lambda: ops.Unmatch(label.label_id),
        "match": lambda: ops.Match(lifted[pick % len(lifted)], int(lidar[pick % len(lidar)])),
        "add_from_camera": lambda: ops.AddFromCamera(lifted[pick % len(lifted)]),
        "delete": lambda: ops.Delete(label.label_id),
        "finish": lambda: ops.Finish(),
    }[kind]()


KINDS = [
    "accept", "reject", "reject_where", "accept_where", "set_class", "move", "rotate", "resize",
    "flip", "fit", "unmatch", "match", "add_from_camera", "add_box", "delete", "finish",
    "undo", "redo", "group",
]  # fmt: skip

steps = st.lists(
    st.tuples(
        st.sampled_from(KINDS),
        st.integers(0, 1000),
        st.floats(-1, 1).map(lambda v: v if abs(v) > 1e-3 else 0.5),  # a change, not none
    ),
    min_size=1,
    max_size=10,
)


@settings(
    max_examples=25,
    deadline=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink],
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(steps=steps)
def test_undo_all_restores_the_start_and_redo_all_the_end(frame8, steps):
    inputs, made_from = frame8
    history = History(FrameReview.start(inputs.result))
    journal: list[JournalEntry] = []

    def perform(op: str, args: dict) -> None:
        entry = JournalEntry.now(op, args, "hypothesis")
        try:
            play(history, entry, inputs)
        except OperationError:
            return  # refused: nothing changed, nothing journalled
        journal.append(entry)

    def text() -> str:
        return review_document(made_from, history.review, [])

    start = text()
    for kind, pick, amount in steps:
        if kind in ("undo", "redo"):
            perform(kind, {})
        elif kind == "group":  # a gesture of two moves
            perform("begin_group", {"text": "drag"})
            for dz in (amount, 2 * amount):
                label = history.review.labels[pick % len(history.review.labels)]
                x, y, z = label.box.location[0]
                perform(
                    "set_box", ops.SetBox(label.label_id, location=(x, y, z + dz)).to_dict()["args"]
                )
            perform("end_group", {})
        else:
            operation = _operation(kind, pick, amount, history.review, inputs)
            perform(operation.name, operation.to_dict()["args"])
    end, undo_text, redo_text = text(), history.undo_text, history.redo_text
    assert review_document(made_from, replay(journal, inputs).review, []) == end
    undone = 0
    while history.can_undo:
        perform("undo", {})
        undone += 1
    assert text() == start
    for _ in range(undone):
        perform("redo", {})
    assert text() == end
    assert (history.undo_text, history.redo_text) == (undo_text, redo_text)
    replayed = replay(journal, inputs)
    assert review_document(made_from, replayed.review, []) == end
    assert (replayed.undo_text, replayed.redo_text) == (undo_text, redo_text)
