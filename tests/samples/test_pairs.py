"""Training samples of design §4: one (template, search) pair."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.geometry.boxes import apply_offset
from mcstn.geometry.crops import crop_search_region, crop_template
from mcstn.samples.dataset import SampleDataset
from mcstn.samples.pairs import ScanFrames, make_sample, sample_rng
from mcstn.samples.settings import SampleSettings


def test_sample_target_is_gt_in_reference_frame(world, settings):
    frames = ScanFrames(world, world.tracklets[0])
    for candidate in range(4):
        sample, attempts = make_sample(
            frames, 3, candidate, sample_rng(0, 0, 0, candidate), settings
        )
        assert sample is not None and attempts == 1
        assert sample.search.shape == (1024, 3) and sample.template.shape == (512, 3)
        assert sample.search.dtype == np.float32 and sample.gt.dtype == np.float32
        gt, ref = world.tracklets[0].boxes[3], sample.reference
        # independent check of the frame change: rotate the centre difference by -yaw_ref
        c, s = np.cos(ref[6]), np.sin(ref[6])
        d = gt[:3] - ref[:3]
        expected = [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2], gt[6] - ref[6]]
        np.testing.assert_allclose(sample.gt, expected, atol=1e-5)
        np.testing.assert_allclose(sample.box_size, gt[3:6], atol=1e-6)
        # moving the reference by the target recovers the GT box
        back = apply_offset(ref, sample.gt.astype(np.float64))
        np.testing.assert_allclose(back, gt, atol=1e-5)
        # most search points of the object lie in the target box (search frame)
        local = sample.search - sample.gt[:3]
        cy, sy = np.cos(sample.gt[3]), np.sin(sample.gt[3])
        lx, ly = cy * local[:, 0] + sy * local[:, 1], -sy * local[:, 0] + cy * local[:, 1]
        inside = (np.abs(lx) < 2.05) & (np.abs(ly) < 0.95) & (np.abs(local[:, 2]) < 0.8)
        assert inside.mean() > 0.2
        # template points lie inside the boxes ×1.25 (canonical frames)
        assert np.all(np.abs(sample.template) <= np.array([2.5, 1.125, 0.9375]) + 0.3 + 1e-4)


class EdgeCluster:
    """15 points at the box centre + 10 points 4.3 m ahead (inside the 4.5 m search half
    extent of an unshifted car box): a shift dx < -0.2 m leaves the search with 15 points."""

    def __init__(self) -> None:
        self.boxes = np.zeros((3, 7))
        self.boxes[:, 3:6] = (1.8, 4.0, 1.5)
        rng = np.random.default_rng(0)
        centre = rng.uniform(-0.05, 0.05, (15, 3))
        edge = np.c_[np.full(10, 4.3), rng.uniform(-0.05, 0.05, (10, 2))]
        self.scan = np.concatenate([centre, edge]).astype(np.float32)

    def points(self, index: int) -> np.ndarray:
        return self.scan


def test_few_points_redrawn_then_accepted(settings):
    frames = EdgeCluster()
    attempts = []
    for i in range(300):
        sample, n = make_sample(frames, 1, 1, sample_rng(0, 0, 0, i), settings)
        assert sample is not None  # P(11 failures in a row) ~ 0.42^11
        attempts.append(n)
        kept = crop_search_region(frames.scan, sample.reference, settings.crop)
        assert len(kept) == 25  # accepted only with the edge cluster inside
    # failure probability per draw ~ P(dx < -0.2) = 0.42 -> mean attempts ~ 1 / 0.58
    assert 1.5 < np.mean(attempts) < 1.95 and max(attempts) > 2


def test_frame_zero_samples_follow_the_release(world):
    plain = SampleSettings.from_config(ExperimentConfig())
    cfg = ExperimentConfig()
    cfg.samples.first_frame_samples = True
    release = SampleSettings.from_config(cfg)
    frames_per_tracklet = [len(t.frames) for t in world.tracklets]  # 6, 5, 4
    assert len(SampleDataset(world, world.tracklets, plain)) == 4 * (sum(frames_per_tracklet) - 3)
    dataset = SampleDataset(world, world.tracklets, release)
    assert len(dataset) == 4 * sum(frames_per_tracklet)
    assert dataset.index[0].tolist() == [0, 0, 0]  # tracklet 0, frame 0, candidate 0
    # frame 0: search frame = template frame, previous box = first box; candidate 0's
    # template is the first crop twice (first box + previous box = the same GT box)
    tracklet = world.tracklets[0]
    frames = ScanFrames(world, tracklet)
    sample, _ = make_sample(frames, 0, 0, sample_rng(0, 0, 0, 0), release)
    first = tracklet.boxes[0]
    back = apply_offset(sample.reference, sample.gt.astype(np.float64))
    np.testing.assert_allclose(back, first, atol=1e-5)
    crop = crop_template(world.load_points(tracklet, 0), first, release.crop)
    gap = np.linalg.norm(sample.template[:, None, :] - crop[None, :, :3], axis=2).min(axis=1)
    assert gap.max() < 1e-5  # every template point is a point of the first crop
    with pytest.raises(ValueError):
        make_sample(frames, -1, 0, sample_rng(0, 0, 0, 0), release)


def test_box_shift_moves_every_box_by_one_draw_in_its_own_frame():
    from mcstn.geometry.boxes import boxes_to_box_frame
    from mcstn.samples.pairs import shift_boxes

    boxes = np.array([[5.0, 2.0, -1.0, 1.8, 4.0, 1.5, 0.3], [9.0, -1.0, -0.9, 1.8, 4.0, 1.5, 2.0]])
    rng = np.random.default_rng(3)
    assert shift_boxes(boxes, rng, 0.0) is boxes  # off: no draw either
    assert rng.uniform() == np.random.default_rng(3).uniform()
    moved = shift_boxes(boxes, np.random.default_rng(3), 0.3)
    np.testing.assert_array_equal(moved[:, 2:], boxes[:, 2:])  # z, size, yaw kept
    dl, dw = np.random.default_rng(3).uniform(-0.3, 0.3, size=2)
    for before, after in zip(boxes, moved, strict=True):
        local = boxes_to_box_frame(after, before)  # the moved centre in the old box's frame
        np.testing.assert_allclose(local[:2], [dl, dw], atol=1e-12)


def test_vertical_box_shift_moves_every_box_up_or_down_by_one_draw():
    from mcstn.samples.pairs import shift_boxes

    boxes = np.array([[5.0, 2.0, -1.0, 1.8, 4.0, 1.5, 0.3], [9.0, -1.0, -0.9, 1.8, 4.0, 1.5, 2.0]])
    lifted = shift_boxes(boxes, np.random.default_rng(4), 0.0, 0.2)
    dz = np.random.default_rng(4).uniform(-0.2, 0.2)  # the one draw, nothing drawn before it
    np.testing.assert_allclose(lifted[:, 2], boxes[:, 2] + dz, atol=1e-12)
    np.testing.assert_array_equal(np.delete(lifted, 2, axis=1), np.delete(boxes, 2, axis=1))
    both = shift_boxes(boxes, np.random.default_rng(4), 0.3, 0.2)
    flat = shift_boxes(boxes, np.random.default_rng(4), 0.3)  # dl, dw drawn first, as before
    np.testing.assert_array_equal(both[:, :2], flat[:, :2])
    assert abs(both[0, 2] - boxes[0, 2]) <= 0.2 and both[0, 2] == pytest.approx(
        both[1, 2] - boxes[1, 2] + boxes[0, 2]
    )


def test_vertical_box_shift_sample_targets_the_lifted_label(world, settings):
    """The target is the lifted box in the reference frame, and the template is cropped
    around the lifted boxes: the object's points sit lower in it by the draw."""
    from dataclasses import replace

    from mcstn.samples.pairs import shift_boxes

    lifted = replace(settings, samples=replace(settings.samples, box_shift_z=0.15))
    tracklet = world.tracklets[0]
    frames = ScanFrames(world, tracklet)
    draws, heights = [], []
    for i in range(30):
        sample, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), lifted)
        moved = shift_boxes(tracklet.boxes, sample_rng(0, 0, 0, i), 0.0, 0.15)
        back = apply_offset(sample.reference, sample.gt.astype(np.float64))
        np.testing.assert_allclose(back, moved[3], atol=1e-5)
        draws.append(moved[3, 2] - tracklet.boxes[3, 2])
        heights.append(float(sample.template[:, 2].max()))  # the roof, template box frame (m)
    draws = np.array(draws)
    assert np.abs(draws).max() <= 0.15 and draws.min() < -0.05 and draws.max() > 0.05
    slope = np.polyfit(draws, heights, 1)[0]  # a box lifted by d sees its roof d lower
    assert -1.2 < slope < -0.8


