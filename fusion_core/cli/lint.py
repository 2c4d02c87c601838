"""``fusion-review lint RUN [--gt LABELS]`` and ``fusion-review lint DATASET --labels DIR``:
per object, what in the camera, the LiDAR or the class priors says its box or class is wrong.

On a run: its fused objects, and with ``--gt`` the labels of its frames against the run's camera
detections. On a dataset with ``--labels``: label QA, the label files against the scans alone.
Prints a table of the findings (``--show`` and above, most severe first) and a summary; exits
0 when no finding reaches ``--fail-on``, 1 when one does, 2 on bad input.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.cli.dataset import add_dataset_argument
from fusion_core.errors import DatasetError
from fusion_core.lint import LintFinding, LintReport, Severity, lint_labels, lint_run

SEVERITIES = [s.value for s in Severity]
#: the longest message the table prints whole
MESSAGE_WIDTH = 110


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "lint",
        help="find suspicious objects of a run, or suspicious labels of a dataset",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument(
        "target", type=Path, help="output folder of `fusion-review run`, or with --labels a dataset"
    )
    parser.add_argument(
        "--gt",
        metavar="LABELS",
        help="on a run: also lint these labels of its frames (label_2 folder, or one holding "
        "it, or a tracking label file label_02/SSSS.txt)",
    )
    parser.add_argument(
        "--labels",
        metavar="DIR",
        help="TARGET is a KITTI dataset: lint these label files against its scans (label QA)",
    )
    add_dataset_argument(parser)
    parser.add_argument("--json", type=Path, metavar="PATH", help="write every finding here")
    parser.add_argument(
        "--show",
        choices=SEVERITIES,
        default=Severity.WARNING.value,
        help="print findings of this severity and above (default: warning)",
    )
    parser.add_argument(
        "--fail-on",
        choices=SEVERITIES,
        default=Severity.ERROR.value,
        help="exit 1 when a finding has this severity or above (default: error)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.labels is not None:
        if args.gt is not None or args.dataset is not None:
            raise DatasetError("lint: --labels lints a dataset; --gt and --dataset are for a run")
        report = lint_labels(args.target, args.labels, progress=True)
    else:
        report = lint_run(args.target, args.gt, args.dataset, progress=True)
    print(findings_table(report, Severity(args.show)), end="")
    print(summary(report))
    if args.json:
        report.write_json(args.json)
        print(f"wrote {args.json}")
    return 1 if report.count(Severity(args.fail_on)) else 0


def findings_table(report: LintReport, at_least: Severity) -> str:
    """The findings of ``at_least`` that severity as an aligned text table ('' for none)."""
    rows = [_row(f) for f in report.findings if f.severity.rank >= at_least.rank]
    if not rows:
        return ""
    header = ("frame", "subject", "id", "class", "severity", "rule", "what")
    widths = [max(len(row[k]) for row in (header, *rows)) for k in range(len(header))]
    lines = [
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
        for row in (header, *rows)
    ]
    return "\n".join(lines) + "\n"


def summary(report: LintReport) -> str:
    """One line: what was linted and the findings by severity."""
    linted = ", ".join(f"{n} {subject} objects" for subject, n in report.linted)
    by_severity = ", ".join(
        f"{sum(f.severity is s for f in report.findings)} {s.value}" for s in reversed(Severity)
    )
    return f"lint: {linted} in {len(report.frame_ids)} frames: {by_severity}"


def _row(f: LintFinding) -> tuple[str, ...]:
    message = f.message if len(f.message) <= MESSAGE_WIDTH else f.message[: MESSAGE_WIDTH - 1] + "…"
    return (
        f.frame_id,
        f.subject,
        str(f.object_id),
        f.class_name,
        f.severity.value,
        f.rule.value,
        message,
    )
