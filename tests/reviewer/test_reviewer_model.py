"""The reviewer's model and its commands, with no Qt and no sample data: a stand-in review
session and frame, so that only the model's own rules are under test."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest

from fusion_core.annotation.label_filter import LabelFilter
from fusion_core.annotation.operations import Accept, Finish, Reject, RejectWhere, SetClass
from fusion_core.annotation.session import ReviewEvent, Signal
from fusion_core.errors import FrameLockedError, OperationError
from fusion_core.render.style import POINT_COLOUR_MODES
from reviewer.commands import COMMANDS, command
from reviewer.model import CANDIDATE, LAYERS, REVIEW, SELECTION, ReviewerModel

PROJECT_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class _Holder:
    def describe(self) -> str:
        return "ann on host (pid 7)"


@dataclass
class _Session:
    """What the model asks of a ReviewSession: it records what it was asked to do."""

    labels: tuple = ()
    holder: _Holder | None = None
    can_undo: bool = False
    undo_text: str = ""
    can_redo: bool = False
    redo_text: str = ""
    done: list = field(default_factory=list)
    changed: Signal = field(default_factory=Signal)

    @property
    def why_read_only(self) -> str | None:
        return None if self.holder is None else f"held by {self.holder.describe()}"

    @property
    def read_only(self) -> bool:
        return self.why_read_only is not None

    refuses: object = None  # an operation it refuses

    def apply(self, operation) -> None:
        if operation == self.refuses:
            raise OperationError(f"refused {operation}")
        self.done.append(operation)

    def begin_group(self, text: str) -> None:
        self.done.append(f"begin {text}")

    def end_group(self) -> None:
        self.done.append("end")

    def undo(self) -> None:
        self.done.append("undo")

    def close(self) -> None:
        self.done.append("close")


@dataclass
class _Frame:
    label_ids: tuple[int, ...]
    world_from_rect: object = None  # its ego pose: a frame of a sequence

    def label(self, object_id):
        return object_id if object_id in self.label_ids else None


def _model(session: _Session | None = None, labels=(3, 5)) -> tuple[ReviewerModel, list]:
    model = ReviewerModel()
    heard = []
    model.changed.connect(heard.append)
    model.show_frame(_Frame(labels))
    if session is not None:
        model.open_review(session)
    heard.clear()
    return model, heard


def test_the_model_and_its_commands_load_without_qt():
    code = "import sys, reviewer.commands, reviewer.model; print('PySide6' in sys.modules)"
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr


def test_selecting_tells_once_and_a_chosen_object_replaces_the_candidate():
    model, heard = _model()
    model.choose_candidate("lidar", 4)
    model.select(3)
    model.select(3)
    assert [e.kind for e in heard] == [CANDIDATE, SELECTION]
    assert model.selected == 3 and model.candidate is None
    model.toggle_layer("lidar")
    assert not model.layers.lidar and heard[-1].kind == LAYERS


def test_the_session_s_events_are_the_model_s_until_it_is_closed():
    session = _Session()
    model, heard = _model(session)
    event = ReviewEvent("applied", "reject label 3", frozenset({3}))
    session.changed.emit(event)
    assert heard[-1].kind == REVIEW and heard[-1].review is event
    model.close_review()
    assert session.done == ["close"] and model.review is None
    session.changed.emit(event)
    assert heard[-1].review is None  # the close, not the late event


def test_corrections_go_to_the_session_and_a_read_only_one_refuses_them():
    session = _Session()
    model, _ = _model(session)
    model.select(5)
    reject = command("reject")
    assert reject.enabled(model)
    model.apply(reject.operation(model))
    assert session.done == [Reject(5)]
    session.holder = _Holder()
    assert not command("reject").enabled(model) and command("take_over").enabled(model)
    with pytest.raises(FrameLockedError, match="ann on host"):
        model.apply(Accept(5))
    assert session.done == [Reject(5)]
    without = ReviewerModel()
    with pytest.raises(OperationError, match="no review open"):
        without.apply(Accept(5))


def test_a_command_on_the_selection_needs_a_selected_label():
    model, _ = _model(_Session())
    assert not command("accept").enabled(model)
    with pytest.raises(OperationError, match="select a label first"):
        command("accept").operation(model)
    model.select(9)  # not a label of the frame (a dropped candidate's id, say)
    assert not command("accept").enabled(model)
    model.select(3)
    assert command("accept").enabled(model) and command("accept").operation(model) == Accept(3)
    assert command("finish").operation(model) == Finish()


def test_undo_is_enabled_by_the_session_and_says_what_it_undoes():
    session = _Session()
    model, _ = _model(session)
    assert not command("undo").enabled(model) and model.undo_text() is None
    session.can_undo, session.undo_text = True, "reject label 3"
    assert command("undo").enabled(model) and model.undo_text() == "reject label 3"
    command("undo").effect(model)
    assert session.done == ["undo"]
    session.undo_text = "set the class of track 3 to Van [0-1ceec1a4]"  # a track operation's part
    assert command("undo").text(model) == "Undo set the class of track 3 to Van"  # no op id


def test_every_command_has_its_own_id_and_keys():
    ids = [c.id for c in COMMANDS]
    keys = [k for c in COMMANDS for k in c.keys]
    assert len(set(ids)) == len(ids) and len(set(keys)) == len(keys)
    assert all(not (c.operation and c.effect) for c in COMMANDS)


def test_labels_selected_together_are_rejected_in_one_operation_until_another_is_selected():
    session = _Session()
    model, heard = _model(session, labels=(3, 5, 8))
    model.select(5)
    model.choose(frozenset({5, 3}))
    assert heard[-1].kind == SELECTION and model.targets == (3, 5)
    assert command("reject").operation(model) == RejectWhere(LabelFilter(label_ids=(3, 5)))
    model.select(3)  # one of them becomes the current one: still together
    assert model.targets == (3, 5)
    model.select(8)
    assert model.targets == (8,) and command("reject").operation(model) == Reject(8)
    model.choose(frozenset({8}))  # one row: no choice together
    assert model.chosen == frozenset()


def test_operations_applied_together_are_one_step_and_a_refusal_undoes_those_before_it():
    session = _Session(refuses=SetClass(5, "Van"))
    model, _ = _model(session)
    model.apply_all((SetClass(3, "Van"),), "class")
    assert session.done == ["begin class", SetClass(3, "Van"), "end"]
    session.done.clear()
    with pytest.raises(OperationError, match="refused"):
        model.apply_all((SetClass(3, "Van"), SetClass(5, "Van")), "class")
    assert session.done == ["begin class", SetClass(3, "Van"), "end", "undo"]
    with pytest.raises(OperationError, match="nothing to change"):
        model.apply_all((), "class")


def test_each_layer_command_switches_its_layer_alone_and_the_point_colours_cycle():
    model, heard = _model()
    toggles = [c for c in COMMANDS if c.checked is not None]
    assert {c.checked for c in toggles} == {
        "masks",
        "points",
        "tags",
        "ground_truth",
        "lidar",
        "candidates",
    }
    for toggle in toggles:
        before = model.layers
        toggle.effect(model)
        assert not getattr(model.layers, toggle.checked)
        assert replace(model.layers, **{toggle.checked: True}) == before  # that one alone
        assert heard[-1].kind == LAYERS
    cycle = command("point_colours")
    assert cycle.text(model) == "Point colours: depth"  # the default: as before
    seen = []
    for _ in POINT_COLOUR_MODES:
        cycle.effect(model)
        seen.append(model.layers.point_colours)
    assert seen == [*POINT_COLOUR_MODES[1:], "depth"] and heard[-1].kind == LAYERS
    assert cycle.text(model) == "Point colours: depth"
    assert not model.layers.masks  # the layers switched off stay off


def test_a_box_drawn_after_a_track_was_selected_may_join_that_track_and_only_that():
    model, _ = _model(_Session())
    join, new = command("track_join_previous"), command("track_new")
    model.select(3)
    assert not new.enabled(model)  # not a frame of a sequence: no tracks
    model.frame.world_from_rect = "its ego pose"
    assert not join.enabled(model) and new.enabled(model)  # no track selected before
    model.select_track(6)
    model.select_track(None)  # the box drawn next holds no track
    assert model.previous_track == 6 and join.enabled(model) and new.enabled(model)
    assert join.text(model) == "Join track 6 (the previous selection's)"
    model.select_track(2)  # a label of track 2 selected: the one before is still 6
    assert model.previous_track == 6 and join.enabled(model) and not new.enabled(model)
    model.select_track(6)
    assert (
        model.previous_track == 2 and join.text(model) == "Join track 2 (the previous selection's)"
    )
    model.select(None)
    assert not join.enabled(model)  # no label to join it
