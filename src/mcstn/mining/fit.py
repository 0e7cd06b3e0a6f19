"""One box per cluster, fitted on the points of all its scans together, and the tests that
tell a parked car or van from a wall, a hedge, a bush or a pole.

Frame: scan 0's sensor frame (metres, radians). Boxes are the project's one box type
(x, y, z, w, l, h, yaw; geometric centre, l along the heading), from :mod:`mcstn.geometry`.
The heading of a still object is unknown up to 180 degrees: the fitted yaw lies in
[-pi/2, pi/2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcstn.geometry.boxes import points_to_box_frame

YAW_STEPS_DEG = (1.0, 0.1)  # coarse search over 90 degrees, then a fine one around the best
QUANTILE = 0.005  # robust extent: the share of points left out on each side
FIT_POINTS = 4000  # points used by the yaw search (evenly drawn)
GAP_PER_M = 0.01  # m per m of range: the height gap that ends an object's top (beam spacing)
SLICE = 0.2  # m, slices of the robust rectangle (:func:`slice_bounds`)
SLICE_SHARE = 0.8  # its sides: this quantile of the slices' extremes


@dataclass(frozen=True)
class ShapeLimits:
    """What a parked car or van looks like (metres): final box sizes, the observed length,
    the share ``min_fill`` of the box's bird's-eye cells (0.2 m) holding points, and the
    fewest points ``min_points`` of all scans together."""

    length: tuple[float, float] = (3.0, 6.5)
    width: tuple[float, float] = (1.35, 2.5)
    height: tuple[float, float] = (1.1, 2.8)
    min_observed_length: float = 2.3
    min_fill: float = 0.25
    min_observed_width: float = 0.9
    face_margin: float = 0.05  # m, a label box's faces lie this far out of the points
    bottom_gap: float = 0.0  # m, a label box starts this far above the road (design §4.11)
    body: tuple[float, float] = (0.8, 1.6)  # m above the ground: a vehicle's body ...
    min_body: float = 0.2  # ... fills at least this share of its bird's-eye cells
    low_body: float = 0.7  # m above the ground: a vehicle's doors and bumpers are below ...
    min_low: float = 0.12  # ... with at least this share of its points (not a tree's crown)
    min_points: int = 200
    prior_width: float = 1.65  # a box seen from one side only is widened to this, away from it
    prior_length: float = 3.8  # a box whose ends are hidden is lengthened to this


@dataclass
class Fit:
    """A fitted box (7,) in scan 0's frame and what the tests measured; ``reason`` is None
    for a kept box, otherwise the first test it failed."""

    box: np.ndarray
    observed: tuple[float, float]  # observed (length, width) m before completion
    fill: float
    points: int
    reason: str | None = None
    extra: dict = field(default_factory=dict)


def _extent_area(xy: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Area (K,) m^2 of the robust rectangle of points (M, 2) aligned with each angle (K,)."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    u = c * xy[None, :, 0] + s * xy[None, :, 1]
    v = -s * xy[None, :, 0] + c * xy[None, :, 1]
    qu = np.quantile(u, [QUANTILE, 1 - QUANTILE], axis=1)
    qv = np.quantile(v, [QUANTILE, 1 - QUANTILE], axis=1)
    return (qu[1] - qu[0]) * (qv[1] - qv[0])


def slice_bounds(
    u: np.ndarray, v: np.ndarray, step: float = SLICE, share: float = SLICE_SHARE
) -> tuple[np.ndarray, np.ndarray]:
    """Robust bounds (lo (K,), hi (K,)) of ``v`` (K, M) across ``step`` m slices of ``u``
    (K, M): the ``1 - share`` quantile of the slices' lowest ``v`` and the ``share`` quantile
    of their highest (slices of >= 3 points). A trunk, a pole or a person beside a car sticks
    out of a few slices only, and moves neither bound."""
    u, v = np.atleast_2d(u), np.atleast_2d(v)
    k, m = u.shape
    cell = np.floor((u - u.min(1, keepdims=True)) / step).astype(np.int64)
    n = int(cell.max()) + 1
    flat = (np.arange(k)[:, None] * n + cell).ravel()
    lows = np.full(k * n, np.inf)
    highs = np.full(k * n, -np.inf)
    np.minimum.at(lows, flat, v.ravel())
    np.maximum.at(highs, flat, v.ravel())
    ok = (np.bincount(flat, minlength=k * n) >= 3).reshape(k, n)
    ok[~ok.any(1)] = True  # too sparse for slices: plain extremes of the occupied ones
    ok &= np.isfinite(lows.reshape(k, n))
    lows = np.where(ok, lows.reshape(k, n), np.nan)
    highs = np.where(ok, highs.reshape(k, n), np.nan)
    return np.nanquantile(lows, 1 - share, axis=1), np.nanquantile(highs, share, axis=1)


def _robust_area(xy: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Area (K,) m^2 of the rectangle of points (M, 2) aligned with each angle (K,): along the
    longer axis the ``QUANTILE`` quantiles, across it :func:`slice_bounds` over slices of the
    longer axis (a trunk or a pole beside a car widens a few slices only)."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    u = c * xy[None, :, 0] + s * xy[None, :, 1]
    v = -s * xy[None, :, 0] + c * xy[None, :, 1]
    qu = np.quantile(u, [QUANTILE, 1 - QUANTILE], axis=1)
    qv = np.quantile(v, [QUANTILE, 1 - QUANTILE], axis=1)
    pu, pv = qu[1] - qu[0], qv[1] - qv[0]
    lo_v, hi_v = slice_bounds(u, v)
    lo_u, hi_u = slice_bounds(v, u)
    return np.where(pu >= pv, pu * (hi_v - lo_v), pv * (hi_u - lo_u))


def fit_yaw(xy: np.ndarray, robust: bool = False) -> float:
    """The direction (rad, in [0, pi/2)) of the smallest robust rectangle around points
    (M, 2): a search by ``YAW_STEPS_DEG``. ``robust``: the rectangle's sides by
    :func:`slice_bounds` (slower; blind to what sticks out of a few slices), else by the
    ``QUANTILE`` quantiles of all points."""
    area = _robust_area if robust else _extent_area
    pts = np.asarray(xy, dtype=np.float64)
    if len(pts) > FIT_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, FIT_POINTS).astype(np.int64)]
    pts = pts - pts.mean(0)
    coarse = np.deg2rad(np.arange(0.0, 90.0, YAW_STEPS_DEG[0]))
    best = float(coarse[np.argmin(area(pts, coarse))])
    fine = best + np.deg2rad(
        np.arange(-YAW_STEPS_DEG[0], YAW_STEPS_DEG[0] + 1e-9, YAW_STEPS_DEG[1])
    )
    return float(fine[np.argmin(area(pts, fine))] % (np.pi / 2))


def _complete(lo: np.ndarray, hi: np.ndarray, seen: np.ndarray, limits: ShapeLimits):
    """Extents (lo, hi) along (length, width) in the box frame grown to the priors, away from
    what the sensor saw (``seen`` (2,): the mean sensor position in the box frame): the width
    away from the seen side; the length away from the seen end when the sensor stayed beyond
    that end, else about its middle (seen from beside, both ends are guesses alike)."""
    lo, hi = lo - limits.face_margin, hi + limits.face_margin
    if hi[1] - lo[1] < limits.prior_width:
        if seen[1] >= 0:  # the +y side was seen: keep it, grow towards -y
            lo[1] = hi[1] - limits.prior_width
        else:
            hi[1] = lo[1] + limits.prior_width
    if hi[0] - lo[0] < limits.prior_length:
        if seen[0] > hi[0]:  # the +x end was seen: keep it, grow towards -x
            lo[0] = hi[0] - limits.prior_length
        elif seen[0] < lo[0]:
            hi[0] = lo[0] + limits.prior_length
        else:
            grow = (limits.prior_length - (hi[0] - lo[0])) / 2
            lo[0], hi[0] = lo[0] - grow, hi[0] + grow
    return lo, hi


def _bounds(local: np.ndarray, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(lo (2,), hi (2,)) of box-frame points (M, 2), the length along axis 0: across it by
    :func:`slice_bounds`; along it the ``QUANTILE`` quantiles of the points within ``margin``
    m of those bounds (so a trunk beside the car does not count)."""
    lo_v, hi_v = slice_bounds(local[:, 0], local[:, 1])
    within = (local[:, 1] >= lo_v[0] - margin) & (local[:, 1] <= hi_v[0] + margin)
    u = local[within, 0] if within.sum() >= 10 else local[:, 0]
    lo_u, hi_u = np.quantile(u, [QUANTILE, 1 - QUANTILE])
    return np.array([lo_u, lo_v[0]]), np.array([hi_u, hi_v[0]])


