"""Point augmentation of training samples: off by default, consistent when on."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.config.schema import AugmentConfig
from mcstn.errors import ConfigError
from mcstn.geometry.boxes import points_from_box_frame
from mcstn.samples.augment import Augmentation, augment_points, draw_augmentation
from mcstn.samples.pairs import make_sample
from mcstn.samples.settings import SampleSettings


class CarFrames:
    """Five frames of a car moving along x, its points on the box faces, over a ground plane."""

    def __init__(self) -> None:
        self.boxes = np.array([[5.0 + 0.5 * i, 2.0, -0.95, 1.8, 4.0, 1.5, 0.2] for i in range(5)])

    def points(self, index: int) -> np.ndarray:
        rng = np.random.default_rng(index)
        box = self.boxes[index]
        local = rng.uniform(-0.5, 0.5, (600, 3)) * box[[4, 3, 5]]
        ground = np.c_[rng.uniform(-20, 20, (3000, 2)), np.full(3000, -1.7)]
        xyz = np.concatenate([points_from_box_frame(local, box), ground]).astype(np.float32)
        return np.c_[xyz, np.zeros(len(xyz), np.float32)]


def test_augment_points_thins_scales_and_jitters():
    rng = np.random.default_rng(0)
    points = rng.uniform(-2, 2, (20000, 3)).astype(np.float32)
    aug = Augmentation(scale=1.05, keep_search=0.7, keep_template=1.0, jitter=0.0)
    out = augment_points(points, 0.7, aug, np.random.default_rng(1))
    assert abs(len(out) / len(points) - 0.7) < 0.02
    # without jitter every kept point is an original point times the scale
    kept = np.random.default_rng(1).random(len(points)) < 0.7
    np.testing.assert_allclose(out, points[kept] * 1.05, rtol=1e-6)
    noisy = augment_points(points, 1.0, Augmentation(1.0, 1.0, 1.0, 0.02), rng)
    assert len(noisy) == len(points)
    assert abs(float(np.std(noisy - points)) - 0.02) < 0.001
    # a crop is never thinned to nothing
    assert len(augment_points(points[:1], 0.0, aug, rng)) == 1


def test_draws_stay_in_their_ranges():
    cfg = AugmentConfig(enabled=True, dropout=0.3, jitter=0.01, scale=0.05)
    rng = np.random.default_rng(2)
    draws = [draw_augmentation(rng, cfg) for _ in range(2000)]
    scales = np.array([d.scale for d in draws])
    keeps = np.array([d.keep_search for d in draws])
    assert scales.min() >= 0.95 and scales.max() <= 1.05 and scales.std() > 0.025
    assert keeps.min() >= 0.7 and keeps.max() <= 1.0


def test_config_rejects_impossible_values():
    with pytest.raises(ConfigError):
        AugmentConfig(dropout=1.0).validate()
    with pytest.raises(ConfigError):
        AugmentConfig(scale=0.6).validate()


def _sample(augment: bool, seed: int = 3):
    cfg = ExperimentConfig()
    cfg.samples.augment.enabled = augment
    settings = SampleSettings.from_config(cfg)
    sample, _ = make_sample(CarFrames(), 2, 1, np.random.default_rng(seed), settings)
    return sample


def test_sample_target_and_size_follow_the_scale():
    plain, augmented = _sample(False), _sample(True)
    # the same reference box is drawn first: the augmented target is the plain one scaled
    np.testing.assert_allclose(plain.reference, augmented.reference)
    scale = augmented.box_size[0] / plain.box_size[0]
    assert scale != 1.0 and 0.95 <= scale <= 1.05
    np.testing.assert_allclose(augmented.box_size, plain.box_size * scale, rtol=1e-5)
    np.testing.assert_allclose(augmented.gt[:3], plain.gt[:3] * scale, rtol=1e-5)
    assert augmented.gt[3] == plain.gt[3]  # yaw is unchanged by a uniform scale
    assert augmented.search.shape == plain.search.shape
    assert augmented.template.shape == plain.template.shape


def test_shift_ground_moves_only_points_below_the_box_bottom():
    from mcstn.samples.augment import shift_ground

    points = np.array([[0.0, 0.0, -0.9], [1.0, 0.0, -0.7], [0.0, 1.0, 0.5]], dtype=np.float32)
    out = shift_ground(points, -0.75, 0.06)
    np.testing.assert_allclose(out[:, 2], [-0.84, -0.7, 0.5], atol=1e-6)
    np.testing.assert_array_equal(out[:, :2], points[:, :2])
    assert shift_ground(points, -0.75, 0.0) is points
    rng = np.random.default_rng(4)
    cfg = AugmentConfig(enabled=True, ground_shift=0.1)
    shifts = np.array([draw_augmentation(rng, cfg).ground_dz for _ in range(2000)])
    assert shifts.min() >= -0.1 and shifts.max() <= 0.1 and shifts.std() > 0.05
    assert draw_augmentation(rng, AugmentConfig(enabled=True)).ground_dz == 0.0


def test_views_are_drawn_with_their_probabilities_and_only_when_asked():
    rng = np.random.default_rng(5)
    cfg = AugmentConfig(enabled=True, half_turn=0.5, mirror=1.0)
    draws = [draw_augmentation(rng, cfg) for _ in range(2000)]
    assert abs(np.mean([d.half_turn for d in draws]) - 0.5) < 0.05
    assert all(d.mirror for d in draws)
    # without views the random stream is the one configs had before the views existed
    a, b = np.random.default_rng(6), np.random.default_rng(6)
    draw = draw_augmentation(a, AugmentConfig(enabled=True))
    b.uniform(size=4)
    assert not (draw.half_turn or draw.mirror) and a.random() == b.random()
    with pytest.raises(ConfigError):
        AugmentConfig(mirror=1.5).validate()


def test_a_viewed_sample_turns_its_points_and_its_target_together():
    from mcstn.geometry import points_in_box, view_offsets

    def sample(**views):
        cfg = ExperimentConfig()
        cfg.samples.augment = AugmentConfig(enabled=True, jitter=0.0, **views)
        settings = SampleSettings.from_config(cfg)
        return make_sample(CarFrames(), 2, 1, np.random.default_rng(3), settings)[0]

    plain = sample(half_turn=0.0, mirror=0.0)
    for views in ((True, False), (False, True), (True, True)):
        viewed = sample(half_turn=float(views[0]), mirror=float(views[1]))
        np.testing.assert_allclose(viewed.reference, plain.reference)
        np.testing.assert_allclose(viewed.gt, view_offsets(plain.gt, *views), atol=1e-6)
        inside = [  # the target box still holds the car's points, as many as unturned
            points_in_box(s.search, np.r_[s.gt[:3], s.box_size, s.gt[3]]).mean()
            for s in (plain, viewed)
        ]
        assert min(inside) > 0.1 and abs(inside[0] - inside[1]) < 0.05
