"""Decision corrections of the frames not yet reviewed, adapted to the first k reviewed or not.

Run: ``.venv/bin/python benchmarks/adapt.py RUN [RUN ...]`` (the ground truth of the dataset each
run names: label_2, or a sequence's label_02).
For each run, each frame order (the review queue's margin order, and most expected corrections
first) and k = 5 and 10: the first k frames are reviewed, their ground truth standing in for the
annotator; :func:`~fusion_core.whatif.adapt.learn` searches its grid on them, the calibration
re-estimated or not, and guards it by leave-one-block-out; the remaining frames' decision
corrections (false positives and negatives at BEV centre distance ≤ 2 m) are counted under the
run's setting and under the adapted one (the run's when the expected gain is not positive).
Then the fused probabilities of the remaining frames' candidates, as the run ranked them and
under the calibration and rates re-estimated from the k frames (the run's thresholds): their
Brier score against the candidates' outcome (right at 3D IoU ≥ 0.5 Car, 0.25 Pedestrian /
Cyclist; one on a Van or DontCare region not counted). One line per case.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from fusion_core.evaluation.calibration import judged
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.fusion.engine import decide
from fusion_core.model import FusionResult
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import corrections_table, learn, write_rates
from fusion_core.whatif.margins import frames_by_expected_corrections, frames_by_margin, run_calls
from fusion_core.whatif.redecide import RecordedRun

KS = (5, 10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args()
    for root in args.runs:
        run = RecordedRun(RunFolder(root))
        frame_ids = run.folder.frame_ids()
        truths = {f: run.dataset.labels(f) for f in frame_ids}
        results = {f: run.folder.read_record(f).result for f in frame_ids}
        orders = {
            "margin": frames_by_margin(run_calls(run, frame_ids), frame_ids),
            "expected": frames_by_expected_corrections(results),
        }
        for name, order in orders.items():
            for k in KS:
                adaptation = learn(run, {f: truths[f] for f in order[:k]})
                rest = {f: truths[f] for f in order[k:]}
                used = adaptation.chosen if adaptation.changes else adaptation.own
                table = corrections_table(
                    run, rest, [adaptation.settings[adaptation.own], adaptation.settings[used]]
                )
                before, after = (int(n) for n in table.sum(axis=0))
                learnt = (
                    " ".join(adaptation.settings[adaptation.chosen].sets)
                    if adaptation.chosen != adaptation.own
                    else "the run's own setting"
                )
                change = 100 * (before - after) / before if before else 0.0
                shipped = brier([results[f] for f in rest], rest)
                adapted = brier(reestimated(run, adaptation, list(rest)), rest)
                print(
                    f"{root.name} {name:8s} k={k:2d}: {len(rest)} frames left, "
                    f"{before} -> {after} corrections ({change:+.0f} % fewer); learnt "
                    f"{learnt} "
                    f"(gain {adaptation.expected_gain:+d} over {adaptation.blocks} blocks, "
                    f"{'used' if adaptation.changes else 'not used'}); Brier of the "
                    f"probabilities {shipped:.3f} -> {adapted:.3f} re-estimated"
                )


def reestimated(run: RecordedRun, adaptation, frame_ids: list[str]) -> list[FusionResult]:
    """The frames ranked under the run's thresholds with the re-estimated calibration and
    rates."""
    estimates = adaptation.estimates
    with tempfile.TemporaryDirectory() as folder:
        camera, lidar = write_rates(Path(folder), estimates)
        config = replace(
            run.config,
            decisions=replace(run.config.decisions, lidar_score_calibration=estimates.calibration),
            camera_rates=camera or run.config.camera_rates,
            lidar_rates=lidar or run.config.lidar_rates,
        )
        return [decide(run.frame(f).with_config(config)) for f in frame_ids]


def brier(results: list[FusionResult], truths: dict) -> float:
    """The mean squared gap between each counted candidate's fused probability and its
    outcome."""
    gaps = []
    for result in results:
        boxes = result.ranked_boxes()
        counted, right = judged(frame_overlaps(result.frame_id, truths[result.frame_id], boxes))
        gaps.append((boxes.score[counted] - right[counted]) ** 2)
    return float(np.concatenate([np.zeros(0), *gaps]).mean())


if __name__ == "__main__":
    main()