def fit_footprint(xy: np.ndarray, seen_from: np.ndarray, limits: ShapeLimits) -> Fit:
    """Fit the bird's-eye rectangle of an object's points ``xy`` (M, 2) of all scans (scan
    0's frame, m): yaw by :func:`fit_yaw`, extents by robust quantiles, completed by
    :func:`_complete` (``seen_from`` (2,): the mean sensor position, m). The length axis is
    the longer one. The box's z and h are left 0 (:func:`set_height` fills them)."""
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    yaw = fit_yaw(xy, robust=True)
    centre = np.median(xy, axis=0)
    ref = np.array([centre[0], centre[1], 0.0, 1.0, 1.0, 1.0, yaw])
    local = points_to_box_frame(np.column_stack([xy, np.zeros(len(xy))]), ref)[:, :2]
    lo, hi = np.quantile(local, QUANTILE, axis=0), np.quantile(local, 1 - QUANTILE, axis=0)
    if hi[1] - lo[1] <= hi[0] - lo[0]:
        lo, hi = _bounds(local)
    else:  # the length lies along the other axis
        yaw += np.pi / 2
        local = np.column_stack([local[:, 1], -local[:, 0]])
        lo, hi = _bounds(local)
        ref[6] = yaw
    observed = (float(hi[0] - lo[0]), float(hi[1] - lo[1]))
    seen = points_to_box_frame(np.append(np.asarray(seen_from)[:2], 0.0)[None], ref)[0, :2]
    lo, hi = _complete(lo, hi, seen, limits)
    mid = (lo + hi) / 2
    c, s = np.cos(yaw), np.sin(yaw)
    x = centre[0] + c * mid[0] - s * mid[1]
    y = centre[1] + s * mid[0] + c * mid[1]
    yaw = float((yaw + np.pi / 2) % np.pi - np.pi / 2)  # the heading is known up to 180 deg
    box = np.array([x, y, 0.0, hi[1] - lo[1], hi[0] - lo[0], 0.0, yaw])
    inside = np.all(np.abs(local - mid) <= (hi - lo) / 2, axis=1)
    fill = _fill(local[inside] - mid, hi - lo)
    return Fit(box, observed, fill, len(xy))


