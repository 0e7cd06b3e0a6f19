"""Choose ``tracker.calibration.min_points`` (design §3.3) from two evaluations of the same
tracklets, one without and one with first-frame calibration: tracklets are independent, so
the run gated at N points equals, tracklet by tracklet, the calibrated run where the first box
holds >= N first-scan points and the plain run elsewhere.

    python scripts/calibration_gate.py --root DATA --split 200-201 --category Car \
        PLAIN_EVAL_DIR CALIBRATED_EVAL_DIR [--thresholds 0,50,100,200,400]

Prints Success / Precision (all frames pooled, as ``mcstn eval``) per threshold.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.evaluation.metrics import precision, success
from mcstn.geometry import points_in_box


def first_points(root: str, split: str, category: str) -> dict[str, int]:
    """Tracklet id -> points strictly inside its first box in its first scan."""
    dataset = KittiTracking(root, split=split, category=category)
    out = {}
    for tracklet in dataset.tracklets:
        points = dataset.load_points(tracklet, 0)
        out[tracklet.id] = int(points_in_box(points[:, :3], tracklet.boxes[0]).sum())
    return out


def per_tracklet(folder: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    result = json.loads((folder / "result.json").read_text())
    return {
        t["tracklet_id"]: (np.asarray(t["iou_exact"]), np.asarray(t["distances"]))
        for t in result["tracklets"]
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plain", type=Path)
    parser.add_argument("calibrated", type=Path)
    parser.add_argument("--root", required=True)
    parser.add_argument("--split", required=True)
    parser.add_argument("--category", default="Car")
    parser.add_argument("--thresholds", default="0,50,100,200,400,800")
    args = parser.parse_args()
    counts = first_points(args.root, args.split, args.category)
    plain, calibrated = per_tracklet(args.plain), per_tracklet(args.calibrated)
    print(f"{len(counts)} tracklets; first-box points: median {np.median(list(counts.values()))}")
    for threshold in [int(v) for v in args.thresholds.split(",")]:
        chosen = [(calibrated if counts[k] >= threshold else plain)[k] for k in sorted(plain)]
        ious = np.concatenate([c[0] for c in chosen])
        distances = np.concatenate([c[1] for c in chosen])
        n = sum(counts[k] >= threshold for k in plain)
        print(
            f"min_points {threshold:4d}: {n:3d} calibrated, "
            f"Success {success(ious):.1f} / Precision {precision(distances):.1f}"
        )
    ious = np.concatenate([v[0] for v in plain.values()])
    distances = np.concatenate([v[1] for v in plain.values()])
    print(
        f"no calibration:          Success {success(ious):.1f} / "
        f"Precision {precision(distances):.1f}"
    )


if __name__ == "__main__":
    main()
