"""The nuScenes JSON tables (design §6): tracking classes, scene splits, the table folder, and
an index of the records the tracklet reader needs (LIDAR_TOP sweeps, CAM_FRONT key frames).

* ``pedestrian`` = ``human.pedestrian.*`` without stroller, wheelchair and personal_mobility
  (the devkit's detection classes and the SOT codebases).
* Split lists come from a YAML/JSON split file or the devkit's ``create_splits_scenes()``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

import yaml

from mcstn.data.files import read_json_list
from mcstn.data.nuscenes_view import CAMERA_CHANNEL
from mcstn.data.tracklets import select_classes
from mcstn.errors import DataError

log = logging.getLogger("mcstn.data.nuscenes")  # the reader's logger, as before the split

LIDAR_CHANNEL = "LIDAR_TOP"
TRACKED_CLASSES = ("car", "pedestrian", "truck", "bicycle")
# devkit category -> tracking class (human.pedestrian.* -> pedestrian, handled by prefix)
CATEGORY_MAP = {
    "vehicle.car": "car",
    "vehicle.truck": "truck",
    "vehicle.bicycle": "bicycle",
    "vehicle.bus.bendy": "bus",
    "vehicle.bus.rigid": "bus",
    "vehicle.motorcycle": "motorcycle",
    "vehicle.trailer": "trailer",
}
KNOWN_CLASSES = (*TRACKED_CLASSES, "bus", "motorcycle", "trailer")
# human.pedestrian.* categories that are not the pedestrian class (devkit detection classes)
NOT_PEDESTRIANS = (
    "human.pedestrian.stroller",
    "human.pedestrian.wheelchair",
    "human.pedestrian.personal_mobility",
)
TABLES = (
    "scene",
    "sample",
    "sample_data",
    "sample_annotation",
    "instance",
    "category",
    "calibrated_sensor",
    "ego_pose",
    "sensor",
)


# ---------------------------------------------------------------------- classes and splits
def tracking_class(category_name: str) -> str | None:
    """Tracking class of a devkit category name (``vehicle.car`` -> ``car``,
    ``human.pedestrian.*`` but strollers, wheelchairs and personal mobility devices ->
    ``pedestrian``), or None when it is not tracked."""
    if category_name in NOT_PEDESTRIANS:
        return None
    if category_name.startswith("human.pedestrian."):
        return "pedestrian"
    return CATEGORY_MAP.get(category_name)


def resolve_categories(category: str | Iterable[str]) -> tuple[str, ...]:
    """nuScenes tracking classes: ``"all"`` = car, pedestrian, truck, bicycle; case-insensitive;
    comma-separated string or list."""
    others = ", ".join(KNOWN_CLASSES[len(TRACKED_CLASSES) :])
    accepted = f"{', '.join(TRACKED_CLASSES)} (or {others})"
    return select_classes(category, TRACKED_CLASSES, KNOWN_CLASSES, "nuScenes", accepted)


def read_split_file(path: str | Path) -> dict[str, list[str]]:
    """Scene lists ``{split_name: [scene names]}`` from a YAML or JSON file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: split file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise DataError(f"{path}: cannot read split file ({exc})") from None
    if not isinstance(data, dict) or not all(
        isinstance(v, list) and all(isinstance(s, str) for s in v) for v in data.values()
    ):
        raise DataError(f"{path}: split file must map split names to lists of scene names")
    return {str(k): list(v) for k, v in data.items()}


def scene_splits(split_file: str | Path | None = None) -> dict[str, list[str]]:
    """Scene lists by split name: from ``split_file`` when given, else from the devkit's
    ``create_splits_scenes()`` (train, val, test, train_track, train_detect, mini_*)."""
    if split_file is not None:
        return read_split_file(split_file)
    try:
        from nuscenes.utils.splits import create_splits_scenes
    except ImportError:
        raise DataError(
            "nuScenes split lists need the devkit (pip install nuscenes-devkit) or a split file "
            "(data.split_file: YAML/JSON {split_name: [scene names]})"
        ) from None
    return {k: list(v) for k, v in create_splits_scenes(verbose=False).items()}


def default_version(split: str) -> str:
    """Table folder for a split name: mini_* -> v1.0-mini, test -> v1.0-test, else trainval."""
    if split.startswith("mini"):
        return "v1.0-mini"
    if split == "test":
        return "v1.0-test"
    return "v1.0-trainval"


def load_table(table_dir: Path, name: str) -> list[dict]:
    """One JSON table (a list of records) of a nuScenes version folder."""
    return read_json_list(table_dir / f"{name}.json", "nuScenes table")


