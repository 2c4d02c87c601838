"""Decision corrections of the frames not yet reviewed, adapted to the first k reviewed or not.

Run: ``.venv/bin/python benchmarks/adapt.py RUN [RUN ...]`` (the ground truth of the dataset each
run names: label_2, or a sequence's label_02).
For each run, each frame order (the review queue's margin order, and most expected corrections
first) and k = 5 and 10: the first k frames are reviewed, their ground truth standing in for the
annotator; :func:`~fusion_core.whatif.adapt.learn` searches its grid on them; the remaining
frames' decision corrections (false positives and negatives at BEV centre distance ≤ 2 m) are
counted under the run's setting and under the adapted one (the run's when the leave-one-out
gain is not positive). One line per case.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import DEFAULT_SWEEPS, choose, corrections_table, search_grid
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
        settings, own = search_grid(run, DEFAULT_SWEEPS)
        table = corrections_table(run, truths, settings)  # (F, S), frames in frame_ids order
        row = {f: i for i, f in enumerate(frame_ids)}
        results = {f: run.folder.read_record(f).result for f in frame_ids}
        orders = {
            "margin": frames_by_margin(run_calls(run, frame_ids), frame_ids),
            "expected": frames_by_expected_corrections(results),
        }
        for name, order in orders.items():
            for k in KS:
                seen = [row[f] for f in order[:k]]
                rest = [row[f] for f in order[k:]]
                chosen, gain = choose(table[seen], own)
                used = chosen if chosen != own and gain > 0 else own
                before, after = int(table[rest, own].sum()), int(table[rest, used].sum())
                change = 100 * (before - after) / before if before else 0.0
                print(
                    f"{root.name} {name:8s} k={k:2d}: {len(rest)} frames left, "
                    f"{before} -> {after} corrections ({change:+.0f} % fewer); "
                    f"learnt {' '.join(settings[chosen].sets)} (gain {gain:+d}, "
                    f"{'used' if used != own else 'not used'})"
                )


if __name__ == "__main__":
    main()
