"""Every command of the window with its menu, its keys and its help: one table that the menus,
the toolbar and the shortcut sheet (Help → Keyboard shortcuts) are all made from.

The keyboard-only path through a frame: ``J`` next object, ``A`` accept, ``X`` reject, ``U``
unmatch, ``F`` fit to points, ``H`` flip heading, ``Page Down`` next frame.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Command:
    """A window command: ``name`` (the handler's key), menu ``text``, ``keys`` (Qt key sequence
    strings, the first shown in menus), ``menu``, ``toolbar``: also a toolbar button, ``help``."""

    name: str
    text: str
    keys: tuple[str, ...]
    menu: str
    help: str
    toolbar: bool = False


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
    Command("next_object", "Next object", ("J",), "Go", "select the next object of the table"),
    Command("previous_object", "Previous object", ("K",), "Go", "select the object before"),
    Command("next_finding", "Next finding", (".",), "Go", "show the next finding of the frame"),
    Command("previous_finding", "Previous finding", (",",), "Go", "show the finding before"),
    Command("accept", "Accept", ("A",), "Edit", "the selected label is right as it is", True),
    Command(
        "reject", "Reject", ("X", "Del"), "Edit", "the selected label is a false positive", True
    ),
    Command(
        "unmatch",
        "Unmatch",
        ("U",),
        "Edit",
        "split a false camera–LiDAR match into its camera object and its LiDAR box",
        True,
    ),
    Command(
        "fit", "Fit to points", ("F",), "Edit", "refit the box to the points in and around it", True
    ),
    Command("flip", "Flip heading", ("H",), "Edit", "turn the box by 180°", True),
    Command("change_class", "Change class…", ("C",), "Edit", "give the label another class"),
    Command("undo", "Undo", ("Ctrl+Z",), "Edit", "undo the last correction", True),
    Command("redo", "Redo", ("Ctrl+Shift+Z", "Ctrl+Y"), "Edit", "redo what was undone", True),
    Command("save", "Save", ("Ctrl+S",), "File", "write the review now (it autosaves anyway)"),
    Command("quit", "Quit", ("Ctrl+Q",), "File", "close the window; the review is saved"),
    Command("reset_view", "Reset 3D view", ("R",), "View", "the 3D view's starting camera"),
    Command(
        "open3d_viewer",
        "Open in Open3D viewer",
        ("Ctrl+O",),
        "View",
        "the frame in Open3D's own window (needs a display)",
    ),
    Command("toggle_ground_truth", "Ground truth", ("G",), "View", "show or hide the labels"),
    Command("toggle_proposals", "LiDAR proposals", ("L",), "View", "show or hide the LiDAR boxes"),
    Command("shortcuts", "Keyboard shortcuts", ("F1",), "Help", "this sheet"),
)

#: keys of the bird's-eye editor while it has the focus (not window commands)
BEV_EDITOR_KEYS: tuple[tuple[str, str], ...] = (
    ("drag inside the box", "move it"),
    ("drag a corner", "resize it, the opposite corner held"),
    ("drag the round handle", "rotate it"),
    ("click", "select the box under the cursor"),
    ("wheel / right-drag", "zoom / pan"),
    ("double-click", "back to the frame's objects"),
    ("Arrows (Shift: ×5)", "move the selected box 0.1 m"),
    ("[ and ] (Shift: ×5)", "rotate it 1°"),
    ("Ctrl+Arrows", "lengthen / shorten (up, down) or widen / narrow (right, left) it 0.1 m"),
)

#: mouse gestures of the 3D view
SCENE_KEYS: tuple[tuple[str, str], ...] = (
    ("left-drag", "orbit"),
    ("right- or middle-drag", "pan"),
    ("wheel", "zoom"),
    ("click", "select the box whose centre is nearest"),
)


def command(name: str) -> Command:
    """The command called ``name``."""
    return next(c for c in COMMANDS if c.name == name)
