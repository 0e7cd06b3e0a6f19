"""Replay: a scene whose objects follow the boxes of real KITTI labels (static ego, world =
velodyne frame), with simulated shapes, a fitted ground plane and scenery that keeps clear of
every trajectory.
"""

from __future__ import annotations

import numpy as np

from mcstn.simulator.primitives import Ground
from mcstn.simulator.scene import ROAD_BELOW, Scene, agent_style, below_labels, replayed_agent
from mcstn.simulator.scenery import GroundAlbedo, replay_scenery
from mcstn.simulator.shapes import CLASSES, PartList


def scene_from_labels(
    labels: list,
    calib,
    n_frames: int | None = None,
    classes=CLASSES,
    rng: np.random.Generator | None = None,
    sensor_height: float = 1.73,
    background: bool = True,
    road_below: tuple[float, float] = ROAD_BELOW,
) -> tuple[Scene, list]:
    """A scene replaying real KITTI labels (``KittiLabel`` list of one sequence, its
    ``KittiCalibration``): every tracked object of ``classes`` becomes a simulated shape at
    its real box (velodyne frame), the ego is static (world = velodyne frame). The ground is
    the plane fitted to the boxes' bottoms; background scenery avoids every trajectory.
    ``road_below``: range (m) of the road's depth below the boxes (:func:`below_labels`).
    Returns (scene, the labels kept)."""
    from mcstn.data.labels import labels_to_boxes

    rng = rng or np.random.default_rng(0)
    kept = [lb for lb in labels if lb.type in classes and lb.type != "DontCare"]
    last = max((lb.frame for lb in labels), default=0) + 1
    n_frames = last if n_frames is None else int(n_frames)
    kept = [lb for lb in kept if lb.frame < n_frames]
    boxes_all = labels_to_boxes(kept, calib) if kept else np.zeros((0, 7))
    tracks: dict[tuple[int, str], np.ndarray] = {}
    for lb, box in zip(kept, boxes_all):
        arr = tracks.setdefault((lb.track_id, lb.type), np.full((n_frames, 7), np.nan))
        arr[lb.frame] = box
    agents = [
        replayed_agent(cls, arr, agent_style(cls, rng)) for (_, cls), arr in sorted(tracks.items())
    ]
    # ground plane z = a + b x + c y through the box bottoms (least squares)
    if len(boxes_all) >= 3:
        bottoms = boxes_all[:, 2] - boxes_all[:, 5] / 2
        design = np.stack([np.ones(len(boxes_all)), boxes_all[:, 0], boxes_all[:, 1]], 1)
        coef, *_ = np.linalg.lstsq(design, bottoms, rcond=None)
        if not np.all(np.isfinite(coef)) or np.any(np.abs(coef[1:]) > 0.1):
            coef = np.array([float(np.median(bottoms)), 0.0, 0.0])
    else:
        coef = np.array([-sensor_height, 0.0, 0.0])
    ground = Ground(z0=float(coef[0]), slope=(float(coef[1]), float(coef[2])))
    parts = PartList()
    if background:
        replay_scenery(parts, boxes_all, ground, rng)
    ego = np.zeros((n_frames, 4))
    albedo = GroundAlbedo(0.2, np.array([[0.04, 0.4, 0.1, 0.0], [0.03, -0.1, 0.3, 1.0]]))
    ground = below_labels(ground, rng, road_below)
    scene = Scene(n_frames, ground, parts.build(-1), agents, ego, albedo, {"replay": True})
    return scene, kept