def set_height(
    fit: Fit,
    xyz: np.ndarray,
    height: np.ndarray,
    limits: ShapeLimits | None = None,
    sensors: np.ndarray | None = None,
) -> Fit:
    """Give ``fit.box`` its bottom at the ground under the points ``xyz`` (M, 3) that lie in
    its footprint (median of ``z - height``, m) and its top at their highest (robust) height
    above that ground (:func:`top_height`; a height gap of more than ``GAP_PER_M`` times the
    points' median range from their sensors ``sensors`` (M, >=2), 0.1-0.4 m, ends the
    object; ``limits``: the box spans ``bottom_gap`` above the ground to ``face_margin``
    above the top); ``fit.points`` becomes their number and
    ``fit.extra["body"]`` the share of the box's bird's-eye cells holding points between the
    ``limits.body`` heights (m): a car's bonnet, roof and sides, not a hedge's low top or a
    tree's trunk; ``fit.extra["low"]`` the share of the points below ``limits.low_body``
    (doors and bumpers, not a tree's crown)."""
    limits = limits or ShapeLimits()
    box = fit.box
    local = points_to_box_frame(xyz, np.array([*box[:2], 0.0, *box[3:]]))
    inside = (np.abs(local[:, 0]) < box[4] / 2) & (np.abs(local[:, 1]) < box[3] / 2)
    if not inside.any():
        fit.points = 0
        return fit
    h = np.asarray(height)[inside]
    ground = float(np.median(np.asarray(xyz)[inside, 2] - h))
    ranges = None if sensors is None else np.hypot(*(xyz[inside, :2] - sensors[inside, :2]).T)
    gap = 0.1 if ranges is None else float(np.clip(GAP_PER_M * np.median(ranges), 0.1, 0.4))
    top = top_height(local[inside], h, max_gap=gap) + limits.face_margin
    box[5] = top - limits.bottom_gap
    box[2] = ground + limits.bottom_gap + box[5] / 2
    fit.points = int(inside.sum())
    upper = (h >= limits.body[0]) & (h <= limits.body[1])
    fit.extra["body"] = _fill(local[inside][upper, :2], box[[4, 3]])
    fit.extra["low"] = float(np.mean(h < limits.low_body))
    return fit


