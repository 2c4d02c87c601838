"""What lint says of one object: a rule, a severity, a sentence and the numbers behind it."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any


class Severity(StrEnum):
    """How sure a finding is that something is wrong: ``info`` (worth a look, expected for
    some objects), ``warning`` (unlikely for a right box), ``error`` (physically implausible)."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"

    @property
    def rank(self) -> int:
        return list(Severity).index(self)


class LintRule(StrEnum):
    """The rules, named as the command line, the JSON and the report show them."""

    CLASS_DISAGREES = "class-disagrees"  # camera and LiDAR (or label) name different classes
    MASK_OVERLAP = "mask-overlap"  # the 3D box's projection hardly covers the camera mask
    MASK_DEPTH = "mask-depth"  # the mask's points span more depth than the class can
    NO_POINTS = "no-points"  # not one LiDAR point inside the box
    FEW_POINTS = "few-points"  # far fewer points than the beams hitting the box predict
    OFF_GROUND = "off-ground"  # the box floats above or is sunk into the fitted ground
    SIZE_PRIOR = "size-prior"  # a size outside the class's prior
    HEADING = "heading"  # the heading disagrees with the points' principal axis
    # temporal rules, per track of a sequence (fusion_core/lint/temporal.py)
    SIZE_CHANGES = "size-changes"  # a rigid object's size changes along its track
    HEADING_FLIP = "heading-flip"  # the heading turns by about π between two frames
    CLASS_FLIP = "class-flip"  # the class changes along the track
    TRACK_GAP = "track-gap"  # frames without the track's box inside the track
    SPEED = "speed"  # faster than the class can move
    ACCELERATION = "acceleration"  # harder than the class can accelerate or brake
    BOX_DRIFT = "box-drift"  # a static object's box moves while its points do not


#: a finding's numbers, name → value: a number (metres, degrees, counts or fractions, as the
#: name says), a class name, or a list of numbers (an image box)
Values = tuple[tuple[str, Any], ...]


@dataclass(frozen=True, slots=True)
class Flag:
    """What one rule found on one box, before it is placed in a frame."""

    rule: LintRule
    severity: Severity
    message: str
    values: Values


@dataclass(frozen=True, slots=True)
class LintFinding:
    """A :class:`Flag` on one object of one frame.

    ``subject``: ``"fused"`` (a run's fused object, ``object_id`` its id) or ``"label"`` (a
    label file's line, ``object_id`` its 0-based row among the file's lines).
    """

    frame_id: str
    subject: str
    object_id: int
    class_name: str
    rule: LintRule
    severity: Severity
    message: str
    values: Values

    @classmethod
    def of(cls, flag: Flag, frame_id: str, subject: str, object_id: int, class_name: str):
        """The finding ``flag`` makes on one object."""
        rule, severity, message, values = flag.rule, flag.severity, flag.message, flag.values
        return cls(frame_id, subject, object_id, class_name, rule, severity, message, values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame_id": self.frame_id,
            "subject": self.subject,
            "object_id": self.object_id,
            "class_name": self.class_name,
            "rule": self.rule.value,
            "severity": self.severity.value,
            "message": self.message,
            "values": dict(self.values),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LintFinding:
        """The finding of :meth:`to_dict`'s output; KeyError or ValueError when malformed."""
        return cls(
            str(data["frame_id"]),
            str(data["subject"]),
            int(data["object_id"]),
            str(data["class_name"]),
            LintRule(data["rule"]),
            Severity(data["severity"]),
            str(data["message"]),
            tuple(dict(data["values"]).items()),
        )


def most_severe_first(findings) -> list[LintFinding]:
    """``findings`` sorted errors first, then by frame, subject and object."""
    return sorted(
        findings, key=lambda f: (-f.severity.rank, f.frame_id, f.subject, f.object_id, f.rule)
    )
