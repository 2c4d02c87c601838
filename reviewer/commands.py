"""Every command of the window as one value: its id, menu label, keys, menu, help, when it is
enabled (a test of the :class:`~reviewer.model.ReviewerModel`), and what it does — the session
operation it makes, or the model change it asks for. Menus, toolbars, the shortcut sheet (Help →
Keyboard shortcuts) and the user guide's shortcut table are all made from :data:`COMMANDS`;
commands with neither (navigation, the ones that ask in a dialog) are the window's. Qt-free.

The keyboard-only path through a frame: ``J`` next object, ``A`` accept, ``X`` reject (each then
selects the next object), ``1`` … ``9`` a class, ``U`` unmatch, ``F`` fit to points, ``H`` flip
heading, ``Page Down`` next frame.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from fusion_core.annotation.label_filter import LabelFilter
from fusion_core.annotation.operations import (
    Accept,
    AcceptWhere,
    Delete,
    Finish,
    FitToPoints,
    FlipHeading,
    Operation,
    Reject,
    RejectWhere,
    SetClass,
    Unmatch,
)
from fusion_core.errors import OperationError
from fusion_core.render.style import POINT_COLOUR_MODES
from reviewer.model import ReviewerModel

MENUS = ("File", "Edit", "Track", "Go", "View", "Help")


def always(_model: ReviewerModel) -> bool:
    return True


def writable(model: ReviewerModel) -> bool:
    """A review is open and this window holds it."""
    return model.writable


def on_a_label(model: ReviewerModel) -> bool:
    """Writable, with a label selected."""
    return model.writable and model.selected_label is not None


def on_a_track(model: ReviewerModel) -> bool:
    """Writable, with a track selected (a sequence run's)."""
    return model.writable and model.track is not None


def on_a_label_in_a_sequence(model: ReviewerModel) -> bool:
    """Writable, with a label selected, in a frame of a sequence (it has its ego pose: tracks
    can span frames)."""
    return on_a_label(model) and model.frame.world_from_rect is not None


def on_an_untracked_label(model: ReviewerModel) -> bool:
    """Writable, with a label selected that no track holds, in a sequence."""
    return on_a_label_in_a_sequence(model) and model.track is None


def can_join_previous(model: ReviewerModel) -> bool:
    """Writable, with a label selected in a sequence and a track selected before, not the
    label's own."""
    previous = model.previous_track
    return on_a_label_in_a_sequence(model) and previous is not None and previous != model.track


def track_command(
    command_id: str, label: str, keys: tuple[str, ...], help: str, separated: bool = False
) -> Command:
    """A track operation of the Track menu: over every frame of the selected track, one batch,
    one undo step (the window's track actions run it)."""
    return Command(command_id, label, keys, "Track", help, enabled=on_a_track, separated=separated)


def _selected(model: ReviewerModel) -> int:
    if model.selected_label is None:
        raise OperationError("select a label first")
    return model.selected


def on_selected(kind: type[Operation]) -> Callable[[ReviewerModel], Operation]:
    """The operation ``kind`` on the selected label (refused when none is)."""
    return lambda model: kind(_selected(model))


def on_targets(
    one: type[Operation], many: type[AcceptWhere] | type[RejectWhere]
) -> Callable[[ReviewerModel], Operation]:
    """``one`` on the selected label, or ``many`` on the labels chosen together (one step)."""

    def operation(model: ReviewerModel) -> Operation:
        if len(model.targets) > 1:
            return many(LabelFilter(label_ids=model.targets))
        return one(_selected(model))

    return operation


@dataclass(frozen=True, slots=True)
class Command:
    """A window command: ``id``, menu ``label``, ``keys`` (Qt key sequence strings, the first
    shown in menus), ``menu``, ``help``, ``toolbar``: also a toolbar button; ``enabled``: when
    it may run; ``operation``: the session operation it applies, made from the model (a tuple
    of them: one undo step); ``effect``: the model change it makes instead; ``checked``: a view
    layer it shows or hides (a checkable item); ``text``: its menu label as the model stands
    (None: ``label``); ``advance``: once applied, the next object of the review queue is
    selected; ``separated``: a separator above it in its menu (a group of its own begins)."""

    id: str
    label: str
    keys: tuple[str, ...]
    menu: str
    help: str
    toolbar: bool = False
    enabled: Callable[[ReviewerModel], bool] = always
    operation: Callable[[ReviewerModel], Operation | tuple[Operation, ...]] | None = None
    effect: Callable[[ReviewerModel], None] | None = None
    checked: str | None = None
    text: Callable[[ReviewerModel], str] | None = None
    advance: bool = False
    separated: bool = False


def layer_command(command_id: str, label: str, key: str, layer: str, what: str) -> Command:
    """A View menu item that shows or hides one :class:`~fusion_core.render.Layers` switch."""
    return Command(
        command_id,
        label,
        (key,),
        "View",
        f"show or hide {what}",
        effect=lambda model: model.toggle_layer(layer),
        checked=layer,
    )


#: how many classes have a key of their own (1 … 9): those of :attr:`ReviewerModel.classes`
CLASS_KEYS = 9


def class_command(k: int) -> Command:
    """Key ``k`` (1-based): the selected label becomes the k-th class of the model's list."""

    def text(model: ReviewerModel) -> str:
        return f"Class {k}: {model.classes[k - 1]}" if len(model.classes) >= k else f"Class {k}"

    return Command(
        f"class_{k}",
        f"Class {k}",
        (str(k),),
        "Edit",
        f"the selected label becomes class {k} of the class list (the run's classes first, "
        "then KITTI's)",
        enabled=lambda model: on_a_label(model) and len(model.classes) >= k,
        operation=lambda model: set_classes(model, model.classes[k - 1]),
        text=text,
    )


def set_classes(model: ReviewerModel, class_name: str) -> Operation | tuple[Operation, ...]:
    """The selected label becomes ``class_name``; for labels selected together, each that is
    not that class yet (one undo step)."""
    if len(model.targets) == 1:
        return SetClass(_selected(model), class_name)
    labels = [model.frame.label(i) for i in model.targets]
    return tuple(
        SetClass(lab.label_id, class_name) for lab in labels if lab.class_name != class_name
    )


#: the end of a track operation's part's description: its op id (``TrackEdit.describe``)
TRACK_OPERATION_ID = re.compile(r" \[([^\[\]]+)\]$")


def _step_text(name: str, what: Callable[[ReviewerModel], str | None]):
    """The menu label of undo or redo: what it would do (a track operation's id left out)."""
    return lambda model: (
        name + (f" {TRACK_OPERATION_ID.sub('', what(model))}" if what(model) else "")
    )


COMMANDS: tuple[Command, ...] = (
    Command("previous_frame", "Previous frame", ("PgUp",), "Go", "open the frame before", True),
    Command("next_frame", "Next frame", ("PgDown",), "Go", "open the frame after", True),
    Command(
        "previous_unreviewed",
        "Previous unreviewed frame",
        ("Shift+PgUp",),
        "Go",
        "the nearest frame before with labels left unreviewed",
    ),
    Command(
        "next_unreviewed",
        "Next unreviewed frame",
        ("Shift+PgDown",),
        "Go",
        "the nearest frame after with labels left unreviewed",
        True,
    ),
    Command("jump_to_frame", "Go to frame…", ("Ctrl+G",), "Go", "open a frame by its id"),
    Command(
        "play",
        "Play / Pause",
        ("Space",),
        "Go",
        "step through the frames at the drive's 10 Hz, or as fast as they are ready; again, or "
        "another frame asked for: pause",
    ),
    Command(
        "next_object",
        "Next object",
        ("J",),
        "Go",
        "select the next object of the review queue: the closest decision first",
    ),
    Command("previous_object", "Previous object", ("K",), "Go", "select the object before"),
    Command("next_finding", "Next finding", (".",), "Go", "show the next finding of the frame"),
    Command("previous_finding", "Previous finding", (",",), "Go", "show the finding before"),
    Command(
        "accept",
        "Accept",
        ("A",),
        "Edit",
        "the selected label (or the labels selected together) is right as it is",
        True,
        on_a_label,
        on_targets(Accept, AcceptWhere),
        advance=True,
    ),
    Command(
        "reject",
        "Reject",
        ("X",),
        "Edit",
        "the selected label (or the labels selected together) is a false positive",
        True,
        on_a_label,
        on_targets(Reject, RejectWhere),
        advance=True,
    ),
    Command(
        "unmatch",
        "Unmatch",
        ("U",),
        "Edit",
        "split a false camera–LiDAR match into its camera object and its LiDAR box, each "
        "decided again by fusion's rescue and override rules",
        True,
        on_a_label,
        on_selected(Unmatch),
    ),
    Command(
        "match",
        "Match…",
        ("M",),
        "Edit",
        "pair a camera object with a LiDAR box as fusion pairs them",
        True,
        writable,
    ),
    Command(
        "fit",
        "Fit to points",
        ("F",),
        "Edit",
        "refit the box to the points in and around it",
        True,
        on_a_label,
        on_selected(FitToPoints),
    ),
    Command(
        "flip",
        "Flip heading",
        ("H",),
        "Edit",
        "turn the box by 180°",
        True,
        on_a_label,
        on_selected(FlipHeading),
    ),
    Command(
        "change_class",
        "Change class…",
        ("C",),
        "Edit",
        "give the label another class (KITTI's, the run's first)",
        True,
        on_a_label,
    ),
    Command(
        "add_from_camera",
        "Add from camera object…",
        ("Shift+C",),
        "Edit",
        "the box fusion's override makes of a camera detection (the one chosen under Dropped)",
        True,
        writable,
    ),
    Command(
        "add_from_seed",
        "Add grown from a point",
        ("Shift+G",),
        "Edit",
        "then click a point of the object in the bird's-eye view: a box fitted to the cluster "
        "grown from it",
        True,
        writable,
    ),
    Command(
        "add_box",
        "Add box by hand…",
        ("Shift+B",),
        "Edit",
        "a box of the class's usual size at the centre of the bird's-eye view, to drag in place",
        True,
        writable,
    ),
    Command(
        "delete",
        "Delete",
        ("Shift+Del",),
        "Edit",
        "remove the label (reject keeps it)",
        enabled=on_a_label,
        operation=on_selected(Delete),
    ),
    Command(
        "accept_shown",
        "Accept all shown",
        ("Ctrl+Shift+A",),
        "Edit",
        "accept every unreviewed label the table's filter shows",
        enabled=writable,
    ),
    Command(
        "reject_shown",
        "Reject all shown",
        ("Ctrl+Shift+X",),
        "Edit",
        "reject every label the table's filter shows",
        enabled=writable,
    ),
    Command(
        "finish",
        "Mark frame reviewed",
        ("Ctrl+Return",),
        "Edit",
        "every label decided: the frame is done",
        True,
        writable,
        lambda _model: Finish(),
    ),
    Command(
        "undo",
        "Undo",
        ("Ctrl+Z",),
        "Edit",
        "undo the last correction",
        True,
        lambda model: model.undo_text() is not None,
        effect=ReviewerModel.undo,
        text=_step_text("Undo", ReviewerModel.undo_text),
    ),
    Command(
        "redo",
        "Redo",
        ("Ctrl+Shift+Z", "Ctrl+Y"),
        "Edit",
        "redo what was undone",
        True,
        lambda model: model.redo_text() is not None,
        effect=ReviewerModel.redo,
        text=_step_text("Redo", ReviewerModel.redo_text),
    ),
    Command(
        "save",
        "Save",
        ("Ctrl+S",),
        "File",
        "write the review now (it autosaves anyway)",
        enabled=writable,
        effect=ReviewerModel.save,
    ),
    Command(
        "take_over",
        "Take over the frame",
        ("Ctrl+Shift+T",),
        "File",
        "edit a frame another session holds (that session becomes read-only)",
        enabled=lambda model: model.holder is not None,  # not a folder it cannot write
        effect=ReviewerModel.take_over,
    ),
    Command(
        "set_aside",
        "Set the review file aside",
        ("Ctrl+Shift+R",),
        "File",
        "rename an unusable (corrupt or stale) review file and start the frame's review afresh",
        enabled=lambda model: model.review_file is not None,
    ),
    Command(
        "adapt",
        "Adapt the frames not yet reviewed…",
        ("Ctrl+Shift+L",),
        "File",
        "decide the frames without a review again under the setting the reviewed frames teach "
        "(the leave-one-out expectation is shown first, and asked); reviews are kept",
    ),
    Command("quit", "Quit", ("Ctrl+Q",), "File", "close the window; the review is saved"),
    Command(
        "zoom_to_selected",
        "Zoom to selected",
        ("Z",),
        "View",
        "the camera, bird's-eye and 3D views close about the selected box",
        enabled=lambda model: model.selected_label is not None,
    ),
    Command(
        "whole_frame",
        "Whole frame",
        ("Shift+Z",),
        "View",
        "the camera, bird's-eye and 3D views on the whole frame again",
    ),
    Command("reset_view", "Reset 3D view", ("R",), "View", "the 3D view's starting camera"),
    Command(
        "open3d_viewer",
        "Open in Open3D viewer",
        ("Ctrl+O",),
        "View",
        "the frame in Open3D's own window (needs a display)",
    ),
    layer_command("toggle_masks", "Masks", "Shift+M", "masks", "the camera's instance masks"),
    layer_command("toggle_points", "LiDAR dots", "D", "points", "the LiDAR points in every view"),
    layer_command("toggle_tags", "Tags", "T", "tags", "the camera view's class, rule, score tags"),
    layer_command("toggle_ground_truth", "Ground truth", "G", "ground_truth", "the labels"),
    layer_command("toggle_proposals", "LiDAR proposals", "L", "lidar", "the LiDAR boxes"),
    layer_command(
        "toggle_candidates",
        "Dropped candidates",
        "Shift+D",
        "candidates",
        "the dropped candidate chosen in the decision panel, highlighted",
    ),
    Command(
        "point_colours",
        "Point colours",
        ("P",),
        "View",
        "colour the points by the next of " + ", ".join(POINT_COLOUR_MODES),
        effect=ReviewerModel.cycle_point_colours,
        text=lambda model: f"Point colours: {model.layers.point_colours}",
    ),
    Command(
        "follow_ego",
        "3D camera follows the ego vehicle",
        ("Shift+F",),
        "View",
        "as frames change, the 3D camera keeps its place relative to the ego vehicle, or (the "
        "other) stays where it was in the world, so that the scene stands still (a sequence's "
        "ego poses)",
        effect=ReviewerModel.toggle_follow_ego,
        text=lambda model: (
            "3D camera: "
            + ("follows the ego vehicle" if model.follow_ego else "fixed in the world")
        ),
    ),
    Command(
        "toggle_3d",
        "3D view",
        ("F3",),
        "View",
        "show the 3D view, or turn it off: nothing is then built or rendered in 3D and its "
        "rendering processes are not started, which lightens the window on a slow machine or "
        "a remote display",
        effect=ReviewerModel.toggle_scene_3d,
        text=lambda model: "3D view: " + ("shown" if model.scene_3d else "off"),
    ),
    *(class_command(k) for k in range(1, CLASS_KEYS + 1)),
    track_command(
        "track_set_class",
        "Set the track's class…",
        ("Ctrl+Alt+C",),
        "every frame's label of the selected track gets the class chosen",
    ),
    track_command(
        "track_set_size",
        "Set the track's size…",
        ("Ctrl+Alt+B",),
        "every frame's box of the selected track gets the length, width and height typed "
        "(starting from this frame's box), its bottom centre and heading kept",
    ),
    track_command(
        "track_fit_size",
        "Fit the track's size to its points",
        ("Ctrl+Alt+F",),
        "one size for every box of the selected track, from the object's points of all its "
        "frames gathered in its own frame",
    ),
    Command(
        "track_new",
        "Start a new track from this box",
        ("Ctrl+Alt+N",),
        "Track",
        "the selected label, one no track holds (e.g. a box drawn), gets a track of its own",
        enabled=on_an_untracked_label,
        separated=True,
    ),
    Command(
        "track_join_previous",
        "Join the previous selection's track",
        ("Ctrl+Alt+J",),
        "Track",
        "the selected label (e.g. a box just drawn) joins the track selected before it",
        enabled=can_join_previous,
        text=lambda model: (
            f"Join track {model.previous_track} (the previous selection's)"
            if model.previous_track is not None
            else "Join the previous selection's track"
        ),
    ),
    Command(
        "track_join",
        "Join a track nearby…",
        ("Ctrl+Alt+Shift+J",),
        "Track",
        "the selected label joins the track chosen among those of the frames around, nearest "
        "first (where each would be in this frame, ego motion removed)",
        enabled=on_a_label_in_a_sequence,
    ),
    track_command(
        "track_extend",
        "Extend the track to this frame",
        ("Ctrl+Alt+E",),
        "the selected track's boxes from its last box before this frame (or its first after) to "
        "this frame: carried at its velocity beyond its ends, interpolated inside it",
        separated=True,
    ),
    track_command(
        "track_fill_gaps",
        "Fill the track's gaps",
        ("Ctrl+Alt+G",),
        "a box in every frame of the selected track's span that misses one, interpolated from "
        "its boxes either side (world frame); the window shows the nearest frame filled",
    ),
    track_command(
        "track_interpolate",
        "Interpolate the gap",
        ("Ctrl+Alt+I",),
        "fill the selected track's gap this frame lies in from the boxes at its ends (world "
        "frame, constant velocity)",
    ),
    track_command(
        "track_interpolate_keyframes",
        "Interpolate from the last keyframe",
        ("Ctrl+Alt+K",),
        "the selected track's boxes between its last keyframe before this frame (a box accepted, "
        "corrected or added) and this frame's, interpolated in the world frame (constant "
        "velocity, heading the shorter way round); a frame between without a box gets one",
    ),
    track_command(
        "track_copy_next",
        "Copy to next frame",
        ("Ctrl+Alt+Right",),
        "the selected track's box of this frame, moved by its velocity and the ego motion, "
        "into the next frame",
    ),
    track_command(
        "track_copy_previous",
        "Copy to previous frame",
        ("Ctrl+Alt+Left",),
        "the same, into the frame before",
    ),
    track_command(
        "track_propagate",
        "Propagate forward",
        ("Ctrl+Alt+P",),
        "this frame's correction of the selected track (offset, turn, size, class) carried "
        "to the end of the track",
    ),
    track_command(
        "track_split",
        "Split the track here",
        ("Ctrl+Alt+S",),
        "the selected track's labels from this frame on become a new track",
        separated=True,
    ),
    track_command(
        "track_merge",
        "Merge into a track…",
        ("Ctrl+Alt+M",),
        "the selected track's labels join the track chosen among those sharing no frame with "
        "it, nearest first (an identity switch mended); that track keeps its id",
    ),
    track_command(
        "track_delete",
        "Delete the track",
        ("Ctrl+Alt+X",),
        "the selected track is a false positive: its label rejected in every frame",
        separated=True,
    ),
    track_command(
        "track_delete_up_to",
        "Delete the track up to this frame",
        ("Ctrl+Alt+Home",),
        "its labels rejected from its first frame to this one (a wrong head)",
    ),
    track_command(
        "track_delete_on",
        "Delete the track from this frame on",
        ("Ctrl+Alt+End",),
        "its labels rejected from this frame to its last (a wrong tail)",
    ),
    Command("shortcuts", "Keyboard shortcuts", ("F1",), "Help", "this sheet"),
)

#: keys of the bird's-eye editor while it has the focus (not window commands)
BEV_EDITOR_KEYS: tuple[tuple[str, str], ...] = (
    ("drag inside the box", "move it"),
    ("drag a corner", "resize it, the opposite corner held"),
    ("drag the round handle", "rotate it"),
    ("click", "select the box under the cursor (after Add grown from a point: the seed point)"),
    ("wheel / right-drag", "zoom / pan"),
    ("double-click", "back to the frame's objects"),
    ("Arrows (Shift: ×5)", "move the selected box 0.1 m along the view's axes"),
    ("W / S (Shift: ×5)", "move it 0.1 m forward / back along its heading"),
    ("Q / E (Shift: ×5)", "move it 0.1 m to its left / right, across its heading"),
    ("[ and ] (Shift: ×5)", "rotate it 1° about its centre"),
    ("Ctrl+Arrows", "lengthen / shorten (up, down) or widen / narrow (right, left) it 0.1 m"),
    ("Alt+Up / Alt+Down", "raise / lower it 0.1 m (its bottom's elevation)"),
    ("Ctrl+Alt+Up / Ctrl+Alt+Down", "make it 0.1 m taller / shorter on the bottom it stands on"),
)

#: keys and gestures of the side and front views of the selected box
SIDE_VIEW_KEYS: tuple[tuple[str, str], ...] = (
    (
        "drag the top or the bottom edge",
        "move that edge up or down, the other held: the height, the elevation",
    ),
    ("drag an end (side view) or a side (front view)", "lengthen / widen it, the other held"),
    ("drag inside the box", "move it along the view's axis and up"),
    (
        "Left / Right (Shift: ×5)",
        "move it 0.1 m along its heading (side view) or across it (front view)",
    ),
    ("Up / Down (Shift: ×5)", "raise / lower it 0.1 m"),
    ("[ and ] (Shift: ×5)", "rotate it 1°"),
)

#: mouse gestures of the camera view
CAMERA_KEYS: tuple[tuple[str, str], ...] = (
    ("click", "select the object whose mask (else projected box) is under the cursor"),
    ("wheel", "zoom about the cursor"),
    ("right- or middle-drag", "pan"),
    ("double-click", "the whole image again"),
)

#: mouse gestures of the 3D view
SCENE_KEYS: tuple[tuple[str, str], ...] = (
    ("left-drag", "orbit"),
    ("right- or middle-drag", "pan"),
    ("wheel", "zoom"),
    ("click", "select the box whose centre is nearest"),
)


def shortcut_sections() -> list[tuple[str, list[tuple[str, str]]]]:
    """The shortcut sheet's sections: a title and its (keys, what they do) rows — the window's
    commands menu by menu, then the keys of the views that have the focus."""
    classes = (
        f"1 … {CLASS_KEYS}",
        "Class: the selected label becomes that class of the list (the menu item names it; the "
        "run's classes first, then KITTI's)",
    )
    sections = []
    for menu in MENUS:
        rows = [
            (" / ".join(c.keys), f"{c.label.rstrip('…')}: {c.help}")
            for c in COMMANDS
            if c.menu == menu and not c.id.startswith("class_")
        ]
        sections.append((menu, [*rows, classes] if menu == "Edit" else rows))
    return [
        *sections,
        ("Camera view", list(CAMERA_KEYS)),
        ("Bird's-eye editor (when it has the focus)", list(BEV_EDITOR_KEYS)),
        ("Side and front views of the selected box (when one has the focus)", list(SIDE_VIEW_KEYS)),
        ("3D view", list(SCENE_KEYS)),
    ]


def command(command_id: str) -> Command:
    """The command ``command_id``."""
    return next(c for c in COMMANDS if c.id == command_id)
