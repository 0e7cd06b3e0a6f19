"""Scenery: the random ground, buildings, walls, lamp posts, trees and bushes along the main
road and the cross roads, scenery around replayed trajectories, and the ground's albedo.

World frame: x, y on the ground plane (metres), z up.
"""

from __future__ import annotations

import numpy as np

from mcstn.simulator.primitives import Ground
from mcstn.simulator.roads import Polyline
from mcstn.simulator.shapes import PartList, building, bush, pole, tree, wall


def random_ground(rng: np.random.Generator) -> Ground:
    """An undulating ground: a slight slope, three long waves (3-20 cm, 40-160 m) and an
    asphalt albedo of 0.15-0.25."""
    return Ground(
        z0=0.0,
        slope=tuple(rng.normal(0, 0.008, 2)),
        waves=np.array(
            [
                [
                    rng.uniform(0.03, 0.2),
                    *(2 * np.pi / rng.uniform(40, 160) * _unit(rng)),
                    rng.uniform(0, 6.3),
                ]
                for _ in range(3)
            ]
        ),
        albedo=float(rng.uniform(0.15, 0.25)),
    )


class GroundAlbedo:
    """Reflectance of the ground at world (x, y) m: ``base`` plus sine ``waves`` (K, 4) rows
    (amplitude, kx, ky, phase), clipped to [0.02, 0.9]."""

    def __init__(self, base: float, waves: np.ndarray) -> None:
        self.base, self.waves = base, waves

    def __call__(self, x, y):
        out = np.full(np.shape(x), self.base)
        for a, kx, ky, phi in self.waves:
            out = out + a * np.sin(kx * x + ky * y + phi)
        return np.clip(out, 0.02, 0.9)


def patchy_albedo(ground: Ground, rng: np.random.Generator) -> GroundAlbedo:
    """The ground's albedo with two patterns of +-0.04 and 8-30 m wavelength."""
    waves = np.array(
        [
            [0.04, *(2 * np.pi / rng.uniform(8, 30) * _unit(rng)), rng.uniform(0, 6)]
            for _ in range(2)
        ]
    )
    return GroundAlbedo(ground.albedo, waves)


def _unit(rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi)
    return np.array([np.cos(a), np.sin(a)])


def roadside_scenery(
    parts: PartList,
    centre: Polyline,
    side: float,
    span,
    is_free,
    ground,
    rng,
    trees_per_100m: float,
) -> None:
    """Buildings / walls, lamp posts, trees and bushes along one side (``side`` -1 right, +1
    left) of the main road over the base arc lengths ``span`` (m) where ``is_free(s, margin)``."""

    def at(s, off):
        x, y, h = centre.pose(s)
        return x - np.sin(h) * off, y + np.cos(h) * off, h

    s = span[0] - 40.0
    while s < span[1] + 40.0:
        gap = rng.uniform(1.0, 14.0)
        blen = rng.uniform(8.0, 32.0)
        s_mid = s + gap + blen / 2
        s += gap + blen
        if not is_free(s_mid, blen / 2 + 2.0):
            continue
        if rng.random() < 0.2:
            off = side * (13.6 + rng.uniform(0.0, 1.0))
            x, y, h = at(s_mid, off)
            wall(
                parts,
                x,
                y,
                h,
                blen,
                0.3,
                rng.uniform(1.0, 2.6),
                ground.height(x, y),
                rng.uniform(0.2, 0.5),
            )
        elif rng.random() < 0.9:
            depth = rng.uniform(8.0, 20.0)
            off = side * (13.6 + rng.uniform(0.0, 4.0) + depth / 2)
            x, y, h = at(s_mid, off)
            building(
                parts,
                x,
                y,
                h,
                blen,
                depth,
                rng.uniform(4.0, 20.0),
                ground.height(x, y),
                rng.uniform(0.15, 0.55),
            )
        if rng.random() < 0.4 and gap > 3.0:
            x, y, h = at(s - blen - gap / 2, side * 13.7)
            bush(parts, x, y, ground.height(x, y), rng, h)
    s = span[0] - 40.0 + rng.uniform(0, 30)
    while s < span[1] + 40.0:
        if is_free(s, 1.0):
            x, y, h = at(s, side * 9.3)
            pole(
                parts,
                x,
                y,
                ground.height(x, y),
                rng.uniform(6.0, 9.0),
                0.12,
                0.35,
                lamp=1.8,
                yaw=h - side * np.pi / 2,
            )
        s += rng.uniform(28.0, 40.0)
    s = span[0] - 40.0
    while s < span[1] + 40.0:
        s += rng.uniform(6.0, 18.0) * 5.0 / max(trees_per_100m, 0.1)
        if is_free(s, 2.0) and rng.random() < 0.7:
            x, y, _ = at(s, side * rng.uniform(9.2, 9.5))
            tree(parts, x, y, ground.height(x, y), rng)


