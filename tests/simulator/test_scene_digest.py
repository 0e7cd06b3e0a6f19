"""Pinned scenes: a generated, a replayed and a hand-built scene hash to digests recorded
before ``world.py`` was split into modules, so a refactor that changes the order of the random
draws (or any number) fails here. Values are rounded to 1 um / 1e-6 before hashing, so the
digests survive last-bit differences of numpy's maths between machines."""

from __future__ import annotations

import hashlib

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import KittiLabel
from mcstn.simulator import (
    CLASSES,
    Scene,
    WorldSettings,
    generate_scene,
    scene_from_boxes,
    scene_from_labels,
)

# recorded with the code of commit 29e0d18 (before the split of world.py), whose road lay
# 2-10 cm below the label boxes: the pinned scenes keep that range (OLD_ROAD_BELOW), so the
# digests still pin every random draw after the default became 0-4 cm (design §4.11)
OLD_ROAD_BELOW = (0.02, 0.1)
GENERATED_DIGEST = "2adc1feb78140a53db556eddbdd768aa870ba20494b40bf4c6ca764f5ef0af42"
REPLAYED_DIGEST = "37ab0c968c704f53bb7061ed27fd6421ec0f7d1f64d14b64e762cc3fe39244a0"
HAND_BUILT_DIGEST = "1624f30b732e67f05b1be6599e524ee44da4cb4c55b4da92e5567c6fe12e17cb"


def _rounded(h, arr) -> None:
    h.update(np.ascontiguousarray(np.round(np.asarray(arr, dtype=np.float64), 6) + 0.0).tobytes())


def _style_text(style: dict) -> str:
    return " ".join(
        f"{k}={v:.6f}" if isinstance(v, float) else f"{k}={v!r}" for k, v in sorted(style.items())
    )


def scene_digest(scene: Scene) -> str:
    """sha256 of every agent (class, kind, size, boxes, speed, phase, style), the static
    primitives, the ego poses, the ground and the ground albedo of ``scene``."""
    h = hashlib.sha256()
    h.update(f"{scene.n_frames} {sorted(scene.meta.items())}".encode())
    for a in scene.agents:
        h.update(f"{a.cls} {a.kind} {a.labelled} {_style_text(a.style)}".encode())
        for arr in (a.size, a.boxes, a.speed, a.phase):
            _rounded(h, arr)
    st = scene.static
    for arr in (st.centres, st.half, st.rot, st.albedo, st.porosity):
        _rounded(h, arr)
    h.update(np.asarray(st.owner, dtype=np.int64).tobytes())
    _rounded(h, scene.ego)
    g = scene.ground
    _rounded(h, [g.z0, *g.slope, g.albedo, *np.ravel(g.waves)])
    if scene.ground_albedo is not None:
        _rounded(h, [scene.ground_albedo.base, *np.ravel(scene.ground_albedo.waves)])
    return h.hexdigest()


def _labels() -> list[KittiLabel]:
    """Two tracks over 6 frames (a car driving along x, a pedestrian), camera frame."""
    out = []
    for f in range(6):
        out.append(
            KittiLabel(
                f, 0, "Car", 0.0, 0, 0.0, (0, 0, 50, 50), (1.5, 1.7, 4.2), (2.0, 1.6, 12 + f), 0.1
            )
        )
        if f >= 2:
            out.append(
                KittiLabel(
                    f, 3, "Pedestrian", 0.0, 0, 0.0, (0, 0, 9, 9), (1.7, 0.6, 0.8), (-3, 1.6, 9), 0
                )
            )
    out.append(
        KittiLabel(1, -1, "DontCare", -1, -1, -10, (0, 0, 5, 5), (-1, -1, -1), (-1e3,) * 3, 0)
    )
    return out


def test_generated_scene_matches_the_recorded_digest():
    scene = generate_scene(
        np.random.default_rng([3, 0]), 20, CLASSES, WorldSettings(road_below=OLD_ROAD_BELOW)
    )
    assert len(scene.agents) > 10 and len(scene.static) > 100
    assert {a.cls for a in scene.agents} == set(CLASSES)
    assert scene_digest(scene) == GENERATED_DIGEST


def test_replayed_scene_matches_the_recorded_digest():
    calib = KittiCalibration.default()
    scene, kept = scene_from_labels(
        _labels(), calib, None, CLASSES, np.random.default_rng(4), road_below=OLD_ROAD_BELOW
    )
    assert len(kept) == 10 and [a.cls for a in scene.agents] == ["Car", "Pedestrian"]
    assert scene_digest(scene) == REPLAYED_DIGEST


def test_hand_built_scene_matches_the_recorded_digest():
    car = np.array([6.0, -1.0, -0.9, 1.8, 4.4, 1.6, 0.2])
    walker = np.array([[9.0, 2.0, -0.9, 0.6, 0.8, 1.7, 0.0]] * 3)
    scene = scene_from_boxes([("Car", car), ("Pedestrian", walker)], seed=5)
    assert scene_digest(scene) == HAND_BUILT_DIGEST


def test_digest_sees_a_one_millimetre_change():
    scene = scene_from_boxes([("Car", np.array([6.0, -1.0, -0.9, 1.8, 4.4, 1.6, 0.2]))])
    before = scene_digest(scene)
    scene.agents[0].boxes[0, 0] += 1e-3
    assert scene_digest(scene) != before
