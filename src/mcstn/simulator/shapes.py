"""Object and scene primitives built from oriented boxes.

Object parts are given in the object's canonical frame (x forward = length, y left = width,
z up, origin = geometric centre of the label box, metres) and always lie inside the label box
``(w, l, h)``. Static scene pieces (buildings, poles, trees, ...) are built in the world frame.
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import rotation_z
from mcstn.simulator.primitives import Primitives
from mcstn.simulator.vehicles import rot_y, vehicle_parts

CLASSES = ("Car", "Van", "Pedestrian", "Cyclist")

# KITTI-like size statistics: (mean, std, lo, hi) for w, l, h (metres)
SIZE_STATS = {
    "Car": ((1.62, 0.1, 1.4, 1.95), (3.9, 0.4, 3.2, 4.9), (1.52, 0.1, 1.3, 1.8)),
    "Van": ((1.9, 0.1, 1.7, 2.2), (5.0, 0.5, 4.2, 6.0), (2.2, 0.15, 1.9, 2.6)),
    "Pedestrian": ((0.6, 0.08, 0.45, 0.8), (0.8, 0.12, 0.55, 1.05), (1.75, 0.1, 1.5, 1.98)),
    "Cyclist": ((0.6, 0.06, 0.5, 0.8), (1.75, 0.1, 1.55, 1.95), (1.75, 0.08, 1.55, 1.95)),
}


def sample_size(cls: str, rng: np.random.Generator) -> np.ndarray:
    """A (w, l, h) size in metres drawn from the class's KITTI-like distribution."""
    out = []
    for mean, std, lo, hi in SIZE_STATS[cls]:
        out.append(float(np.clip(rng.normal(mean, std), lo, hi)))
    return np.array(out)


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


class PartList:
    """Accumulates box parts: centre (3), half sizes (3), rotation (3, 3), albedo, porosity."""

    def __init__(self) -> None:
        self.c: list = []
        self.h: list = []
        self.r: list = []
        self.a: list = []
        self.p: list = []

    def add(self, centre, size, albedo, rot=None, porosity=0.0) -> None:
        self.c.append(np.asarray(centre, dtype=np.float64))
        self.h.append(np.asarray(size, dtype=np.float64) / 2.0)
        self.r.append(np.eye(3) if rot is None else np.asarray(rot, dtype=np.float64))
        self.a.append(float(albedo))
        self.p.append(float(porosity))

    def add_limb(self, top, length, width, depth, swing, albedo, axis="y") -> None:
        """A limb hanging from joint ``top`` (3,), swung by ``swing`` radians about the body's
        y axis (sagittal plane)."""
        rot = rot_y(swing) if axis == "y" else rot_x(swing)
        centre = np.asarray(top) + rot @ np.array([0.0, 0.0, -length / 2.0])
        self.add(centre, (depth, width, length), albedo, rot)

    def build(self, owner: int = -1) -> Primitives:
        if not self.c:
            return Primitives.empty()
        n = len(self.c)
        return Primitives(
            np.stack(self.c),
            np.stack(self.h),
            np.stack(self.r),
            np.array(self.a),
            np.array(self.p),
            np.full(n, owner, dtype=np.int64),
        )


def object_parts(
    cls: str, size, phase: float = 0.0, style: dict | None = None, speed: float = 1.2
) -> Primitives:
    """Parts of an object of class ``cls`` with label size ``size`` = (w, l, h) m, in its
    canonical frame. ``phase`` (radians) drives the gait of pedestrians and the pedalling of
    cyclists (``speed`` m/s scales the stride: legs together when standing); ``style`` holds
    colours (``paint`` albedo) and per-object shape ratios."""
    w, l, h = (float(v) for v in size)
    style = style or {}
    parts = PartList()
    if cls in ("Car", "Van"):
        vehicle_parts(parts, cls, (w, l, h), style)
    elif cls == "Pedestrian":
        _pedestrian_parts(parts, (w, l, h), phase, style, speed)
    elif cls == "Cyclist":
        _cyclist_parts(parts, (w, l, h), phase, style)
    else:
        raise ValueError(f"no shape for class {cls!r}")
    # a few cm of slack on the sides and top (like KITTI's boxes: range noise stays inside)
    inset = np.array([0.04, 0.04, 0.03]) if cls in ("Car", "Van") else np.array([0.03, 0.03, 0.02])
    half_box = np.array([l, w, h]) / 2.0 - inset
    prims = clip_to_box(parts.build(), half_box)
    prims.centres[:, 2] -= inset[2]  # keep the wheels / feet on the ground
    return prims


