"""First boxes from labels: every object of the chosen classes labelled in one frame of one
scene of a dataset the readers know (KITTI tracking, nuScenes, Waymo LiDAR-SOT, any tree in
the KITTI layout), in that scan's sensor frame, as the ``--boxes`` CSV of ``mcstn track``
(``track_id,class,x,y,z,w,l,h,yaw``).

The boxes are the readers' own: the :class:`~mcstn.data.tracklets.Tracklet` boxes the dataset
classes make (KITTI: camera-frame bottom centres through the calibration to the velodyne
frame; nuScenes: global boxes through the ego and sensor poses; Waymo: the benchmark's
vehicle-frame boxes in the field order x, y, z, w, l, h, yaw), so this module converts nothing
itself.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.atomic import atomic_write
from mcstn.data.tracklets import Tracklet
from mcstn.errors import DataError
from mcstn.geometry import BOX_FIELDS, count_in_box

FIRST_BOXES_COLUMNS = ("track_id", "class", *BOX_FIELDS)
DECIMALS = 6  # micrometres and microradians: the reader's box to well below a scan's noise


@dataclass
class FirstBox:
    """One labelled object of the frame: its tracklet, the index of the frame in it, the box
    (7,) in the frame's sensor frame, and (when counted) the scan points inside it."""

    tracklet: Tracklet
    index: int
    points: int | None = None

    @property
    def track_id(self) -> str:
        return str(self.tracklet.track_id)

    @property
    def category(self) -> str:
        return self.tracklet.category

    @property
    def box(self) -> np.ndarray:
        return self.tracklet.boxes[self.index]


def _same_scene(a, b) -> bool:
    """Scene names compare as text, and KITTI's integer scenes also as numbers (``"0"``, 0)."""
    if str(a) == str(b):
        return True
    try:
        return int(str(a)) == int(str(b))
    except ValueError:
        return False


def dataset_scenes(dataset) -> list:
    """The scenes holding tracklets, in the reader's order."""
    scenes: list = []
    for t in dataset.tracklets:
        if not any(_same_scene(t.scene, s) for s in scenes):
            scenes.append(t.scene)
    return scenes


def _shown(values: list, limit: int = 8) -> str:
    text = [str(v) for v in values]
    return ", ".join(text if len(text) <= limit else [*text[:limit], "..."])


def frame_boxes(dataset, frame: int, scene=None) -> list[FirstBox]:
    """The labelled objects of ``frame`` (the scene's frame index, as the reader numbers its
    tracklets' frames) of ``scene`` (None: the one scene with tracklets; several are a
    :class:`DataError` that lists them), in the reader's order. Raises :class:`DataError` when
    the frame holds no labelled object, naming the frames that do."""
    scenes = dataset_scenes(dataset)
    if not scenes:
        raise DataError("no tracklets of the chosen classes in this split")
    if scene is None:
        if len(scenes) > 1:
            raise DataError(
                f"the split holds {len(scenes)} scenes ({_shown(scenes)}): name one, e.g. "
                f"--scene {scenes[0]} (KITTI: also --split {scenes[0]})"
            )
        scene = scenes[0]
    chosen = [t for t in dataset.tracklets if _same_scene(t.scene, scene)]
    if not chosen:
        raise DataError(f"scene {scene} has no tracklet of the chosen classes ({_shown(scenes)})")
    found: list[FirstBox] = []
    seen: set[str] = set()
    for t in chosen:
        if frame not in t.frames:
            continue
        first = FirstBox(t, t.frames.index(frame))
        # the same object in two entries of a list (Waymo: ``id@start``) is written once
        key = str(t.meta.get("bench_id", t.track_id))
        if key in seen:
            continue
        seen.add(key)
        found.append(first)
    if not found:
        labelled = sorted({f for t in chosen for f in t.frames})
        span = f"{labelled[0]}-{labelled[-1]}" if labelled else "none"
        raise DataError(
            f"frame {frame} of scene {chosen[0].scene} holds no labelled object of the chosen "
            f"classes (labelled frames: {span})"
        )
    return found


def count_points(dataset, boxes: list[FirstBox]) -> None:
    """Set each box's ``points``: the frame's scan points strictly inside it
    (:func:`~mcstn.geometry.count_in_box`). The reader's errors (a missing scan) pass on."""
    if not boxes:
        return
    points = dataset.load_points(boxes[0].tracklet, boxes[0].index)
    xyz = np.asarray(points)[:, :3]
    for first in boxes:
        first.points = count_in_box(xyz, first.box) if len(xyz) else 0


def _whole_number(text: str) -> bool:
    try:
        int(text)
    except ValueError:
        return False
    return True


def first_boxes_csv(boxes: list[FirstBox], decimals: int = DECIMALS) -> str:
    """The ``--boxes`` CSV text of ``boxes``. ``track_id`` is the label's own id where the
    labels number their objects (KITTI's track ids, when unique in the frame); otherwise
    (nuScenes instance tokens, Waymo ids, a KITTI id labelled with two classes) the objects
    are numbered 0, 1, ... in the reader's order and a last ``label_id`` column keeps the
    label's id."""
    ids = [b.track_id for b in boxes]
    own = all(_whole_number(i) for i in ids) and len({int(i) for i in ids}) == len(ids)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([*FIRST_BOXES_COLUMNS, *([] if own else ["label_id"])])
    for k, b in enumerate(boxes):
        values = [f"{round(float(v), decimals) + 0.0:.{decimals}f}" for v in b.box]
        values = [v.rstrip("0").rstrip(".") for v in values]
        if own:
            writer.writerow([int(b.track_id), b.category, *values])
        else:
            writer.writerow([k, b.category, *values, b.track_id])
    return out.getvalue()


def write_first_boxes(path: str | Path, boxes: list[FirstBox], decimals: int = DECIMALS) -> Path:
    """Write the CSV of ``boxes`` to ``path`` (atomically; its folder is made)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = first_boxes_csv(boxes, decimals).encode()
    atomic_write(path, lambda f: f.write(text))
    return path


def scan_file(dataset, first: FirstBox) -> Path | None:
    """The scan file of the frame (KITTI layout, nuScenes), None where the reader has none
    (Waymo keeps a segment's scans in one file)."""
    t = first.tracklet
    if hasattr(dataset, "scan_path") and "sample_data_tokens" in t.meta:
        return Path(dataset.scan_path(t.meta["sample_data_tokens"][first.index]))
    if hasattr(dataset, "scan_path") and getattr(dataset, "name", "") == "kitti":
        return Path(dataset.scan_path(t.scene, t.frames[first.index]))
    return None


__all__ = [
    "FIRST_BOXES_COLUMNS",
    "FirstBox",
    "count_points",
    "dataset_scenes",
    "first_boxes_csv",
    "frame_boxes",
    "scan_file",
    "write_first_boxes",
]