def test_box_shift_sample_is_the_shifted_label_seen_from_the_template(world, settings):
    """With a shift the target is the moved box in the reference frame, and the template
    crops come from the moved boxes: the object's points sit off the template's centre."""
    from dataclasses import replace

    from mcstn.samples.pairs import shift_boxes

    shifted = replace(settings, samples=replace(settings.samples, box_shift=0.4))
    tracklet = world.tracklets[0]
    frames = ScanFrames(world, tracklet)
    offsets = []
    for i in range(40):
        sample, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), shifted)
        moved = shift_boxes(tracklet.boxes, sample_rng(0, 0, 0, i), 0.4)
        back = apply_offset(sample.reference, sample.gt.astype(np.float64))
        np.testing.assert_allclose(back, moved[3], atol=1e-5)
        dl = boxes_to_box_frame_x(moved[3], tracklet.boxes[3])
        offsets.append(dl)
        assert abs(dl) <= 0.4 + 1e-9
    assert np.std(offsets) > 0.1  # the shifts vary between samples


def boxes_to_box_frame_x(box: np.ndarray, reference: np.ndarray) -> float:
    from mcstn.geometry.boxes import boxes_to_box_frame

    return float(boxes_to_box_frame(box, reference)[0])


def test_size_normalised_sample_sees_every_car_at_the_reference_length(world, settings):
    """Design §1.1: with ``model.reference_length`` the target and the box size are the ones of
    the scene scaled so that the car is that long; the same draws pick the same reference box."""
    frames = ScanFrames(world, world.tracklets[0])  # a 4.0 m car
    on = dataclasses.replace(
        settings, crop=dataclasses.replace(settings.crop, reference_length=3.2)
    )
    factor = 3.2 / 4.0
    for candidate in range(4):
        plain, _ = make_sample(frames, 3, candidate, sample_rng(0, 0, 0, candidate), settings)
        seen, _ = make_sample(frames, 3, candidate, sample_rng(0, 0, 0, candidate), on)
        np.testing.assert_allclose(seen.reference, plain.reference)  # same offsets drawn
        np.testing.assert_allclose(seen.box_size, plain.box_size * factor, rtol=1e-6)
        np.testing.assert_allclose(seen.box_size[1], 3.2, rtol=1e-6)
        np.testing.assert_allclose(seen.gt[:3], plain.gt[:3] * factor, atol=1e-6)
        np.testing.assert_allclose(seen.gt[3], plain.gt[3], atol=1e-7)  # yaw is not scaled
        # the template: the car's points inside its box x1.25 as seen, 3.2 m long
        assert 3.2 * 1.25 / 2 * 0.9 < np.abs(seen.template[:, 0]).max() < 3.2 * 1.25 / 2 + 1e-4


