"""Synthetic LiDAR world written as a KITTI tracking tree (the embedded default data).

``generate_world(out_dir, scenes, frames, seed)`` simulates streets with a moving ego vehicle
carrying an HDL-64E-like LiDAR, traffic, pedestrians and cyclists and writes ``velodyne/``,
``label_02/`` and ``calib/`` so that :class:`mcstn.data.kitti.KittiTracking` reads it like
real KITTI. Deterministic for a seed. With ``trajectories=PATH/label_02`` it replays real
KITTI object motion instead.

Modules: :mod:`.world` (``WorldSettings``, ``generate_scene``: the order of the random draws),
:mod:`.roads` (paths, main road, lanes, intersections, traffic lights, turns), :mod:`.traffic`
(plans, their 10 Hz simulation, overlap removal), :mod:`.ego` (the ego's plan and sensor
poses), :mod:`.scenery` (ground, buildings, poles, trees), :mod:`.scene` (``Agent``,
``Scene``, ``scene_from_boxes``), :mod:`.replay` (``scene_from_labels``), :mod:`.shapes` and
:mod:`.vehicles` (object parts), :mod:`.primitives` (boxes and ground the rays hit),
:mod:`.sensor` / :mod:`.sensors` (the LiDAR and its presets), :mod:`.writer` (KITTI files).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.errors import DataError
from mcstn.simulator.primitives import Ground, Primitives
from mcstn.simulator.sensor import LidarSensor, Scan
from mcstn.simulator.sensors import (
    SENSOR_PRESETS,
    RandomSensor,
    random_sensor,
    sensor_preset,
)
from mcstn.simulator.shapes import CLASSES, object_parts, sample_size
from mcstn.simulator.world import (
    DT,
    Agent,
    Scene,
    WorldSettings,
    generate_scene,
    scene_from_boxes,
    scene_from_labels,
)
from mcstn.simulator.writer import SceneStats, frame_labels, write_scene

__all__ = [
    "CLASSES",
    "DT",
    "Agent",
    "Ground",
    "LidarSensor",
    "Primitives",
    "RandomSensor",
    "SENSOR_PRESETS",
    "Scan",
    "Scene",
    "SceneStats",
    "WorldSettings",
    "frame_labels",
    "generate_scene",
    "generate_world",
    "object_parts",
    "random_sensor",
    "render_scan",
    "sample_size",
    "scene_from_boxes",
    "scene_from_labels",
    "sensor_preset",
    "write_scene",
]


def render_scan(
    scene: Scene, frame: int = 0, sensor: LidarSensor | None = None, seed: int = 0
) -> Scan:
    """Ray-cast one frame of ``scene``: a :class:`Scan` with ``points`` (N, 4) float32 in the
    sensor frame (x, y, z m, reflectance) and the object index of every point."""
    sensor = sensor or LidarSensor()
    rng = np.random.default_rng([seed, frame, 11])
    prims = scene.primitives_at(frame, sensor.max_range)
    return sensor.cast(prims, scene.ground, scene.ego[frame], rng, scene.ground_albedo)


def _resolve_classes(classes) -> tuple[str, ...]:
    if isinstance(classes, str):
        classes = [c for c in classes.split(",") if c.strip()]
    by_lower = {c.lower(): c for c in CLASSES}
    out = []
    for c in classes:
        name = by_lower.get(str(c).strip().lower())
        if name is None:
            raise DataError(f"unknown class {c!r} for the simulator: use {', '.join(CLASSES)}")
        if name not in out:
            out.append(name)
    if not out:
        raise DataError("no class requested")
    return tuple(out)


def _sensor_chooser(
    sensor: LidarSensor | RandomSensor | str | None, seed: int
) -> Callable[[int], LidarSensor]:
    """scene id -> the sensor that scans it."""
    if sensor is None or isinstance(sensor, LidarSensor):
        fixed = sensor or LidarSensor()
        return lambda scene_id: fixed
    if sensor == "random":
        sensor = RandomSensor()
    if isinstance(sensor, RandomSensor):
        drawn = sensor
        return lambda scene_id: drawn.draw(np.random.default_rng([seed, scene_id, 3]))
    try:
        named = sensor_preset(str(sensor))
    except ValueError as exc:
        raise DataError(str(exc)) from None
    return lambda scene_id: named


def replayed_files(
    files: Sequence[Path], scenes: int, sequences: Sequence[int] | None
) -> list[Path]:
    """The label files to replay: the first ``scenes`` of ``files`` (``SSSS.txt``, sorted), or
    those of the sequence ids ``sequences`` in the given order (DataError names a missing one)."""
    if sequences is None:
        return list(files[: int(scenes)])
    by_id = {int(p.stem): p for p in files if p.stem.isdigit()}
    missing = [s for s in sequences if int(s) not in by_id]
    if missing:
        folder = files[0].parent if files else "label_02"
        raise DataError(f"{folder}: no label file for sequence(s) {missing}")
    return [by_id[int(s)] for s in dict.fromkeys(int(s) for s in sequences)]


def generate_world(
    out_dir: str | Path,
    scenes: int = 1,
    frames: int | None = 100,
    seed: int = 0,
    classes: Sequence[str] | str = CLASSES,
    trajectories: str | Path | None = None,
    sensor: LidarSensor | RandomSensor | str | None = None,
    settings: WorldSettings | None = None,
    first_scene: int = 0,
    progress: Callable[[int, int, int], None] | None = None,
    label_view: str = "camera",
    sequences: Sequence[int] | None = None,
    label_range: float = 60.0,
) -> list[SceneStats]:
    """Write ``scenes`` synthetic scenes of ``frames`` 10 Hz frames to ``out_dir`` (a KITTI
    tracking tree; scene ids from ``first_scene``) with objects of ``classes``. Same seed ->
    byte-identical files. ``sensor`` changes the LiDAR (e.g. fewer azimuth columns for speed).

    ``trajectories`` = a KITTI ``label_02`` folder (its ``../calib`` next to it): the first
    ``scenes`` sequences there are replayed (real boxes, real calibration, static ego, at most
    ``frames`` frames; ``frames=None`` keeps all) with simulated shapes and scans; their
    scene ids are kept. ``sequences`` (e.g. ``[19, 20]``, the KITTI test split) replays those
    sequence ids instead of the first ``scenes``. Returns one :class:`SceneStats` per scene.

    ``sensor``: a :class:`LidarSensor`, a preset name (``SENSOR_PRESETS``), or ``"random"``
    / a :class:`RandomSensor` (model, mounting height and noise drawn per scene).
    ``label_view``: ``"camera"`` labels what KITTI's camera 2 sees, ``"all"`` every object
    within 60 m all around (generated scenes only; replayed labels are written unchanged).
    ``label_range``: how far from the sensor objects are labelled (m, generated scenes; 60 as
    KITTI's labels; PandaSet and Waymo label far beyond).
    ``settings``: the generator's knobs (:class:`WorldSettings`; its ``sensor_height`` is
    replaced by each scene's sensor's); replayed scenes use its ``road_below`` only.
    """
    classes = _resolve_classes(classes)
    sensor_for = _sensor_chooser(sensor, seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if trajectories is None:
        if frames is None or int(frames) < 1:
            raise DataError("frames must be a positive number of frames")
        scene_ids = range(first_scene, first_scene + int(scenes))
        return [
            _write_generated(
                out_dir,
                i,
                int(frames),
                seed,
                classes,
                sensor_for(i),
                settings,
                progress,
                label_view,
                label_range,
            )
            for i in scene_ids
        ]
    return _write_replayed(
        out_dir,
        Path(trajectories),
        scenes,
        sequences,
        frames,
        seed,
        classes,
        sensor_for,
        progress,
        settings,
    )


def _write_generated(
    out_dir: Path,
    scene_id,
    frames,
    seed,
    classes,
    sensor,
    settings,
    progress,
    label_view,
    label_range=60.0,
) -> SceneStats:
    """One generated scene (its random streams keyed by ``[seed, scene_id]``), written."""
    rng = np.random.default_rng([seed, scene_id])
    cfg = replace(settings or WorldSettings(), sensor_height=sensor.height)
    scene = generate_scene(rng, frames, classes, cfg)
    return write_scene(
        scene,
        out_dir,
        scene_id,
        sensor,
        seed,
        max_label_range=label_range,
        progress=progress,
        label_view=label_view,
    )


def _write_replayed(
    out_dir: Path,
    label_dir: Path,
    scenes,
    sequences,
    frames,
    seed,
    classes,
    sensor_for,
    progress,
    settings,
) -> list[SceneStats]:
    """The chosen real KITTI sequences of ``label_dir`` replayed with simulated points (of
    ``settings``, only ``road_below`` applies)."""
    from mcstn.data.labels import read_labels

    road_below = (settings or WorldSettings()).road_below
    stats = []
    if not label_dir.is_dir():
        raise DataError(f"{label_dir}: --trajectories must be a KITTI label_02 folder")
    files = sorted(label_dir.glob("*.txt"))
    if not files:
        raise DataError(f"{label_dir}: no label files (SSSS.txt)")
    calib_dir = label_dir.parent / "calib"
    for path in replayed_files(files, scenes, sequences):
        scene_id = int(path.stem)
        calib_path = calib_dir / path.name
        calib = KittiCalibration.read(calib_path)
        labels = read_labels(path)
        rng = np.random.default_rng([seed, scene_id])
        sensor = sensor_for(scene_id)
        scene, kept = scene_from_labels(
            labels, calib, frames, classes, rng, sensor.height, road_below=road_below
        )
        stats.append(
            write_scene(
                scene,
                out_dir,
                scene_id,
                sensor,
                seed,
                calib=calib,
                calib_source=calib_path,
                replay_labels=kept,
                progress=progress,
            )
        )
    return stats