def _pedestrian_parts(parts: PartList, size, phase: float, style: dict, speed: float) -> None:
    """Legs swinging with ``phase`` (amplitude scaled by ``speed`` m/s), torso, head and arms of
    a pedestrian of label size ``size`` = (w, l, h) m, canonical frame."""
    w, l, h = size
    z0 = -h / 2.0  # ground level in the canonical frame
    skin, cloth, trousers = 0.3, style.get("paint", 0.25), style.get("trousers", 0.15)
    leg_len = 0.47 * h
    hip = np.array([0.0, 0.0, z0 + leg_len])
    amp = style.get("stride", 0.45) * min(1.0, max(speed, 0.0) / 1.0)  # radians
    swing = amp * np.sin(phase)
    max_swing = np.arcsin(min(0.95, (l / 2 - 0.09) / leg_len))
    swing = float(np.clip(swing, -max_swing, max_swing))
    leg_w = min(0.15, w / 4)
    for sy, sgn in ((0.1, 1.0), (-0.1, -1.0)):
        parts.add_limb(hip + (0.0, sy * w / 0.6, 0.0), leg_len, leg_w, 0.15, sgn * swing, trousers)
    torso_lo, torso_hi = z0 + leg_len, z0 + 0.82 * h
    torso_w = min(0.4, w - 2 * 0.09)
    parts.add((0.0, 0.0, 0.5 * (torso_lo + torso_hi)), (0.24, torso_w, torso_hi - torso_lo), cloth)
    head = 0.2 if h > 1.6 else 0.17
    parts.add((0.02, 0.0, h / 2 - head / 2), (head, head * 0.8, h - 0.82 * h), skin)
    shoulder = z0 + 0.8 * h
    arm_len = 0.34 * h
    arm_y = torso_w / 2 + 0.045
    arm_swing = float(np.clip(0.6 * swing, -0.5, 0.5))
    for sy, sgn in ((arm_y, -1.0), (-arm_y, 1.0)):
        parts.add_limb((0.0, sy, shoulder), arm_len, 0.08, 0.09, sgn * arm_swing, cloth)


def _cyclist_parts(parts: PartList, size, phase: float, style: dict) -> None:
    """Bike (wheels, frame, seat post, handlebar) and a rider pedalling with ``phase``,
    leaning forward, of label size ``size`` = (w, l, h) m, canonical frame."""
    w, l, h = size
    z0 = -h / 2.0  # ground level in the canonical frame
    frame_a, rider = style.get("paint", 0.3), style.get("trousers", 0.2)
    r_wheel = min(0.34, 0.2 * h)
    x_wheel = l / 2 - r_wheel
    for sx in (-1, 1):
        parts.add(
            (sx * x_wheel, 0.0, z0 + r_wheel),
            (2 * r_wheel, 0.05, 2 * r_wheel),
            0.08,
            porosity=0.35,
        )
    # frame tube and seat post
    parts.add((0.0, 0.0, z0 + 1.2 * r_wheel), (2 * x_wheel - 0.25, 0.06, 0.08), frame_a)
    seat_z = z0 + 0.5 * h
    parts.add(
        (-0.25 * x_wheel, 0.0, z0 + 0.5 * (1.2 * r_wheel + 0.5 * h)),
        (0.05, 0.05, seat_z - z0 - 1.2 * r_wheel),
        frame_a,
    )
    # handlebar
    parts.add((0.75 * x_wheel, 0.0, z0 + 0.58 * h), (0.06, w * 0.9, 0.05), 0.1)
    # rider: legs pedalling, torso leaning forward, head, arms to the bar
    crank = np.array([0.05 * x_wheel, 0.0, z0 + 1.2 * r_wheel])
    hip = np.array([-0.25 * x_wheel, 0.0, seat_z + 0.03])
    for sy, ph in ((0.12, phase), (-0.12, phase + np.pi)):
        foot = crank + np.array([0.17 * np.cos(ph), sy, 0.17 * np.sin(ph)])
        vec = foot - np.array([hip[0], sy, hip[2]])
        length = float(np.linalg.norm(vec))
        ang = float(np.arctan2(vec[0], -vec[2]))
        parts.add_limb((hip[0], sy, hip[2]), length, 0.13, 0.14, -ang, rider)
    lean = 0.45
    head = 0.2
    torso_len = (h / 2 - head - 0.02 - hip[2]) / np.cos(lean)
    top = hip + rot_y(lean) @ np.array([0.0, 0.0, torso_len])
    torso_c = 0.5 * (hip + top)
    parts.add(
        torso_c,
        (0.22, min(0.38, w - 0.1), torso_len),
        style.get("jacket", 0.3),
        rot=rot_y(lean),
    )
    parts.add((top[0] + 0.05, 0.0, h / 2 - head / 2), (head, head * 0.85, head), 0.3)
    for sy in (0.17, -0.17):
        shoulder = top + np.array([0.0, sy, -0.04])
        bar = np.array([0.75 * x_wheel, sy * 0.9, z0 + 0.58 * h])
        vec = bar - shoulder
        length = float(np.linalg.norm(vec))
        ang = float(np.arctan2(vec[0], -vec[2]))
        parts.add_limb(shoulder, length, 0.07, 0.07, -ang, 0.3)


