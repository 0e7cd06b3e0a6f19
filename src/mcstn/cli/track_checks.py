"""The checks ``mcstn track`` makes of the first boxes before tracking: the mistakes that
track silently, each named with its likely cause and the fix. A box that cannot be meant (a
car wider than long, a pedestrian longer than 1.5 m, a yaw beyond ±2π) is an error that
``--force`` turns into a warning; a box whose height looks off by half its height (a
bottom-centre z, from the scan's points) is a warning."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.cli.track_targets import Target
from mcstn.geometry import points_to_box_frame

LONG_CLASSES = ("Car", "Van")  # longer than wide, always
PEDESTRIAN_MAX_M = 1.5  # a pedestrian's box longer or wider than this is another order
RING_M = 1.0  # the ground is read in a ring this wide around the box's footprint
GROUND_PERCENTILE = 20  # ... as this percentile of the ring's heights
MIN_RING_POINTS = 20
HEIGHT_TOLERANCE = 0.25  # of h: how close the ground must be to where a wrong z puts it


@dataclass
class Finding:
    """One problem of one object's first box: the message and whether it is an error (unless
    ``--force``) or a warning."""

    message: str
    error: bool


def box_findings(target: Target) -> list[Finding]:
    """What the box's numbers alone say: sizes in another order, yaw in degrees."""
    x, y, z, w, length, h, yaw = (float(v) for v in target.box)
    found = []
    sizes = f"{w:g},{length:g},{h:g}"
    if target.category in LONG_CLASSES and w > length:
        turned = _radians(yaw) if abs(yaw) > 2 * np.pi else yaw
        fixed = f"{x:g},{y:g},{z:g},{length:g},{w:g},{h:g},{turned:.4g}"
        found.append(
            Finding(
                f"{target.label} is wider than long (w {w:g} m > l {length:g} m): sizes in l,w,h "
                f"order? The box is x,y,z,w,l,h,yaw (a car is about w 1.8, l 4.4); with w and l "
                f"swapped: {fixed}",
                error=True,
            )
        )
    if target.category == "Pedestrian" and max(w, length) > PEDESTRIAN_MAX_M:
        found.append(
            Finding(
                f"{target.label} is {max(w, length):g} m {'long' if length >= w else 'wide'} "
                f"(w,l,h {sizes}): sizes in another order (h,w,l as in KITTI's label files)? A "
                f"pedestrian is about w 0.6, l 0.8, h 1.7 (x,y,z,w,l,h,yaw)",
                error=True,
            )
        )
    if abs(yaw) > 2 * np.pi:
        radians = _radians(yaw)
        found.append(
            Finding(
                f"{target.label} has yaw {yaw:g}, beyond ±2π: degrees? yaw is in radians (as "
                f"radians, {yaw:g} degrees is {radians:.3f})",
                error=True,
            )
        )
    return found


def _radians(degrees: float) -> float:
    """``degrees`` in radians, in (-π, π]."""
    return float(np.arctan2(np.sin(np.radians(degrees)), np.cos(np.radians(degrees))))


def height_offset(points: np.ndarray, box: np.ndarray) -> float | None:
    """The box's height error in units of h/2 where the scan shows one: +1 when z is the
    box's bottom (the road at the box's middle height and the object reaching above its top:
    the centre is z + h/2), -1 when z is half a height too high (the road half a height below
    its bottom and the object in its lower half), None otherwise or when the scan does not
    tell. The road is read around the box's footprint, the object inside it."""
    box = np.asarray(box, dtype=np.float64)
    w, length, h = box[3:6]
    xyz = np.asarray(points, dtype=np.float64)[:, :3]
    near = np.abs(xyz[:, 2] - box[2]) < 2 * h
    near &= np.hypot(xyz[:, 0] - box[0], xyz[:, 1] - box[1]) < np.hypot(w, length) / 2 + RING_M
    local = points_to_box_frame(xyz[near], box)
    ax, ay = np.abs(local[:, 0]), np.abs(local[:, 1])
    inside = (ax < length / 2) & (ay < w / 2)
    ring = (ax < length / 2 + RING_M) & (ay < w / 2 + RING_M) & ~inside
    if ring.sum() < MIN_RING_POINTS:
        return None
    ground = float(np.percentile(local[ring, 2], GROUND_PERCENTILE))  # height from the centre
    heights = local[inside, 2]
    body = heights[(heights > ground + 0.2) & (heights < ground + 1.5 * h)]
    if len(body) < 5:
        return None
    tolerance = HEIGHT_TOLERANCE * h
    if abs(ground) < tolerance and np.mean(body > h / 2) >= 0.2:
        return 1.0
    if abs(ground + h) < tolerance and np.mean(body < 0) >= 0.8:
        return -1.0
    return None


def scan_findings(points: np.ndarray, target: Target) -> list[Finding]:
    """What the first scan says of the box: its z off by half its height."""
    offset = height_offset(points, target.box)
    if offset is None:
        return []
    z, h = float(target.box[2]), float(target.box[5])
    if offset > 0:
        message = (
            f"{target.label}: the road lies at the box's middle height and the object's points "
            f"reach above its top: z {z:g} looks like the box's bottom (KITTI's labels store "
            f"the bottom centre). x,y,z is the geometric centre: z + h/2 = {z + h / 2:.3f}"
        )
    else:
        message = (
            f"{target.label}: the object's points sit in the box's lower half and the road lies "
            f"half a height below its bottom: z {z:g} is h/2 too high (h/2 added twice?); "
            f"try z - h/2 = {z - h / 2:.3f}"
        )
    return [Finding(message, error=False)]
