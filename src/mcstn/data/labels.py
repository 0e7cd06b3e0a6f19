"""KITTI tracking label files (``label_02/SSSS.txt``).

One line: frame, track_id, type, truncated, occluded, alpha, 2D bbox (left, top, right,
bottom; pixels), dimensions (h, w, l; m), location (x, y, z; rect camera frame, bottom
centre, m), rotation_y (rad, about camera y), and optionally a score.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.files import read_text
from mcstn.errors import LabelError
from mcstn.geometry.boxes import box_corners, normalize_angle

KITTI_CLASSES = (
    "Car",
    "Van",
    "Truck",
    "Pedestrian",
    "Person_sitting",
    "Person",  # used by the tracking benchmark (e.g. sequence 0019), not the object one
    "Cyclist",
    "Tram",
    "Misc",
    "DontCare",
)
IMAGE_SIZE = (1242, 375)  # width, height (pixels) of KITTI camera 2 images


@dataclass
class KittiLabel:
    """One label line; ``dimensions`` (h, w, l) m, ``location`` rect camera bottom centre (m)."""

    frame: int
    track_id: int
    type: str
    truncated: float
    occluded: int
    alpha: float
    bbox: tuple[float, float, float, float]
    dimensions: tuple[float, float, float]
    location: tuple[float, float, float]
    rotation_y: float
    score: float | None = None

    def to_box(self, calib: KittiCalibration, legacy: bool = False) -> np.ndarray:
        """This label as a box (7,) in the velodyne frame."""
        return calib.labels_to_boxes(
            [self.location], [self.dimensions], [self.rotation_y], legacy=legacy
        )[0]


def _fmt(v: float) -> str:
    return f"{v:.12g}"


def format_label(label: KittiLabel) -> str:
    """One label line (no newline); floats carry 12 significant digits."""
    fields = [str(int(label.frame)), str(int(label.track_id)), label.type]
    fields += [_fmt(label.truncated), str(int(label.occluded)), _fmt(label.alpha)]
    fields += [_fmt(v) for v in (*label.bbox, *label.dimensions, *label.location)]
    fields.append(_fmt(label.rotation_y))
    if label.score is not None:
        fields.append(_fmt(label.score))
    return " ".join(fields)


def parse_label_line(line: str, where: str = "<line>") -> KittiLabel:
    """Parse one label line; ``where`` (e.g. ``file:line``) prefixes every error message."""
    tokens = line.split()
    if len(tokens) not in (17, 18):
        raise LabelError(f"{where}: expected 17 or 18 columns, got {len(tokens)}")
    type_ = tokens[2]
    if type_ not in KITTI_CLASSES:
        raise LabelError(f"{where}: unknown class {type_!r} (known: {', '.join(KITTI_CLASSES)})")
    try:
        frame, track_id, occluded = int(tokens[0]), int(tokens[1]), int(float(tokens[4]))
        nums = [float(t) for t in tokens[3:4] + tokens[5:]]
    except (ValueError, OverflowError):
        raise LabelError(f"{where}: non-numeric field in {line.strip()!r}") from None
    if not all(math.isfinite(v) for v in nums):
        raise LabelError(f"{where}: non-finite field in {line.strip()!r}")
    if frame < 0:
        raise LabelError(f"{where}: negative frame index {frame}")
    truncated, alpha = nums[0], nums[1]
    bbox, dims, loc = tuple(nums[2:6]), tuple(nums[6:9]), tuple(nums[9:12])
    rotation_y = nums[12]
    score = nums[13] if len(nums) == 14 else None
    if type_ != "DontCare" and min(dims) <= 0:
        raise LabelError(f"{where}: dimensions (h, w, l) must be positive, got {dims}")
    if not -math.pi <= rotation_y <= math.pi:
        rotation_y = float(normalize_angle(rotation_y))
    return KittiLabel(
        frame, track_id, type_, truncated, occluded, alpha, bbox, dims, loc, rotation_y, score
    )


def read_labels(path: str | Path, keep_dontcare: bool = False) -> list[KittiLabel]:
    """Read a label file; ``DontCare`` lines (sizes -1) are skipped unless ``keep_dontcare``.
    Errors (:class:`LabelError`) name the file and the line number."""
    path = Path(path)
    text = read_text(path, LabelError, "label file")
    labels = []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        label = parse_label_line(line, f"{path}:{lineno}")
        if label.type == "DontCare" and not keep_dontcare:
            continue
        labels.append(label)
    return labels


def write_labels(path: str | Path, labels: Iterable[KittiLabel]) -> None:
    """Write labels, one line each (precise enough that boxes round-trip to 1e-6)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [format_label(label) for label in labels]
    path.write_text("".join(line + "\n" for line in lines))


def labels_to_boxes(
    labels: Iterable[KittiLabel], calib: KittiCalibration, legacy: bool = False
) -> np.ndarray:
    """Boxes (N, 7) in the velodyne frame of the given labels."""
    labels = list(labels)
    if not labels:
        return np.zeros((0, 7))
    return calib.labels_to_boxes(
        [lb.location for lb in labels],
        [lb.dimensions for lb in labels],
        [lb.rotation_y for lb in labels],
        legacy=legacy,
    )


def label_from_box(
    box: np.ndarray,
    calib: KittiCalibration,
    frame: int,
    track_id: int,
    type: str,
    legacy: bool = False,
    truncated: float = 0.0,
    occluded: int = 0,
    score: float | None = None,
    image_size: tuple[int, int] = IMAGE_SIZE,
) -> KittiLabel:
    """A label for a velodyne-frame box (7,): geometry by :meth:`KittiCalibration.boxes_to_labels`,
    ``alpha`` = rotation_y - atan2(x, z), ``bbox`` = the corners projected by ``P2`` and clipped
    to the image (all -1 when the box is behind the camera)."""
    if type not in KITTI_CLASSES:
        raise LabelError(f"unknown class {type!r}")
    loc, dims, ry = calib.boxes_to_labels(np.asarray(box, dtype=np.float64)[None], legacy=legacy)
    loc, dims, ry = loc[0], dims[0], float(ry[0])
    alpha = float(normalize_angle(ry - math.atan2(loc[0], loc[2])))
    corners = calib.velo_to_rect(box_corners(np.asarray(box, dtype=np.float64)), legacy=legacy)
    bbox = (-1.0, -1.0, -1.0, -1.0)
    if np.all(corners[:, 2] > 0.1):
        hom = np.concatenate([corners, np.ones((8, 1))], 1) @ calib.P["P2"].T
        uv = hom[:, :2] / hom[:, 2:3]
        left, top = np.clip(uv.min(0), 0, [image_size[0] - 1, image_size[1] - 1])
        right, bottom = np.clip(uv.max(0), 0, [image_size[0] - 1, image_size[1] - 1])
        bbox = (float(left), float(top), float(right), float(bottom))
    return KittiLabel(
        frame=int(frame),
        track_id=int(track_id),
        type=type,
        truncated=float(truncated),
        occluded=int(occluded),
        alpha=alpha,
        bbox=bbox,
        dimensions=tuple(float(v) for v in dims),
        location=tuple(float(v) for v in loc),
        rotation_y=ry,
        score=score,
    )
