"""Small scenes for the ``mcstn track`` tests: a tiny random-weights checkpoint and scans of
a car-sized and a pedestrian-sized object moving over a ground plane."""

from __future__ import annotations

import numpy as np
import torch

from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.data.scans import write_bin
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights

CAR = np.array([10.0, 0.0, -0.9, 1.7, 4.0, 1.5, 0.1])
PEDESTRIAN = np.array([6.0, 5.0, -1.0, 0.6, 0.8, 1.7, 1.2])


def tiny_checkpoint(path):
    """Weights of a small MCSTN (random weights: the plumbing is under test)."""
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    torch.manual_seed(0)
    save_weights(MCSTN(cfg.model), cfg, path)
    return path


def two_object_scans(rng, frames: int = 4) -> list[np.ndarray]:
    """(N, 4) scans: the car moving 0.5 m/frame along x, the pedestrian 0.2 m/frame along y."""
    scans = []
    for i in range(frames):
        car = CAR[:3] + [0.5 * i, 0.05 * i, 0] + rng.uniform(-0.5, 0.5, (300, 3)) * CAR[[4, 3, 5]]
        ped = PEDESTRIAN[:3] + [0, 0.2 * i, 0]
        ped = ped + rng.uniform(-0.5, 0.5, (80, 3)) * PEDESTRIAN[[4, 3, 5]]
        ground = np.column_stack(
            [rng.uniform(0, 30, 2000), rng.uniform(-10, 10, 2000), np.full(2000, -1.9)]
        )
        pts = np.concatenate([car, ped, ground])
        scans.append(np.column_stack([pts, rng.uniform(0, 1, len(pts))]).astype(np.float32))
    return scans


def write_scan_folder(folder, scans) -> None:
    for i, points in enumerate(scans):
        write_bin(folder / f"{i:06d}.bin", points)


def box_arg(box) -> str:
    return ",".join(map(str, box))


def write_first_boxes(path, rows) -> None:
    """A --boxes CSV of (track_id, class, box) rows."""
    lines = ["track_id,class,x,y,z,w,l,h,yaw"]
    lines += [f"{i},{c},{box_arg(b)}" for i, c, b in rows]
    path.write_text("\n".join(lines) + "\n")


def scan_scene(tmp_path, rng):
    """(a folder of :func:`two_object_scans`, those scans, a :func:`tiny_checkpoint`)."""
    folder = tmp_path / "scans"
    scans = two_object_scans(rng)
    write_scan_folder(folder, scans)
    return folder, scans, tiny_checkpoint(tmp_path / "tiny.pt")
