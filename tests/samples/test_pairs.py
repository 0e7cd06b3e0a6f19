"""Training samples of design §4 and the crop cache."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.data.tracklets import Tracklet
from mcstn.geometry.boxes import apply_offset, points_from_box_frame
from mcstn.geometry.crops import crop_search_region, crop_template
from mcstn.samples.pairs import (
    CropCache,
    SampleDataset,
    SampleSettings,
    ScanFrames,
    cache_region,
    collate_samples,
    draw_previous_offset,
    draw_search_offset,
    make_sample,
    max_search_shift,
    sample_rng,
)

CAR = np.array([0.0, 0.0, 0.0, 1.8, 4.0, 1.5, 0.3])
PED = np.array([0.0, 0.0, 0.0, 0.6, 0.8, 1.7, 0.0])


class FakeWorld:
    """In-memory tracking dataset: box-surface points of each object plus ground clutter."""

    name = "fake"

    def __init__(self, tracklets: list[Tracklet], points_per_object: int = 400) -> None:
        self.tracklets = tracklets
        self.points_per_object = points_per_object
        self.reads = 0

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        self.reads += 1
        frame = tracklet.frames[index]
        rng = np.random.default_rng([int(tracklet.scene), frame])
        parts = [np.c_[rng.uniform(-25, 25, (3000, 2)), np.full(3000, -1.7)]]
        for t in self.tracklets:
            if t.scene != tracklet.scene or frame not in t.frames:
                continue
            box = t.boxes[t.frames.index(frame)]
            local = rng.uniform(-0.5, 0.5, (self.points_per_object, 3)) * box[[4, 3, 5]]
            axis = rng.integers(0, 3, self.points_per_object)
            local[np.arange(len(local)), axis] = np.sign(local[np.arange(len(local)), axis]) * (
                box[[4, 3, 5]][axis] / 2 * 0.98
            )
            parts.append(points_from_box_frame(local, box))
        xyz = np.concatenate(parts).astype(np.float32)
        return np.c_[xyz, np.zeros(len(xyz), np.float32)]


def line_tracklet(scene: int, track: int, start: np.ndarray, n: int, step=(0.5, 0.1)) -> Tracklet:
    boxes = np.repeat(start[None], n, axis=0).astype(np.float64)
    boxes[:, 0] += np.arange(n) * step[0]
    boxes[:, 1] += np.arange(n) * step[1]
    boxes[:, 6] += np.arange(n) * 0.02
    return Tracklet("fake", scene, track, "Car", list(range(n)), boxes)


@pytest.fixture
def settings() -> SampleSettings:
    cfg = ExperimentConfig()
    return SampleSettings.from_config(cfg)


@pytest.fixture
def world() -> FakeWorld:
    a = line_tracklet(0, 1, np.array([5.0, 2.0, -0.95, 1.8, 4.0, 1.5, 0.2]), 6)
    b = line_tracklet(0, 2, np.array([-6.0, -3.0, -0.85, 0.6, 0.8, 1.7, 1.0]), 5, (0.2, 0.1))
    c = line_tracklet(1, 1, np.array([10.0, 0.0, -0.95, 1.8, 4.0, 1.5, -0.5]), 4)
    return FakeWorld([a, b, c])


def test_offset_statistics_match_sigma(settings):
    rng = np.random.default_rng(1)
    first = np.array(
        [draw_search_offset(rng, CAR, settings.samples.first_sigma) for _ in range(20000)]
    )
    other = np.array(
        [draw_search_offset(rng, CAR, settings.samples.other_sigma) for _ in range(20000)]
    )
    # candidate 0: limits (2, 1.8 m) are far beyond sigma, so x, y stay Gaussian
    np.testing.assert_allclose(first[:, :2].std(0), [0.32, 0.32], rtol=0.03)
    np.testing.assert_allclose(np.rad2deg(first[:, 3]).std(), 0.71, rtol=0.03)
    np.testing.assert_allclose(np.rad2deg(other[:, 3]).std(), 2.24, rtol=0.03)
    assert abs(first[:, 0].mean()) < 0.01 and abs(other[:, 1].mean()) < 0.03
    # candidates 1-3, x with sigma 1 and limit min(l, 2) = 2: P(|x| < 0.5) = Gaussian mass
    # 0.3829 plus the replaced 4.55 % drawn from U(±1) (half of which land inside ±0.5)
    expected = 0.3829 + 0.0455 * 0.5
    assert abs(np.mean(np.abs(other[:, 0]) < 0.5) - expected) < 0.015
    assert np.abs(other[:, 0]).max() <= 2.0
    assert np.abs(other[:, 2]).max() <= 0.5  # limit min(h, 0.5) = 0.5, replacement U(±0.5)


def test_replacement_rule_bounds_small_box(settings):
    rng = np.random.default_rng(2)
    draws = np.array(
        [draw_search_offset(rng, PED, settings.samples.other_sigma) for _ in range(5000)]
    )
    bound = max_search_shift(PED)
    np.testing.assert_allclose(bound, [1.0, 1.0, 0.5])
    assert np.all(np.abs(draws[:, :3]) <= bound)
    # values beyond min(l, 2) = 0.8 / min(w, 2) = 0.6 can only come from U(±1)
    beyond_x = np.abs(draws[:, 0]) > 0.8
    assert 0.03 < beyond_x.mean() < 0.2  # P(replaced) 0.42 × P(|U(±1)| > 0.8) 0.2 ≈ 0.085
    prev = np.array([draw_previous_offset(rng, (0.3, 1.5)) for _ in range(2000)])
    assert np.all(np.abs(prev[:, :3]) <= 0.3) and np.all(np.abs(np.rad2deg(prev[:, 3])) <= 1.5)
    assert np.abs(prev[:, :3]).max() > 0.29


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


def test_empty_tracklet_redraws_bounded_and_counted(settings):
    far = line_tracklet(5, 1, np.array([500.0, 500.0, 100.0, 1.8, 4.0, 1.5, 0.0]), 4)
    world = FakeWorld([far], points_per_object=0)  # no point near the object
    data = SampleDataset(world, world.tracklets, settings, seed=0)
    assert len(data) == 3 * 4
    items = [data[(0, i)] for i in range(len(data))]
    assert all(it["skipped"] == 1 for it in items)
    assert all(it["attempts"] == settings.samples.max_redraws + 1 for it in items)
    batch = collate_samples(items)
    assert batch["skipped"] == 12 and batch["size"] == 0 and batch["search"] is None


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


def test_samples_deterministic(world, settings):
    a = SampleDataset(world, world.tracklets, settings, seed=3)
    b = SampleDataset(world, world.tracklets, settings, seed=3)
    order = list(range(len(a)))[::-1]
    got_b = {i: b[(2, i)] for i in order}  # another access order
    for i in range(len(a)):
        x = a[(2, i)]
        np.testing.assert_array_equal(x["search"], got_b[i]["search"])
        np.testing.assert_array_equal(x["template"], got_b[i]["template"])
        np.testing.assert_array_equal(x["gt"], got_b[i]["gt"])
    assert not np.array_equal(a[(2, 0)]["gt"], a[(3, 0)]["gt"])  # epochs differ
    c = SampleDataset(world, world.tracklets, settings, seed=4)
    assert not np.array_equal(a[(2, 0)]["gt"], c[(2, 0)]["gt"])  # seeds differ


def test_cache_equals_direct_crops(world, settings, tmp_path):
    cache = CropCache(tmp_path / "cache", settings, "fake")
    assert cache.build(world, world.tracklets) == 3
    reads = world.reads
    assert cache.build(world, world.tracklets) == 0 and world.reads == reads  # built once
    # each scan was read once per scene and frame (tracklets of a scene share scans)
    assert reads == len({(t.scene, f) for t in world.tracklets for f in t.frames})
    direct = SampleDataset(world, world.tracklets, settings, seed=0)
    cached = SampleDataset(world, world.tracklets, settings, seed=0, cache=cache)
    reads = world.reads
    for key in [(0, i) for i in range(len(direct))] + [(1, 5), (7, 11)]:
        x, y = direct[key], cached[key]
        for name in ("search", "template", "gt", "box_size"):
            np.testing.assert_array_equal(x[name], y[name])
    assert world.reads - reads == 3 * len(direct) + 6  # only the direct dataset read scans


def test_cache_region_covers_extreme_shifts(world, settings, tmp_path):
    cache = CropCache(tmp_path, settings)
    cache.build(world, world.tracklets)
    for t in world.tracklets:
        frames = cache.frames(t)
        for i in range(len(t.frames)):
            scan = world.load_points(t, i)
            gt = t.boxes[i]
            bound = max_search_shift(gt)
            for sx in (-1, 1):
                for yaw in (0.0, np.pi / 2, 2.5):
                    ref = apply_offset(gt, [sx * bound[0], -sx * bound[1], sx * bound[2], yaw])
                    a = crop_search_region(scan, ref, settings.crop)
                    b = crop_search_region(frames.points(i), ref, settings.crop)
                    np.testing.assert_array_equal(a, b)
                    prev = apply_offset(gt, [0.3 * sx, 0.3, -0.3 * sx, np.deg2rad(1.5)])
                    np.testing.assert_array_equal(
                        crop_template(scan, prev, settings.crop),
                        crop_template(frames.points(i), prev, settings.crop),
                    )
        r, hz = cache_region(t.boxes[0], settings)
        assert r < 10.0 and hz < 3.0


def test_cache_key_changes_with_boxes(world, settings, tmp_path):
    cache = CropCache(tmp_path, settings, "fake")
    t = world.tracklets[0]
    moved = Tracklet(t.dataset, t.scene, t.track_id, t.category, t.frames, t.boxes + 0.1)
    assert cache.key(t) != cache.key(moved)
    assert cache.key(t) != CropCache(tmp_path, settings, "other").key(t)
    cache.build(world, [t])
    assert cache.has(t) and not cache.has(moved)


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
