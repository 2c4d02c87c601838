"""The report's lint: each frame's objects' findings on its page, and the index's section of
counts by rule and severity with every warning and error linked to its frame."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from fusion_core.lint import LintFinding, Severity, most_severe_first
from fusion_core.report import layout
from fusion_core.report.html import Raw, link, table, text


def _numbers(finding: LintFinding) -> str:
    return ", ".join(f"{name} {value}" for name, value in finding.values)


def frame_lint_section(findings: Sequence[LintFinding]) -> list[str]:
    """A frame page's lint: one row per finding, most severe first; a fused object's row links
    to its line of the objects table."""
    if not findings:
        return ["<h2>Lint</h2>", "<p>Lint finds nothing wrong with this frame's objects.</p>"]
    rows = []
    for f in most_severe_first(findings):
        who: Raw | int = f.object_id
        if f.subject == "fused":
            who = link(f"#object-{f.object_id}", f.object_id)
        rule = (f.severity.value, f.rule.value, f.message, _numbers(f))
        rows.append((f.subject, who, f.class_name, *rule))
    return [
        "<h2>Lint</h2>",
        "<p>What the camera, the LiDAR or the class priors say is wrong with an object "
        "(<code>fusion-review lint</code>; a label's id is its line in the label file, from "
        "0).</p>",
        table(["subject", "id", "class", "severity", "rule", "what", "numbers"], rows),
    ]


def lint_section(findings: Sequence[LintFinding]) -> list[str]:
    """The index's lint: findings by subject, rule and severity, then every warning and error
    with a link to its frame's page."""
    counts = Counter((f.subject, f.rule.value, f.severity.value) for f in findings)
    severities = [s.value for s in reversed(Severity)]
    pairs = sorted({(subject, rule) for subject, rule, _ in counts})
    count_rows = [
        (subject, rule, *(counts[subject, rule, s] for s in severities)) for subject, rule in pairs
    ]
    alarms = [f for f in most_severe_first(findings) if f.severity is not Severity.INFO]
    alarm_rows = [
        (
            link(layout.frame_page(f.frame_id), f.frame_id),
            f.subject,
            f.object_id,
            f.class_name,
            f.severity.value,
            f.rule.value,
            f.message,
        )
        for f in alarms
    ]
    body = [
        "<h2>Lint findings</h2>",
        f"<p>{len(findings)} findings ({text(len(alarms))} warnings and errors) of "
        "<code>fusion-review lint</code> on the fused objects and the labels; docs/lint.md "
        "gives each rule's threshold and why.</p>",
    ]
    if count_rows:
        body.append(table(["subject", "rule", *severities], count_rows))
    if alarm_rows:
        body.append(
            table(["frame", "subject", "id", "class", "severity", "rule", "what"], alarm_rows)
        )
    return body