def clip_to_box(prims: Primitives, half_box: np.ndarray) -> Primitives:
    """Shrink parts (about their centres) whose corners leave the label box ``half_box``
    (half l, w, h in canonical x, y, z) so that every part lies inside it."""
    if not len(prims):
        return prims
    half = prims.half.copy()
    centres = prims.centres.copy()
    for _ in range(3):
        ext = np.einsum("mij,mj->mi", np.abs(prims.rot), half)  # half extent along frame axes
        over_hi = centres + ext - half_box
        over_lo = -half_box - (centres - ext)
        over = np.maximum(over_hi, 0) + np.maximum(over_lo, 0)
        if not np.any(over > 1e-9):
            break
        # move inward first, then shrink whatever still sticks out
        centres = centres - np.maximum(over_hi, 0) + np.maximum(over_lo, 0)
        ext_new = np.minimum(ext, half_box - np.abs(centres))
        ext_new = np.maximum(ext_new, 1e-3)
        scale = np.min(np.where(ext > 1e-9, ext_new / np.maximum(ext, 1e-9), 1.0), 1)
        half = half * np.minimum(scale, 1.0)[:, None]
    return Primitives(centres, half, prims.rot, prims.albedo, prims.porosity, prims.owner)


def place(prims: Primitives, box: np.ndarray, owner: int) -> Primitives:
    """Parts from the canonical frame of ``box`` (7,) to the box's frame, owned by ``owner``."""
    rot = rotation_z(float(box[6]))
    out = prims.transformed(rot, np.asarray(box[:3], dtype=np.float64))
    out.owner = np.full(len(out), owner, dtype=np.int64)
    return out


# ---------------------------------------------------------------------- static scene pieces
def building(parts: PartList, x, y, yaw, length, depth, height, ground_z, albedo) -> None:
    """A building block (with a darker window band and a roof edge)."""
    rot = rotation_z(yaw)
    parts.add((x, y, ground_z + height / 2 - 0.3), (length, depth, height + 0.6), albedo, rot)


def wall(parts: PartList, x, y, yaw, length, thickness, height, ground_z, albedo) -> None:
    rot = rotation_z(yaw)
    parts.add((x, y, ground_z + height / 2 - 0.2), (length, thickness, height + 0.4), albedo, rot)


def pole(
    parts: PartList, x, y, ground_z, height, radius, albedo, lamp: float = 0.0, yaw=0.0
) -> None:
    """A pole as an octagonal prism (two boxes 45 deg apart); ``lamp`` > 0 adds an arm of that
    length pointing along ``yaw``."""
    side = 2 * radius * 0.83
    for a in (0.0, np.pi / 4):
        parts.add(
            (x, y, ground_z + height / 2 - 0.2), (side, side, height + 0.4), albedo, rotation_z(a)
        )
    if lamp > 0:
        c, s = np.cos(yaw), np.sin(yaw)
        parts.add(
            (x + c * lamp / 2, y + s * lamp / 2, ground_z + height - 0.1),
            (lamp, 0.12, 0.12),
            albedo,
            rotation_z(yaw),
        )
        parts.add(
            (x + c * lamp, y + s * lamp, ground_z + height - 0.25),
            (0.6, 0.3, 0.2),
            0.5,
            rotation_z(yaw),
        )


def tree(parts: PartList, x, y, ground_z, rng: np.random.Generator) -> None:
    """Trunk (octagonal) plus a porous crown of a few rotated boxes."""
    trunk_h = rng.uniform(1.8, 3.2)
    r = rng.uniform(0.12, 0.25)
    pole(parts, x, y, ground_z, trunk_h + 0.5, r, 0.25)
    crown = rng.uniform(2.0, 4.5)
    for _ in range(3):
        dx, dy = rng.normal(0, crown * 0.12, 2)
        parts.add(
            (x + dx, y + dy, ground_z + trunk_h + crown * rng.uniform(0.35, 0.55)),
            (
                crown * rng.uniform(0.7, 1.0),
                crown * rng.uniform(0.7, 1.0),
                crown * rng.uniform(0.6, 0.9),
            ),
            rng.uniform(0.25, 0.45),
            rotation_z(rng.uniform(0, np.pi / 2)),
            porosity=0.55,
        )


def bush(parts: PartList, x, y, ground_z, rng: np.random.Generator, yaw=0.0) -> None:
    """Vegetation clutter: a low, porous hedge-like block with a jittered second block."""
    length, depth, height = rng.uniform(1.0, 5.0), rng.uniform(0.6, 1.5), rng.uniform(0.5, 1.4)
    parts.add(
        (x, y, ground_z + height / 2 - 0.1),
        (length, depth, height + 0.2),
        rng.uniform(0.25, 0.45),
        rotation_z(yaw),
        0.4,
    )
    parts.add(
        (x + rng.normal(0, 0.3), y + rng.normal(0, 0.2), ground_z + height * 0.6),
        (length * 0.7, depth * 0.8, height * 0.8),
        rng.uniform(0.25, 0.45),
        rotation_z(yaw + rng.normal(0, 0.2)),
        0.5,
    )
