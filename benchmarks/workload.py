"""What the benchmarks feed the tracker: KITTI-like scans (sensor frame, metres), tracklets over
scans held in memory, real tracklets with their scans in memory, and a tracking step's
(template, search) network inputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mcstn.data.tracklets import Tracklet


def realistic_scan(rng: np.random.Generator, object_box: np.ndarray, n: int = 120_000):
    """About ``n`` points like a KITTI scan: ground rings falling off with range, walls and
    an object's surface (sensor frame, metres)."""
    ranges = rng.gamma(2.0, 9.0, size=int(n * 0.8)) + 2.0
    angles = rng.uniform(-np.pi, np.pi, size=len(ranges))
    ground = np.column_stack(
        [ranges * np.cos(angles), ranges * np.sin(angles), rng.normal(-1.73, 0.03, len(ranges))]
    )
    walls = np.column_stack(
        [
            rng.uniform(-40, 60, n // 10),
            rng.choice([-12.0, 12.0], n // 10),
            rng.uniform(-1.7, 3, n // 10),
        ]
    )
    local = rng.uniform(-0.5, 0.5, size=(n - len(ground) - len(walls), 3))
    local *= object_box[[4, 3, 5]]
    c, s = np.cos(object_box[6]), np.sin(object_box[6])
    obj = (
        np.column_stack(
            [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]
        )
        + object_box[:3]
    )
    xyz = np.concatenate([ground, walls, obj])
    return np.column_stack([xyz, rng.uniform(0, 1, len(xyz))]).astype(np.float32)


class InMemoryDataset:
    """Tracklets over scans already in memory (for throughput without disk I/O)."""

    name = "memory"

    def __init__(self, scans: list[np.ndarray], boxes: np.ndarray, tracklets: int) -> None:
        self.scans = scans
        self.tracklets = [
            Tracklet("memory", k, k, "Car", list(range(len(scans))), boxes)
            for k in range(tracklets)
        ]

    def load_points(self, tracklet, index):
        return self.scans[index]


PANDASET = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "pandaset_kitti"


def real_car_tracklets(root=PANDASET, count: int = 10, split: str = "0") -> tuple[list, dict]:
    """``count`` Car tracklets of ``split`` (scene ids) of a KITTI-layout folder (default the
    shared PandaSet sequence), evenly spread over its tracklets, and their scans in memory:
    (tracklets, {tracklet id: [scan (N, >=3) per frame]})."""
    from mcstn.data.kitti import KittiTracking

    dataset = KittiTracking(str(root), split=split, category="Car")
    every = max(len(dataset.tracklets) // count, 1)
    tracklets = dataset.tracklets[::every][:count]
    scans = {t.id: [dataset.load_points(t, i) for i in range(len(t.frames))] for t in tracklets}
    return tracklets, scans


def tracking_inputs(cfg, scans, boxes, device) -> tuple[torch.Tensor, torch.Tensor]:
    """The (template, search) points a Tracker feeds its network on the second scan."""
    from mcstn.tracking.state import check_points, crop_settings, start_state, step_inputs

    settings = crop_settings(cfg.tracker, cfg.model)
    state = start_state(scans[0], boxes[0], settings, np.random.default_rng(0))
    points = check_points(scans[1])
    reference = state.previous_box  # the search reference of a step one frame on
    step = step_inputs(state, points, reference, settings, cfg.model, cfg.tracker.min_points)
    template = torch.from_numpy(step.template[None]).to(device)
    search = torch.from_numpy(step.search[None]).to(device)
    return template, search
