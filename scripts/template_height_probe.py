"""Does a network read the box's height off its template (design §4.7)?

For every tracklet of a tree, a few steps are cut as the tracker cuts them with the true boxes:
the template of the first box and of the previous box, the search region around the previous
box. The network's box is compared in height with the true one (``dz``, metres, + = too high).
Then every box of the step (first, previous and the truth) is lifted by the same ``shift``
while the points stay: a labelling convention whose boxes sit higher on the same car. A
network that reads the convention off the template answers with the same ``dz``; one that
puts the box where its training labels sat answers ``dz - shift``. ``follows`` is the share
of the shift its answer follows (1: the template's convention, 0: its own). ``road`` is the
labels' own convention (``mcstn.data.label_heights``): the median height of the points
beside each true box (a ring 1 m wide, 0.2 m clear of its footprint, within 0.5 m of its
bottom) above the box's bottom. Run:

    python scripts/template_height_probe.py synthetic-car runs/z45/best.pt \
        --tree ../shared/data/pandaset_kitti:0 --tree data/mined_kitti00_val:all
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from mcstn.data.kitti import KittiTracking
from mcstn.data.label_heights import road_heights
from mcstn.geometry.crops import crop_search_region, crop_template, tracking_window
from mcstn.model.checkpoints import load_network
from mcstn.tracking.network import predict_boxes
from mcstn.tracking.state import crop_settings, network_inputs

SHIFTS = (-0.2, 0.0, 0.2)  # metres, the boxes' lift


def step_errors(model, cfg, dataset, shifts=SHIFTS, steps: int = 4, max_jump: float = 3.0):
    """{shift: (K,) dz m} over up to ``steps`` steps of every tracklet of ``dataset`` whose
    search region holds at least 30 points (the same steps for every shift). Each scan is read
    through one :class:`~mcstn.geometry.crops.ScanWindow` (the same crops, design §1)."""
    settings = crop_settings(cfg.tracker, cfg.model)
    errors: dict[float, list[float]] = {float(s): [] for s in shifts}
    for tracklet in dataset.tracklets:
        first_points = dataset.load_points(tracklet, 0)
        first_window = tracking_window(first_points, tracklet.boxes[0], settings)
        for k in range(1, len(tracklet), max(1, len(tracklet) // steps)):
            first, previous, truth = tracklet.boxes[0], tracklet.boxes[k - 1], tracklet.boxes[k]
            if np.linalg.norm(truth[:3] - previous[:3]) > max_jump:
                continue  # a gap in the labels, not a step
            points = dataset.load_points(tracklet, k)
            window = tracking_window(points, previous, settings)  # one pass over each scan
            if len(crop_search_region(points, previous, settings, window)) < 30:
                continue
            previous_points = dataset.load_points(tracklet, k - 1)
            previous_window = tracking_window(previous_points, previous, settings)
            lift = np.zeros(7)
            for shift in errors:
                lift[2] = shift
                template = np.concatenate(
                    [
                        crop_template(first_points, first + lift, settings, first_window),
                        crop_template(previous_points, previous + lift, settings, previous_window),
                    ]
                )
                region = crop_search_region(points, previous + lift, settings, window)
                rng = np.random.default_rng(k)  # one draw of points per step, every shift
                inputs = network_inputs(region, template, previous + lift, settings, cfg.model, rng)
                box, _ = predict_boxes(model, cfg.model, [inputs], "cpu")
                errors[shift].append(float(box[0, 2] - truth[2] - shift))
    return {shift: np.asarray(values) for shift, values in errors.items()}


def follows(errors: dict[float, np.ndarray]) -> float:
    """The share of a lift the answers follow: 1 + the slope of the mean dz over the shifts
    (dz stays put: 1; dz falls by the shift: 0)."""
    shifts = np.array(sorted(errors))
    means = np.array([errors[s].mean() for s in shifts])
    return float(1.0 + np.polyfit(shifts, means, 1)[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", help="paths or shipped names")
    parser.add_argument(
        "--tree", action="append", required=True, help="ROOT:SPLIT of a KITTI tracking tree"
    )
    parser.add_argument("--category", default="Car")
    parser.add_argument("--max-tracklets", type=int, default=60)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    shown = " | ".join(f"dz at {s:+.1f} m" for s in SHIFTS)
    print(f"| checkpoint | tree | steps | {shown} | follows | road above bottom m |")
    print("|---|---|---|" + "---|" * len(SHIFTS) + "---|---|")
    for source in args.checkpoints:
        model, cfg = load_network(source)
        for tree in args.tree:
            root, _, split = tree.partition(":")
            data = KittiTracking(
                root, split=split or "all", category=args.category, max_tracklets=args.max_tracklets
            )
            errors = step_errors(model, cfg, data)
            cells = " | ".join(f"{errors[s].mean():+.3f}" for s in SHIFTS)
            steps = len(errors[SHIFTS[0]])
            road = f"{np.median(road_heights(data)[0]):+.3f}"
            print(f"| {source} | {tree} | {steps} | {cells} | {follows(errors):.2f} | {road} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