def locate_tables(root: Path, version: str | None, split) -> tuple[Path, Path]:
    """(table folder, data root) of a nuScenes tree: ``root`` may be the version folder itself;
    ``version`` None picks it by ``split`` (:func:`default_version`) or the only ``v1.0-*``."""
    if (root / "scene.json").is_file():  # root is the version folder itself
        return root, root.parent
    if version is None:
        version = default_version(split if isinstance(split, str) else "")
        if not (root / version).is_dir():
            present = sorted(p.name for p in root.glob("v1.0-*") if p.is_dir())
            if len(present) == 1:
                version = present[0]
    table_dir = root / version
    if not (table_dir / "scene.json").is_file():
        raise DataError(f"{table_dir}: no nuScenes tables (scene.json) found")
    return table_dir, root


def select_scenes(scenes: list[dict], split, split_file, table_dir: Path) -> list[dict]:
    """The scene records of ``split`` (a split name, ``"all"`` or scene names), by name."""
    by_name = {s["name"]: s for s in scenes}
    if isinstance(split, str) and split.strip().lower() == "all":
        return sorted(scenes, key=lambda s: s["name"])
    if isinstance(split, str) and not split.startswith("scene-"):
        lists = scene_splits(split_file)
        if split not in lists:
            raise DataError(f"unknown nuScenes split {split!r}: use one of {sorted(lists)}")
        names = lists[split]
    elif isinstance(split, str):
        names = [s.strip() for s in split.split(",") if s.strip()]
    else:
        names = [str(s) for s in split]
    chosen = [by_name[n] for n in names if n in by_name]
    if not chosen:
        raise DataError(f"{table_dir}: none of the scenes of split {split!r} is present")
    if len(chosen) < len(names):
        log.info(
            "nuScenes split %r: %d of %d scenes are in %s",
            split,
            len(chosen),
            len(names),
            table_dir.name,
        )
    return sorted(chosen, key=lambda s: s["name"])


# ---------------------------------------------------------------------- table index
class NuScenesTables:
    """The records of a version folder's ``tables`` ({name: records}) by token, restricted to
    LIDAR_TOP (sweeps, calibrations) and CAM_FRONT (key frames, calibrations); annotations
    by sample token; each instance's tracking class (None: not tracked)."""

    def __init__(self, t: dict[str, list[dict]], table_dir: Path) -> None:
        self.table_dir = table_dir
        lidar_sensors = {s["token"] for s in t["sensor"] if s.get("channel") == LIDAR_CHANNEL}
        if not lidar_sensors:
            raise DataError(f"{self.table_dir}: sensor.json has no {LIDAR_CHANNEL} sensor")
        self.calibrated_sensor = {
            c["token"]: c for c in t["calibrated_sensor"] if c["sensor_token"] in lidar_sensors
        }
        self.sample_data = {
            d["token"]: d
            for d in t["sample_data"]
            if d["calibrated_sensor_token"] in self.calibrated_sensor
        }
        self.ego_pose = {e["token"]: e for e in t["ego_pose"]}
        self.sample = {s["token"]: s for s in t["sample"]}
        self.key_lidar = {  # sample token -> its LIDAR_TOP key-frame sample_data token
            d["sample_token"]: d["token"] for d in self.sample_data.values() if d["is_key_frame"]
        }
        categories = {c["token"]: c["name"] for c in t["category"]}
        self.instance_class = {
            i["token"]: tracking_class(categories[i["category_token"]]) for i in t["instance"]
        }
        cameras = {s["token"] for s in t["sensor"] if s.get("channel") == CAMERA_CHANNEL}
        self.camera_calibration = {
            c["token"]: c for c in t["calibrated_sensor"] if c["sensor_token"] in cameras
        }
        self.key_camera = {  # sample token -> its CAM_FRONT key-frame sample_data record
            d["sample_token"]: d
            for d in t["sample_data"]
            if d["is_key_frame"] and d["calibrated_sensor_token"] in self.camera_calibration
        }
        self.annotations_by_sample: dict[str, list[dict]] = {}
        for a in t["sample_annotation"]:
            self.annotations_by_sample.setdefault(a["sample_token"], []).append(a)

    def sweep_chain(self, scene: dict) -> tuple[list[str], dict[str, int]]:
        """LIDAR_TOP sample_data tokens from the scene's first to its last key frame, and the
        chain index of each sample token."""
        first = self.key_lidar.get(scene["first_sample_token"])
        last = self.key_lidar.get(scene["last_sample_token"])
        if first is None or last is None:
            raise DataError(f"scene {scene['name']}: a key frame has no {LIDAR_CHANNEL} data")
        chain, token = [], first
        while token and token in self.sample_data:
            chain.append(token)
            if token == last:
                break
            token = self.sample_data[token]["next"]
        index = {
            self.sample_data[tok]["sample_token"]: i
            for i, tok in enumerate(chain)
            if self.sample_data[tok]["is_key_frame"]
        }
        return chain, index
