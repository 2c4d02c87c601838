"""Cross-modal lint: per object, what in the camera, the LiDAR or the class priors says its box
or class is wrong, with a severity and the numbers behind it.

One module per rule family: :mod:`.camera` (class disagreement, mask overlap, mask depth),
:mod:`.support` (no points, few points, with the beam model of :mod:`.beams`), :mod:`.ground`,
:mod:`.sizes`, :mod:`.heading`; :mod:`.scene` is what they read of a frame, :mod:`.checks`
which rules lint which boxes, :mod:`.batch` a run or a label folder, :mod:`.thresholds` every
threshold. Lint on ground truth is label QA.
"""

from fusion_core.lint.batch import (
    LintReport,
    lint_labels,
    lint_run,
    run_frame_findings,
)
from fusion_core.lint.checks import FUSED, LABEL, lint_boxes
from fusion_core.lint.findings import LintFinding, LintRule, Severity, most_severe_first
from fusion_core.lint.scene import FrameScene, LintBox, fused_boxes, label_boxes
from fusion_core.lint.thresholds import DEFAULT_THRESHOLDS, LintThresholds

__all__ = [
    "DEFAULT_THRESHOLDS",
    "FUSED",
    "LABEL",
    "FrameScene",
    "LintBox",
    "LintFinding",
    "LintReport",
    "LintRule",
    "LintThresholds",
    "Severity",
    "fused_boxes",
    "label_boxes",
    "lint_boxes",
    "lint_labels",
    "lint_run",
    "most_severe_first",
    "run_frame_findings",
]
