"""Point augmentation of training samples: dropout, jitter, a small scaling, the ground's
height and the step's symmetric views.

Scans from a simulator are cleaner and more regular than real ones; thinning, noise and a
scale change at training time keep the network from relying on exact densities and sizes.
Everything happens in the canonical frames the network sees (search region: the reference
box's; template: each crop's own box), before the fixed-size point sampling.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mcstn.config.schema import AugmentConfig
from mcstn.geometry.symmetry import view_offsets, view_points


@dataclass(frozen=True)
class Augmentation:
    """One sample's draw: ``scale`` (about the box centres) and per-crop keep fractions."""

    scale: float
    keep_search: float
    keep_template: float
    jitter: float
    ground_dz: float = 0.0  # metres, shift of the points below the box bottom
    half_turn: bool = False  # the sample seen half a turn about the box's z axis (§1.2)
    mirror: bool = False  # ... and mirrored y -> -y


def draw_augmentation(rng: np.random.Generator, cfg: AugmentConfig) -> Augmentation:
    """One sample's draw. The views are drawn only when their probability is above 0, so
    a config without them keeps its random stream."""
    aug = Augmentation(
        scale=float(rng.uniform(1.0 - cfg.scale, 1.0 + cfg.scale)),
        keep_search=1.0 - float(rng.uniform(0.0, cfg.dropout)),
        keep_template=1.0 - float(rng.uniform(0.0, cfg.dropout)),
        jitter=float(cfg.jitter),
        ground_dz=float(rng.uniform(-cfg.ground_shift, cfg.ground_shift)),
    )
    if cfg.half_turn > 0 or cfg.mirror > 0:
        half_turn, mirror = rng.random(2) < (cfg.half_turn, cfg.mirror)
        aug = replace(aug, half_turn=bool(half_turn), mirror=bool(mirror))
    return aug


def view_sample(
    template: np.ndarray, search: np.ndarray, target: np.ndarray, aug: Augmentation
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sample's template (T, 3), search (S, 3) points and target (4,) in ``aug``'s view
    (design §1.2): all three turn together, so the pair still teaches the right answer."""
    views = (aug.half_turn, aug.mirror)
    return view_points(template, *views), view_points(search, *views), view_offsets(target, *views)


def thin_to_few(points: np.ndarray, rng: np.random.Generator, most: int) -> np.ndarray:
    """(N, 3) points -> a uniform draw without replacement of U{0, ..., ``most``} of them
    (design §4.10): a search region as a far, hidden or unseen object leaves it."""
    count = min(int(rng.integers(0, most + 1)), len(points))
    return points[rng.choice(len(points), size=count, replace=False)]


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
