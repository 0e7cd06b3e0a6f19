"""Car and van bodies built from oriented boxes, shaped like real ones as a LiDAR sees them.

Real car points differ from a union of axis-aligned boxes in ways a tracker learns from
(measured on real scans, issue #18): the body starts 5-9 % of the box height above the
ground (a dark gap under the sills, black tyres that return little), the ends are rounded
in plan and sloped in profile (bumper, bonnet, windscreen, rear window, boot), so few points
lie in the last 10 % of the length; windows are see-through, showing seats; and the label box
is a few centimetres to a decimetre larger than the car on every side.

Everything is in the object's canonical frame (x forward = length, y left = width, z up,
origin = centre of the label box, metres). ``style`` holds the per-object shape ratios drawn
by :func:`vehicle_style`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import rotation_z

GLASS_ALBEDO = 0.05
TYRE_ALBEDO = 0.03  # black rubber: below the sensor's dark-surface threshold, mostly dropped
SEAT_ALBEDO = 0.12


def rot_y(angle: float) -> np.ndarray:
    """Rotation about +y (pitch, radians); positive tips +x towards -z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def vehicle_style(cls: str, rng: np.random.Generator) -> dict:
    """Shape and paint of one car or van: body type, margins to the label box (m), clearance,
    belt line and cabin ratios (fractions of the height / length)."""
    paint = float(rng.choice([0.08, 0.15, 0.3, 0.45, 0.6]) * rng.uniform(0.8, 1.2))
    if cls == "Van":
        body = "van"
    else:
        body = str(rng.choice(["sedan", "hatch", "suv"], p=[0.5, 0.3, 0.2]))
    return {
        "paint": paint,
        "body": body,
        "margin_x": float(rng.uniform(0.03, 0.18)),  # m, label box beyond each end
        "margin_y": float(rng.uniform(0.02, 0.12)),  # m, per side (mirrors, labelling slack)
        "margin_z": float(rng.uniform(0.0, 0.06)),  # m, above the roof
        "clearance": float(rng.uniform(0.10, 0.16)),  # body bottom, fraction of h
        "belt": float(rng.uniform(0.55, 0.64) if body != "van" else rng.uniform(0.45, 0.55)),
        "nose": float(rng.uniform(0.10, 0.16) if body != "van" else rng.uniform(0.04, 0.08)),
        "tail": float(rng.uniform(0.07, 0.12) if body != "van" else rng.uniform(0.02, 0.04)),
        "cabin": float(rng.uniform(0.42, 0.52) if body in ("sedan", "hatch") else 0.6),
        "glass_porosity": float(rng.uniform(0.55, 0.85)),
        "offset_x": float(rng.normal(0.0, 0.03)),  # m, the car's centre in its label box
    }


class _Body:
    """Collects the parts of one vehicle (a thin wrapper around a ``PartList``)."""

    def __init__(self, parts, paint: float) -> None:
        self.parts = parts
        self.paint = paint

    def block(self, x0, x1, width, z0, z1, albedo=None, porosity=0.0, y=0.0, yaw=0.0) -> None:
        """An upright box spanning x in [x0, x1], z in [z0, z1] (m)."""
        if x1 - x0 < 1e-3 or z1 - z0 < 1e-3:
            return
        rot = None if yaw == 0.0 else rotation_z(yaw)
        self.parts.add(
            (0.5 * (x0 + x1), y, 0.5 * (z0 + z1)),
            (x1 - x0, width, z1 - z0),
            self.paint if albedo is None else albedo,
            rot,
            porosity,
        )

    def panel(self, a, b, width, thick=0.05, albedo=None, porosity=0.0, y=0.0) -> None:
        """A thin sloped panel from (x, z) point ``a`` to ``b`` (m), ``width`` across."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        d = b - a
        length = float(np.hypot(*d))
        if length < 1e-3:
            return
        pitch = -float(np.arctan2(d[1], d[0]))
        centre = 0.5 * (a + b)
        self.parts.add(
            (centre[0], y, centre[1]),
            (length, width, thick),
            self.paint if albedo is None else albedo,
            rot_y(pitch),
            porosity,
        )


@dataclass(frozen=True)
class _Outline:
    """The numbers a vehicle's parts are placed by (metres, canonical frame; fractions of the
    label height ``h`` / car ``length`` already applied)."""

    van: bool
    body_type: str
    paint: float
    h: float
    length: float  # the car itself, inside its label box
    width: float
    cx: float  # the car's centre x in its label box
    ground: float
    top: float
    front: float
    rear: float
    r_wheel: float
    sill: float
    belt: float
    nose: float
    tail: float
    glass: float  # porosity of the glass


def _outline(cls: str, size, style: dict) -> _Outline:
    """Margins, ends, sill and belt line of a car or van of label size (w, l, h) m."""
    w, l, h = (float(v) for v in size)
    van = cls == "Van"
    mx = min(float(style.get("margin_x", 0.08)), 0.08 * l)
    my = min(float(style.get("margin_y", 0.06)), 0.1 * w)
    mz = min(float(style.get("margin_z", 0.03)), 0.05 * h)
    length, width = l - 2 * mx, w - 2 * my
    cx = float(np.clip(style.get("offset_x", 0.0), -mx, mx))
    ground = -h / 2.0
    return _Outline(
        van=van,
        body_type=style.get("body", "van" if van else "sedan"),
        paint=float(style.get("paint", 0.35)),
        h=h,
        length=length,
        width=width,
        cx=cx,
        ground=ground,
        top=h / 2.0 - mz,
        front=cx + length / 2,
        rear=cx - length / 2,
        r_wheel=min(0.36 if van else 0.33, 0.22 * h),
        sill=ground + style.get("clearance", 0.13) * h,
        belt=ground + style.get("belt", 0.5 if van else 0.6) * h,
        nose=style.get("nose", 0.06 if van else 0.13) * length,
        tail=style.get("tail", 0.03 if van else 0.09) * length,
        glass=float(style.get("glass_porosity", 0.7)),
    )


def _add_wheels(body: _Body, o: _Outline) -> None:
    """Black tyres under the wheel arches."""
    x_wheel = o.length / 2 - max(0.17 * o.length, o.r_wheel + 0.3)
    for sx in (-1, 1):
        for sy in (-1, 1):
            body.block(
                o.cx + sx * x_wheel - o.r_wheel,
                o.cx + sx * x_wheel + o.r_wheel,
                0.2,
                o.ground,
                o.ground + 2 * o.r_wheel,
                TYRE_ALBEDO,
                y=sy * (o.width / 2 - 0.12),
            )


def _add_lower_body(body: _Body, o: _Outline) -> float:
    """The lower body between the ends (full width, sills above the ground) and the ends,
    rounded in plan: a wide step, then a narrower bumper -> the bumpers' top z (m)."""
    front, rear, nose, tail, sill, belt, h = o.front, o.rear, o.nose, o.tail, o.sill, o.belt, o.h
    body.block(rear + tail, front - nose, o.width, sill, belt)
    bumper_top = sill + 0.55 * (belt - sill)
    for x_in, x_out, frac, z_hi in (
        (front - nose, front - 0.45 * nose, 0.96, belt - 0.03 * h),
        (front - 0.45 * nose, front, 0.8, bumper_top),
        (rear + 0.5 * tail, rear + tail, 0.95, belt - 0.02 * h),
        (rear, rear + 0.5 * tail, 0.82, bumper_top + 0.08 * h),
    ):
        lo, hi = min(x_in, x_out), max(x_in, x_out)
        body.block(lo, hi, frac * o.width, sill + 0.03 * h, z_hi)
    return bumper_top