def test_a_negative_box_shift_is_refused_with_its_key():
    from mcstn.config import from_dict
    from mcstn.errors import ConfigError

    with pytest.raises(ConfigError, match="samples.*box_shift"):
        from_dict(ExperimentConfig, {"samples": {"box_shift": -0.2}})


def test_sparse_search_thins_the_search_region_and_keeps_the_target(world, settings):
    """samples.sparse_search (design §4.10): the thinned share's search region holds at most
    min_points distinct points (all zero below 3, as an empty region at tracking time); the
    target is the same pair's."""
    frames = ScanFrames(world, world.tracklets[0])
    thinned = dataclasses.replace(
        settings, samples=dataclasses.replace(settings.samples, sparse_search=1.0)
    )
    distinct = []
    for i in range(60):
        plain, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), settings)
        sparse, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), thinned)
        np.testing.assert_array_equal(sparse.gt, plain.gt)
        np.testing.assert_array_equal(sparse.reference, plain.reference)
        n = len(np.unique(sparse.search, axis=0))
        assert n <= settings.samples.min_points
        if n == 1:
            assert not sparse.search.any()  # fewer than 3 points: the all-zero region
        distinct.append(n)
        assert len(np.unique(plain.search, axis=0)) > 100
        np.testing.assert_array_equal(sparse.template.shape, plain.template.shape)
    assert min(distinct) == 1 and max(distinct) >= 15  # U{0..20}: the empty and the sparse
    only_template = dataclasses.replace(
        settings, samples=dataclasses.replace(settings.samples, sparse_template=1.0)
    )
    for i in range(20):
        sample, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), only_template)
        assert len(np.unique(sample.template, axis=0)) <= settings.samples.min_points
        assert len(np.unique(sample.search, axis=0)) > 100


def test_a_sparse_search_share_outside_0_1_is_refused_with_its_key():
    from mcstn.config.schema import ConfigError, SampleConfig

    with pytest.raises(ConfigError, match="samples.sparse_search"):
        SampleConfig(sparse_search=1.5).validate()
    with pytest.raises(ConfigError, match="samples.sparse_template"):
        SampleConfig(sparse_template=-0.1).validate()
