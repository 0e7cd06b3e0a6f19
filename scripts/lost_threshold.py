"""Choose ``tracker.lost.min_score`` (design §3.4) from evaluations on the simulator's
validation world: the heatmap score below which a frame counts as lost, chosen for the best
balanced accuracy (mean of the rates of lost and of followed frames flagged right) against
"the box is off the object" (BEV centre error above ``--lost-m`` metres), among the thresholds
that flag at most ``--max-false`` of the followed frames.

    python scripts/lost_threshold.py EVAL_DIR [EVAL_DIR ...] [--lost-m 2.0] [--max-false 0.05]

EVAL_DIR: ``mcstn eval`` output folders (their ``result.json``); first frames are left out.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def frame_scores(folders: list[Path]) -> tuple[np.ndarray, np.ndarray]:
    """(scores, centre errors in metres) of every frame after the first."""
    scores, errors = [], []
    for folder in folders:
        result = json.loads((folder / "result.json").read_text())
        for tracklet in result["tracklets"]:
            scores.extend(tracklet["scores"][1:])
            errors.extend(tracklet["distances"][1:])
    return np.asarray(scores, dtype=float), np.asarray(errors, dtype=float)


def best_threshold(
    scores: np.ndarray, lost: np.ndarray, max_false: float = 1.0
) -> tuple[float, float]:
    """(threshold, balanced accuracy) over the candidate thresholds 0.00, 0.01, ..., 0.99
    that flag at most ``max_false`` of the followed frames."""
    best = (0.0, 0.5)
    for threshold in np.round(np.arange(0.0, 1.0, 0.01), 2):
        flagged = scores < threshold
        rate_lost = flagged[lost].mean() if lost.any() else 0.0
        rate_kept = (~flagged[~lost]).mean() if (~lost).any() else 0.0
        accuracy = 0.5 * (rate_lost + rate_kept)
        if accuracy > best[1] + 1e-12 and 1.0 - rate_kept <= max_false:
            best = (float(threshold), float(accuracy))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--lost-m", type=float, default=2.0)
    parser.add_argument("--max-false", type=float, default=0.05, help="of followed frames")
    args = parser.parse_args()
    scores, errors = frame_scores(args.folders)
    lost = errors > args.lost_m
    threshold, accuracy = best_threshold(scores, lost, args.max_false)
    flagged = scores < threshold
    print(f"frames: {len(scores)}, off the object (> {args.lost_m} m): {int(lost.sum())}")
    print(f"lost.min_score = {threshold:.2f}: balanced accuracy {accuracy:.3f}")
    print(f"  off-object frames flagged: {flagged[lost].mean() if lost.any() else 0:.3f}")
    print(f"  followed frames flagged:   {flagged[~lost].mean() if (~lost).any() else 0:.3f}")


if __name__ == "__main__":
    main()