def _cabin(o: _Outline, style: dict) -> tuple[float, float, float]:
    """(length, rear x, front x) of the cabin (m) by body type."""
    length = o.length
    cabin_len = style.get("cabin", 0.6 if o.van else 0.47) * length
    if o.van or o.body_type == "suv":
        cabin_rear = o.rear + 0.04 * length
    else:
        cabin_rear = o.cx - 0.3 * length if o.body_type == "sedan" else o.rear + 0.08 * length
    cabin_front = min(cabin_rear + cabin_len, o.front - 0.5 * o.nose)
    if o.body_type == "suv":
        cabin_front = min(cabin_rear + 0.62 * length, o.front - o.nose)
    return cabin_len, cabin_rear, cabin_front


def _add_glass_house(body: _Body, o: _Outline, cabin_rear: float, cabin_front: float) -> None:
    """Windscreen and rear window sloped, side glass see-through, opaque roof."""
    length, width, top, belt, glass = o.length, o.width, o.top, o.belt, o.glass
    roof_w = 0.82 * width
    rake = 0.1 * length if not o.van else 0.04 * length
    roof_front, roof_rear = cabin_front - rake, cabin_rear + (0.06 if o.van else 0.1) * length
    if o.body_type in ("suv", "van"):
        roof_rear = cabin_rear + 0.02 * length
    body.panel((cabin_front, belt), (roof_front, top - 0.03), roof_w, 0.04, GLASS_ALBEDO, glass)
    rear_albedo, rear_porosity = (o.paint, 0.2) if o.van else (GLASS_ALBEDO, glass)
    body.panel(
        (roof_rear, top - 0.03), (cabin_rear, belt), roof_w, 0.04, rear_albedo, rear_porosity
    )
    body.block(roof_rear, roof_front, roof_w, top - 0.06, top)
    side_albedo, side_porosity = (o.paint, 0.1) if o.van else (GLASS_ALBEDO, glass)
    for sy in (-1, 1):
        body.block(
            roof_rear,
            roof_front,
            0.04,
            belt,
            top - 0.06,
            side_albedo,
            side_porosity,
            y=sy * (0.44 * width),
        )


def vehicle_parts(parts, cls: str, size, style: dict) -> None:
    """Add a car or van of label size ``size`` = (w, l, h) m to ``parts``: wheels, lower body
    and ends, bonnet, glass house, a sedan's boot deck, seats (in this order)."""
    style = style or {}
    o = _outline(cls, size, style)
    body = _Body(parts, o.paint)
    _add_wheels(body, o)
    bumper_top = _add_lower_body(body, o)
    cabin_len, cabin_rear, cabin_front = _cabin(o, style)
    # bonnet: slopes down from the windscreen's foot to the nose
    bonnet_foot = (o.front - 0.3 * o.nose, bumper_top + 0.04 * o.h)
    body.panel(bonnet_foot, (cabin_front, o.belt), 0.92 * o.width)
    _add_glass_house(body, o, cabin_rear, cabin_front)
    # the boot deck of a sedan, between the rear window and the tail
    if o.body_type == "sedan":
        boot_end = (o.rear + 0.5 * o.tail, o.belt - 0.04 * o.h)
        body.panel((cabin_rear, o.belt), boot_end, 0.92 * o.width)
    # seats and headrests behind the glass
    for seat_x in (cabin_front - 0.3 * cabin_len, cabin_front - 0.72 * cabin_len):
        seat_lo, seat_hi = o.belt - 0.2 * o.h, o.belt + 0.18 * o.h
        body.block(seat_x - 0.2, seat_x + 0.15, 0.75 * o.width, seat_lo, seat_hi, SEAT_ALBEDO)