def cross_scenery(parts: PartList, centre: Polyline, si: float, ground, rng) -> None:
    """Trees, poles and a few buildings along a cross road."""
    cx, cy, ch = centre.pose(si)
    t_dir, n_dir = np.array([np.cos(ch), np.sin(ch)]), np.array([-np.sin(ch), np.cos(ch)])
    c = np.array([cx, cy])
    for sign in (-1.0, 1.0):
        for side in (-1.0, 1.0):
            a = 16.0 + rng.uniform(0, 6)
            while a < 110.0:
                p = c + sign * a * n_dir + side * rng.uniform(7.0, 8.5) * t_dir
                if rng.random() < 0.6:
                    tree(parts, p[0], p[1], ground.height(p[0], p[1]), rng)
                else:
                    pole(
                        parts, p[0], p[1], ground.height(p[0], p[1]), rng.uniform(6, 9), 0.12, 0.35
                    )
                a += rng.uniform(8.0, 20.0)
            a = 24.0
            while a < 110.0:
                blen = rng.uniform(10.0, 25.0)
                depth = rng.uniform(8.0, 16.0)
                p = (
                    c
                    + sign * (a + blen / 2) * n_dir
                    + side * (12.0 + depth / 2 + rng.uniform(0, 5)) * t_dir
                )
                if rng.random() < 0.7:
                    building(
                        parts,
                        p[0],
                        p[1],
                        ch + np.pi / 2,
                        blen,
                        depth,
                        rng.uniform(4, 15),
                        ground.height(p[0], p[1]),
                        rng.uniform(0.15, 0.5),
                    )
                a += blen + rng.uniform(2.0, 15.0)


def replay_scenery(parts: PartList, boxes: np.ndarray, ground: Ground, rng) -> None:
    """Buildings, trees and poles at random places at least 3 m away from every real box."""
    xy = boxes[:, :2] if len(boxes) else np.zeros((0, 2))
    radius = np.hypot(boxes[:, 3], boxes[:, 4]) / 2 if len(boxes) else np.zeros(0)

    def clear(p, r):
        if np.hypot(*p) < r + 4.0:
            return False
        return not len(xy) or bool(np.all(np.hypot(*(xy - p).T) > r + radius + 3.0))

    for _ in range(60):
        d, a = rng.uniform(15, 90), rng.uniform(-np.pi, np.pi)
        p = np.array([d * np.cos(a), d * np.sin(a)])
        blen, depth = rng.uniform(8, 25), rng.uniform(6, 15)
        if clear(p, np.hypot(blen, depth) / 2):
            building(
                parts,
                p[0],
                p[1],
                a + np.pi / 2 + rng.normal(0, 0.2),
                blen,
                depth,
                rng.uniform(4, 15),
                ground.height(p[0], p[1]),
                rng.uniform(0.15, 0.5),
            )
    for _ in range(80):
        d, a = rng.uniform(6, 60), rng.uniform(-np.pi, np.pi)
        p = np.array([d * np.cos(a), d * np.sin(a)])
        if clear(p, 2.5):
            if rng.random() < 0.6:
                tree(parts, p[0], p[1], ground.height(p[0], p[1]), rng)
            else:
                pole(parts, p[0], p[1], ground.height(p[0], p[1]), rng.uniform(5, 9), 0.12, 0.35)
