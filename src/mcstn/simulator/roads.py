"""Roads: arc-length paths, the curved main road with its lanes and intersections, traffic
lights, and the lanes that turn into a cross road.

World frame: x, y on the ground plane (metres). Arc lengths ``s`` are metres along a path;
``base_s`` the arc length of the main road's centre line at the same place.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LANE = 3.5  # lane width (m)
ROAD_HALF = 7.0  # main road half width: two lanes per direction (m)


class Polyline:
    """A polyline (N, 2) resampled every ``step`` m with arc length ``s``, unwrapped tangent
    heading and curvature; ``base_s`` maps samples to the arc length of a reference line."""

    def __init__(self, pts: np.ndarray, base_s: np.ndarray | None = None, step: float = 0.5):
        pts = np.asarray(pts, dtype=np.float64)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        keep = np.concatenate([[True], seg > 1e-6])
        pts = pts[keep]
        s_raw = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        n = max(2, int(np.ceil(s_raw[-1] / step)) + 1)
        s = np.linspace(0.0, s_raw[-1], n)
        self.pts = np.stack([np.interp(s, s_raw, pts[:, 0]), np.interp(s, s_raw, pts[:, 1])], 1)
        if base_s is not None:
            self.base_s = np.interp(s, s_raw, np.asarray(base_s, dtype=np.float64)[keep])
        else:
            self.base_s = s.copy()
        self.s = s
        d = np.gradient(self.pts, s, axis=0)
        self.heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        self.kappa = np.gradient(self.heading, s)
        self.stops: list[tuple[float, object]] = []  # (s, light) pairs

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def pose(self, s: float | np.ndarray):
        """(x, y, heading) at arc length ``s`` (clipped to the path)."""
        s = np.clip(s, 0.0, self.length)
        return (
            np.interp(s, self.s, self.pts[:, 0]),
            np.interp(s, self.s, self.pts[:, 1]),
            np.interp(s, self.s, self.heading),
        )

    def offset(self, d: float) -> Polyline:
        """The line offset ``d`` m to the left (negative: right)."""
        n = np.stack([-np.sin(self.heading), np.cos(self.heading)], 1)
        return Polyline(self.pts + d * n, self.base_s)

    def reversed(self) -> Polyline:
        return Polyline(self.pts[::-1], self.base_s[::-1])

    def s_of_base(self, base: float) -> float:
        """Arc length of this path where the reference arc length equals ``base``."""
        b = self.base_s
        if b[-1] < b[0]:
            return float(np.interp(base, b[::-1], self.s[::-1]))
        return float(np.interp(base, b, self.s))

    def speed_limit(self, v_max: float, a_lat: float = 2.5, decel: float = 2.0) -> np.ndarray:
        """Speed (m/s) per sample so that lateral acceleration stays under ``a_lat`` and the
        agent brakes at ``decel`` before curves."""
        v = np.minimum(v_max, np.sqrt(a_lat / np.maximum(np.abs(self.kappa), 1e-6)))
        ds = np.diff(self.s)
        for i in range(len(v) - 2, -1, -1):
            v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * decel * ds[i]))
        return v


def bezier(p0, t0, p1, t1, k: float, n: int = 40) -> np.ndarray:
    """Cubic Bezier from ``p0`` (heading vector ``t0``) to ``p1`` (``t1``), handle length k."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    c0, c1 = p0 + k * t0, p1 - k * t1
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * c0 + 3 * (1 - u) * u**2 * c1 + u**3 * p1


def road_centreline(rng: np.random.Generator, length: float) -> Polyline:
    """A smooth road: straights and gentle arcs (radius >= 90 m) with eased curvature."""
    ds = 1.0
    n = int(length / ds) + 1
    kappa = np.zeros(n)
    i = int(rng.uniform(30, 80))
    while i < n:
        seg = int(rng.uniform(60, 220))
        k = 0.0 if rng.random() < 0.4 else rng.choice([-1, 1]) / rng.uniform(90, 400)
        kappa[i : i + seg] = k
        i += seg
    kernel = np.ones(40) / 40
    kappa = np.convolve(kappa, kernel, mode="same")
    heading = np.cumsum(kappa) * ds + rng.uniform(-np.pi, np.pi)
    pts = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], 1) * ds, 0)
    return Polyline(pts - pts[0], step=1.0)


@dataclass
class Light:
    """A traffic light: red for the main road while ``(t - t0) mod period < red + 1`` (seconds);
    the cross road has green inside (2, red - 2), its crosswalks inside (2, red - 7)."""

    t0: float
    period: float
    red: float

    def main_red(self, t: float) -> bool:
        return ((t - self.t0) % self.period) < self.red + 1.0

    def cross_green(self, t: float) -> bool:
        return 2.0 < ((t - self.t0) % self.period) < self.red - 2.0


class CrossLight:
    """The light seen from the cross road: red unless the cross road has green."""

    def __init__(self, light: Light) -> None:
        self.light = light

    def main_red(self, t: float) -> bool:  # "red" for the cross road
        return not self.light.cross_green(t)


