"""Traffic: plans (who moves along which path, from when, how fast), their simulation at
10 Hz (cruise-speed changes, voluntary stops, curve speed limits, red lights, car-following),
overlap removal and Poisson arrival times.

World frame: x, y on the ground plane (metres); arc lengths ``s`` in metres along a path.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcstn.geometry.boxes import bev_corners, normalize_angle
from mcstn.simulator.primitives import Ground
from mcstn.simulator.roads import Polyline
from mcstn.simulator.scene import DT, Agent, agent_style
from mcstn.simulator.shapes import sample_size


@dataclass
class Plan:
    """What one agent will do: follow ``path`` from arc length ``s0`` (m) from ``t_start`` (s)
    at about ``v_cruise`` m/s (or stand at ``static_box`` (7,) world frame if ``path`` is
    None); ``stops`` (t0, duration) seconds of voluntary stops; ``accel`` m/s^2."""

    cls: str
    size: np.ndarray
    path: Polyline | None
    s0: float
    t_start: float
    v_cruise: float
    style: dict
    static_box: np.ndarray | None = None
    labelled: bool = True
    kind: str = ""
    relative_to_ego: bool = False  # s0 is an offset from the ego's base arc length
    stops: list = field(default_factory=list)  # (t0, duration) seconds of voluntary stops
    accel: float = 2.0
    vlim: np.ndarray | None = None


class PlanBook:
    """The plans of a scene being generated (the ego's first), and the draws of each new plan:
    its class among the vehicle ``classes`` (a van with chance ``van_fraction``), size, style
    and acceleration."""

    def __init__(self, rng: np.random.Generator, classes, van_fraction: float) -> None:
        self.rng = rng
        self.plans: list[Plan] = []
        self.vehicle_classes = [c for c in ("Car", "Van") if c in classes]
        self.van_fraction = van_fraction

    def vehicle_cls(self) -> str | None:
        """A random vehicle class, None if no vehicle class is generated."""
        if not self.vehicle_classes:
            return None
        if len(self.vehicle_classes) == 2:
            return "Van" if self.rng.random() < self.van_fraction else "Car"
        return self.vehicle_classes[0]

    def add(self, cls, path, s0, t_start, v, kind, relative=False, static_box=None, stops=None):
        """A moving agent of class ``cls`` on ``path`` (see :class:`Plan`)."""
        rng = self.rng
        size = sample_size(cls, rng)
        self.plans.append(
            Plan(
                cls,
                size,
                path,
                float(s0),
                float(t_start),
                float(v),
                agent_style(cls, rng),
                static_box,
                True,
                kind,
                relative,
                stops or [],
                accel={"Pedestrian": 1.0, "Cyclist": 1.0}.get(cls, float(rng.uniform(1.5, 2.5))),
            )
        )


def poisson_times(rng, rate: float, duration: float, start: float = 0.0) -> list[float]:
    """Arrival times (s) of a Poisson process of ``rate`` per s in [``start``, ``duration``)."""
    out, t = [], start
    if rate <= 0:
        return out
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= duration:
            return out
        out.append(t)


def simulate(plans: list[Plan], n_frames: int, ground: Ground, rng) -> list[Agent]:
    """Integrate every plan at 10 Hz: cruise speed with random changes, voluntary stops, curve
    speed limits, red lights (stop if comfortable), and car-following on anything ahead.
    ``plans[0]`` is the ego (``relative_to_ego`` plans start relative to it)."""
    sim = _Simulation(plans, n_frames, ground, rng)
    for f in range(n_frames):
        sim.step(f)
    return sim.agents()


class _Simulation:
    """The state of every plan while :func:`simulate` runs: ``state`` 0 pending, 1 active,
    2 done, 3 static; ``s`` arc length m, ``v`` speed m/s, ``pos`` (x, y, heading)."""

    def __init__(self, plans: list[Plan], n_frames: int, ground: Ground, rng) -> None:
        n = len(plans)
        self.plans, self.ground, self.rng = plans, ground, rng
        self.boxes = np.full((n, n_frames, 7), np.nan)
        self.speed = np.zeros((n, n_frames))
        self.s = np.array([p.s0 for p in plans], dtype=np.float64)
        self.v = np.array([p.v_cruise for p in plans], dtype=np.float64)
        self.state = np.zeros(n, dtype=np.int8)
        self.cruise = self.v.copy()
        self.next_change = rng.uniform(4.0, 15.0, n)
        self.size = np.stack([p.size for p in plans])
        self.is_ped = np.array([p.cls == "Pedestrian" for p in plans])
        for i, p in enumerate(plans):
            if p.path is not None:
                p.vlim = p.path.speed_limit(
                    max(p.v_cruise * 1.3, 0.1), a_lat=2.5 if not self.is_ped[i] else 5.0
                )
            if p.static_box is not None:
                box = p.static_box.copy()
                box[2] = ground.height(box[0], box[1]) + box[5] / 2
                self.boxes[i, :] = box
                self.state[i] = 3  # static
        self.pos = np.zeros((n, 3))  # x, y, heading
        self.ego_path = plans[0].path

    def step(self, f: int) -> None:
        """Advance every active plan by one frame ``f``."""
        t = f * DT
        self._activate(t)
        state, pos = self.state, self.pos
        act = np.flatnonzero(state == 1)
        if not len(act):
            return
        for i in act:
            pos[i] = self.plans[i].path.pose(self.s[i])
        # leaders: anything (moving or static) ahead in a corridor, similar heading
        others = np.flatnonzero((state == 1) | (state == 3))
        ox = np.where(state[others, None] == 3, self.boxes[others, f][:, [0, 1, 6]], pos[others])
        for i in act:
            self._move(i, f, t, others, ox)

    def _activate(self, t: float) -> None:
        """Start the pending plans whose time has come, where their spawn point is free."""
        s, state, pos, ego_path = self.s, self.state, self.pos, self.ego_path
        for i in np.flatnonzero(state == 0):
            p = self.plans[i]
            if t + 1e-9 < p.t_start:
                continue
            s0 = p.s0
            if p.relative_to_ego:
                target = np.interp(s[0], ego_path.s, ego_path.base_s) + p.s0
                lo, hi = np.min(p.path.base_s), np.max(p.path.base_s)
                if not lo + 1.0 < target < hi - 1.0:
                    state[i] = 2
                    continue
                s0 = p.path.s_of_base(target)
            x, y, h = p.path.pose(s0)
            active = np.flatnonzero(state == 1)
            if len(active) and np.min(np.hypot(pos[active, 0] - x, pos[active, 1] - y)) < 10.0:
                continue  # the spawn point is busy: try again next frame
            s[i], state[i], pos[i] = s0, 1, (x, y, h)

    def _move(self, i: int, f: int, t: float, others: np.ndarray, ox: np.ndarray) -> None:
        """Set plan ``i``'s speed for frame ``f`` (time ``t`` s), record its box, step it on;
        ``others`` / ``ox`` (x, y, heading) are the plans it may follow."""
        p, v = self.plans[i], self.v
        if p.v_cruise <= 0 and not p.stops:
            self.speed[i, f] = 0.0
            v[i] = 0.0
        else:
            target = self._following_speed(i, self._free_speed(i, t), others, ox)
            acc = p.accel
            v[i] = float(np.clip(target, max(v[i] - 6.0 * DT, 0.0), v[i] + acc * DT))
        s_next = self.s[i] + v[i] * DT
        if s_next >= p.path.length - 0.01:
            self.state[i] = 2
            return
        x, y, h = self.pos[i]
        size = self.size
        z = self.ground.height(x, y) + size[i, 2] / 2
        self.boxes[i, f] = (x, y, z, size[i, 0], size[i, 1], size[i, 2], normalize_angle(h))
        self.speed[i, f] = v[i]
        self.s[i] = s_next

    def _free_speed(self, i: int, t: float) -> float:
        """Plan ``i``'s wanted speed (m/s) with nobody ahead: its cruise speed (changed now and
        then), 0 during a voluntary stop, the curve limit, braking for a red light."""
        p, s, v = self.plans[i], self.s, self.v
        if t >= self.next_change[i]:
            self.cruise[i] = p.v_cruise * self.rng.uniform(0.75, 1.15)
            self.next_change[i] = t + self.rng.uniform(4.0, 15.0)
        target = self.cruise[i]
        for t0, dur in p.stops:
            if t0 <= t < t0 + dur:
                target = 0.0
        k = min(int(s[i] / 0.5), len(p.vlim) - 1)
        target = min(target, p.vlim[k])
        for s_stop, light in p.path.stops:
            if s_stop is None:
                continue
            gap = s_stop - s[i] - self.size[i, 1] / 2
            if gap > -0.5 and gap < 60.0 and light.main_red(t):
                need = v[i] ** 2 / (2 * max(gap, 0.05))
                if need < 4.5 or v[i] < 0.5:
                    target = min(target, np.sqrt(2 * 2.5 * max(gap - 0.3, 0.0)))
        return target

    def _following_speed(self, i: int, target, others: np.ndarray, ox: np.ndarray):
        """``target`` capped so that plan ``i`` can stop behind the nearest of ``others`` ahead
        in its corridor (moving the same way, or static, or a pedestrian for a vehicle)."""
        pos, size, is_ped, state, v = self.pos, self.size, self.is_ped, self.state, self.v
        dx = ox[:, 0] - pos[i, 0]
        dy = ox[:, 1] - pos[i, 1]
        c, sn = np.cos(pos[i, 2]), np.sin(pos[i, 2])
        fx = c * dx + sn * dy
        fy = -sn * dx + c * dy
        dh = np.abs(normalize_angle(ox[:, 2] - pos[i, 2]))
        same = (dh < 0.8) | (is_ped[others] & ~is_ped[i]) | (state[others] == 3)
        corridor = np.abs(fy) < (size[others, 0] + size[i, 0]) / 2 + 0.25
        ahead = (fx > 0.1) & corridor & same & (others != i)
        if ahead.any():
            j = np.argmin(np.where(ahead, fx, np.inf))
            oj = others[j]
            gap = fx[j] - (size[i, 1] + size[oj, 1]) / 2
            gmin = 0.6 if is_ped[i] else 2.0
            v_l = v[oj] if state[oj] == 1 and dh[j] < 0.8 else 0.0
            safe = min(
                np.sqrt(v_l**2 + 2 * 3.0 * max(gap - gmin, 0.0)),
                max(gap - gmin, 0.0) / 1.2 + v_l,
            )
            target = min(target, safe)
        return target

    def agents(self) -> list[Agent]:
        """One agent per plan, with a gait / pedal phase from the distance travelled."""
        agents = []
        for i, p in enumerate(self.plans):
            step = self.speed[i] * DT
            stride = 1.4 if p.cls == "Pedestrian" else 2.2
            phase = np.cumsum(step) * 2 * np.pi / stride + self.rng.uniform(0, 2 * np.pi)
            agents.append(
                Agent(
                    p.cls, p.size, self.boxes[i], self.speed[i], phase, p.style, p.labelled, p.kind
                )
            )
        return agents


def remove_overlaps(agents: list[Agent]) -> list[Agent]:
    """Drop agents whose footprint ever overlaps an earlier agent's (the ego is first)."""
    keep: list[int] = []
    for j, a in enumerate(agents):
        ok = True
        for i in keep:
            b = agents[i]
            both = np.isfinite(a.boxes[:, 0]) & np.isfinite(b.boxes[:, 0])
            if not both.any():
                continue
            ra = np.hypot(a.size[0], a.size[1]) / 2
            rb = np.hypot(b.size[0], b.size[1]) / 2
            d = np.hypot(a.boxes[both, 0] - b.boxes[both, 0], a.boxes[both, 1] - b.boxes[both, 1])
            close = d < ra + rb + 0.1
            if close.any() and _any_overlap(a.boxes[both][close], b.boxes[both][close]):
                ok = False
                break
        if ok:
            keep.append(j)
    return [agents[i] for i in keep]


def _any_overlap(a: np.ndarray, b: np.ndarray, margin: float = 0.1) -> bool:
    """Separating-axis test of BEV rectangles (K, 7) vs (K, 7) grown by ``margin`` m."""
    a = a.copy()
    b = b.copy()
    a[:, 3:5] += margin
    b[:, 3:5] += margin
    ca, cb = bev_corners(a), bev_corners(b)  # (K, 4, 2)
    sep = np.zeros(len(a), dtype=bool)
    for boxes in (a, b):
        for ang in (boxes[:, 6], boxes[:, 6] + np.pi / 2):
            ax = np.stack([np.cos(ang), np.sin(ang)], -1)[:, None]  # (K, 1, 2)
            pa = np.sum(ca * ax, -1)
            pb = np.sum(cb * ax, -1)
            sep |= (pa.max(1) < pb.min(1)) | (pb.max(1) < pa.min(1))
    return bool((~sep).any())