def top_height(
    local: np.ndarray,
    height: np.ndarray,
    bin_size: float = 0.05,
    share: float = 0.1,
    start: float = 1.6,
    max_gap: float = 0.1,
) -> float:
    """The object's top (m above the ground): going up from the fullest ``bin_size`` height
    bin below ``start`` m, the last bin of the run of bins whose points cover at least
    ``share`` of the bird's-eye cells (0.2 m) of that fullest bin (a run ends at a gap of
    more than ``max_gap`` m of thinner bins), so that a tree's crown over a car, a trunk, a
    pole or a sign above it is not the car. ``local`` (M, 2) the points' bird's-eye
    positions (m), ``height`` (M,) their heights above the ground (m)."""
    h = np.asarray(height, dtype=np.float64)
    cells = np.floor(np.asarray(local)[:, :2] / 0.2).astype(np.int64)
    key = (cells[:, 0] - cells[:, 0].min()) * (cells[:, 1].max() - cells[:, 1].min() + 1)
    key += cells[:, 1] - cells[:, 1].min()
    level = np.floor(np.maximum(h, 0.0) / bin_size).astype(np.int64)
    pairs = np.unique(level * (int(key.max()) + 1) + key)
    area = np.bincount(pairs // (int(key.max()) + 1))
    full = int(np.argmax(area[: max(int(start / bin_size), 1)]))
    thick = area >= share * area[full]
    top_bin, gap = full, 0
    for k in range(full + 1, len(area)):
        if thick[k]:
            top_bin, gap = k, 0
        else:
            gap += 1
            if gap * bin_size > max_gap + 1e-9:
                break
    return float(min((top_bin + 1) * bin_size, h.max()))


def _fill(local: np.ndarray, size: np.ndarray, cell: float = 0.2) -> float:
    """Share of the box's bird's-eye cells (``cell`` m) that hold points (``local`` (M, 2),
    box frame, centred; ``size`` (length, width) m)."""
    n = np.maximum(np.ceil(size / cell).astype(np.int64), 1)
    ij = np.clip(np.floor((local + size / 2) / cell).astype(np.int64), 0, n - 1)
    return float(len(np.unique(ij[:, 0] * n[1] + ij[:, 1])) / (n[0] * n[1]))


def judge(fit: Fit, limits: ShapeLimits) -> Fit:
    """Set ``fit.reason`` to the first test the box fails (None: a parked car or van)."""
    w, length, h = fit.box[3], fit.box[4], fit.box[5]
    tests = (
        ("few points", fit.points >= limits.min_points),
        ("too short", fit.observed[0] >= limits.min_observed_length),
        ("too thin", fit.observed[1] >= limits.min_observed_width),
        ("length", limits.length[0] <= length <= limits.length[1]),
        ("width", limits.width[0] <= w <= limits.width[1]),
        ("height", limits.height[0] <= h <= limits.height[1]),
        ("fill", fit.fill >= limits.min_fill),
        ("no body", fit.extra.get("body", 1.0) >= limits.min_body),
        ("no low body", fit.extra.get("low", 1.0) >= limits.min_low),
    )
    fit.reason = next((name for name, ok in tests if not ok), None)
    return fit


def vehicle_class(box: np.ndarray) -> str:
    """``"Van"`` for a box taller than 1.95 m or longer than 5.3 m, else ``"Car"``."""
    return "Van" if box[5] > 1.95 or box[4] > 5.3 else "Car"
