"""The rules each kind of box is linted by, and the lint of one frame's boxes."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from fusion_core.lint.camera import class_flag, depth_flag, overlap_flag
from fusion_core.lint.findings import Flag, LintFinding
from fusion_core.lint.ground import ground_flag
from fusion_core.lint.heading import heading_flag
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.sizes import size_flag
from fusion_core.lint.support import support_flag
from fusion_core.lint.thresholds import DEFAULT_THRESHOLDS, LintThresholds

Check = Callable[[FrameScene, LintBox, LintThresholds], Flag | None]

FUSED, LABEL = "fused", "label"
#: a label is not linted for its camera detection's mask depth: that is the camera's fault
CHECKS: dict[str, tuple[Check, ...]] = {
    FUSED: (
        class_flag,
        overlap_flag,
        depth_flag,
        support_flag,
        ground_flag,
        size_flag,
        heading_flag,
    ),
    LABEL: (class_flag, overlap_flag, support_flag, ground_flag, size_flag, heading_flag),
}


def lint_boxes(
    scene: FrameScene,
    boxes: Sequence[LintBox],
    subject: str,
    thresholds: LintThresholds = DEFAULT_THRESHOLDS,
) -> list[LintFinding]:
    """Every finding of the ``subject`` (:data:`FUSED` or :data:`LABEL`) boxes of one frame, in
    box order, rules in :data:`CHECKS` order."""
    findings = []
    for box in boxes:
        for check in CHECKS[subject]:
            flag = check(scene, box, thresholds)
            if flag is not None:
                findings.append(
                    LintFinding.of(flag, scene.frame_id, subject, box.object_id, box.class_name)
                )
    return findings
