"""Point augmentation of training samples: dropout, jitter and a small scaling.

Scans from a simulator are cleaner and more regular than real ones; thinning, noise and a
scale change at training time keep the network from relying on exact densities and sizes.
Everything happens in the canonical frames the network sees (search region: the reference
box's; template: each crop's own box), before the fixed-size point sampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.config.schema import AugmentConfig


@dataclass(frozen=True)
class Augmentation:
    """One sample's draw: ``scale`` (about the box centres) and per-crop keep fractions."""

    scale: float
    keep_search: float
    keep_template: float
    jitter: float
    ground_dz: float = 0.0  # metres, shift of the points below the box bottom


def draw_augmentation(rng: np.random.Generator, cfg: AugmentConfig) -> Augmentation:
    return Augmentation(
        scale=float(rng.uniform(1.0 - cfg.scale, 1.0 + cfg.scale)),
        keep_search=1.0 - float(rng.uniform(0.0, cfg.dropout)),
        keep_template=1.0 - float(rng.uniform(0.0, cfg.dropout)),
        jitter=float(cfg.jitter),
        ground_dz=float(rng.uniform(-cfg.ground_shift, cfg.ground_shift)),
    )


def shift_ground(points: np.ndarray, bottom: float, dz: float) -> np.ndarray:
    """Move the points below ``bottom`` (z, metres, canonical frame) by ``dz``."""
    if dz == 0.0 or not len(points):
        return points
    out = points.copy()
    below = out[:, 2] < bottom
    out[below, 2] += dz
    return out


def augment_points(
    points: np.ndarray, keep: float, aug: Augmentation, rng: np.random.Generator
) -> np.ndarray:
    """(N, 3) canonical-frame points -> thinned to about ``keep`` of them (never below 1
    point when there was one), scaled by ``aug.scale`` and jittered (metres)."""
    if not len(points):
        return points
    mask = rng.random(len(points)) < keep
    if not mask.any():
        mask[int(rng.integers(len(points)))] = True
    out = points[mask, :3].astype(np.float64) * aug.scale
    if aug.jitter > 0:
        out += rng.normal(0.0, aug.jitter, out.shape)
    return out.astype(np.float32)