class PedLight(CrossLight):
    """The light of a crosswalk: green only in the first part of the cross road's green."""

    def main_red(self, t: float) -> bool:
        return (
            not self.light.cross_green(t)
            or ((t - self.light.t0) % self.light.period) > self.light.red - 7.0
        )


def place_intersections(
    rng: np.random.Generator, s_first: float, v_ego: float, duration: float, length: float
) -> list[tuple[float, Light]]:
    """(base arc length m, light) of the intersections along a main road of ``length`` m; the
    first one is reached early by an ego starting at ``s_first`` at ``v_ego`` m/s, so the ego
    waits at a red light in a scene of ``duration`` s."""
    inters: list[tuple[float, Light]] = []
    s_int = s_first + max(35.0, v_ego * rng.uniform(2.5, 0.3 * duration + 3.0)) + 14.0
    while s_int < length - 80:
        t_arrive = (s_int - 14 - s_first) / v_ego
        period = float(rng.uniform(34, 48))
        red = float(rng.uniform(0.45, 0.55) * period)
        t0 = t_arrive - rng.uniform(0.0, 4.0) if not inters else rng.uniform(0, period)
        inters.append((s_int, Light(t0, period, red)))
        s_int += rng.uniform(180, 320)
    return inters


@dataclass
class MainRoad:
    """The main road: its ``centre`` line, the lanes ``fwd_in`` / ``fwd_out`` along it (inner,
    outer), ``bwd_in`` / ``bwd_out`` against it, and its ``intersections`` (base arc length m,
    light). Every lane stops 14 m before an intersection's centre."""

    centre: Polyline
    intersections: list[tuple[float, Light]]
    fwd_in: Polyline = field(init=False)
    fwd_out: Polyline = field(init=False)
    bwd_in: Polyline = field(init=False)
    bwd_out: Polyline = field(init=False)

    def __post_init__(self) -> None:
        centre, inters = self.centre, self.intersections
        self.fwd_in, self.fwd_out = centre.offset(-LANE / 2), centre.offset(-1.5 * LANE)
        self.bwd_in = centre.offset(LANE / 2).reversed()
        self.bwd_out = centre.offset(1.5 * LANE).reversed()
        for path in (self.fwd_in, self.fwd_out):
            path.stops = [(path.s_of_base(si - 14.0), lt) for si, lt in inters]
        for path in (self.bwd_in, self.bwd_out):
            path.stops = [(path.s_of_base(si + 14.0), lt) for si, lt in inters]
        self._busy = [(si - 26.0, si + 20.0) for si, _ in inters]

    def away_from_intersections(self, s: float, margin: float = 0.0) -> bool:
        """Whether base arc length ``s`` (m) is more than ``margin`` m outside every
        intersection's zone (from 26 m before its centre to 20 m after it)."""
        return all(not (lo - margin < s < hi + margin) for lo, hi in self._busy)


def turn_path(inner: bool, centre: Polyline, inters, s0: float) -> Polyline | None:
    """A lane that turns at the next intersection ahead of base arc length ``s0`` (left
    from the inner lane, right from the outer lane)."""
    ahead = [si for si, _ in inters if si - 25.0 > s0]
    if not ahead:
        return None
    si = ahead[0]
    cx, cy, ch = centre.pose(si)
    c = np.array([cx, cy])
    t_dir, n_dir = np.array([np.cos(ch), np.sin(ch)]), np.array([-np.sin(ch), np.cos(ch)])
    lane_off = -LANE / 2 if inner else -1.5 * LANE
    s_a = si - 9.0
    base = np.arange(0.0, s_a, 1.0)
    x, y, h = centre.pose(base)
    lane_pts = np.stack([x - np.sin(h) * lane_off, y + np.cos(h) * lane_off], 1)
    a_pt, a_dir = lane_pts[-1], np.array([np.cos(h[-1]), np.sin(h[-1])])
    if inner:  # left turn onto the cross lane heading +n
        u = n_dir
        b_pt = c + 9.0 * u + (LANE / 2) * t_dir
    else:  # right turn onto the cross lane heading -n
        u = -n_dir
        b_pt = c + 9.0 * u - (LANE / 2) * t_dir
    k = 0.55 * np.linalg.norm(b_pt - a_pt) / np.sqrt(2)
    arc = bezier(a_pt, a_dir, b_pt, u, k)
    tail = b_pt + np.linspace(1.0, 140.0, 140)[:, None] * u
    pts = np.concatenate([lane_pts, arc[1:], tail])
    base_s = np.concatenate([base, np.full(len(arc) - 1 + len(tail), s_a)])
    path = Polyline(pts, base_s)
    stop_s = path.s_of_base(si - 14.0 - 1e-6) if si - 14.0 < s_a else None
    light = dict(inters)[si]
    path.stops = [(stop_s, light)] if stop_s is not None else []
    return path
