"""The crop cache of the training samples: crops from it equal crops from the scans."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.data.tracklets import Tracklet
from mcstn.geometry.boxes import apply_offset
from mcstn.geometry.crops import crop_search_region, crop_template
from mcstn.samples.cache import CropCache, cache_region
from mcstn.samples.dataset import SampleDataset
from mcstn.samples.offsets import max_search_shift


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


def test_cache_region_grows_with_the_box_shift(world, settings, tmp_path):
    from dataclasses import replace

    shifted = replace(settings, samples=replace(settings.samples, box_shift=0.3))
    box = world.tracklets[0].boxes[0]
    r0, z0 = cache_region(box, settings)
    r1, z1 = cache_region(box, shifted)
    assert r1 == pytest.approx(r0 + np.hypot(0.3, 0.3)) and z1 == z0
    t = world.tracklets[0]
    assert CropCache(tmp_path, settings).key(t) != CropCache(tmp_path, shifted).key(t)


def test_cache_region_grows_upward_and_downward_with_the_vertical_box_shift(
    world, settings, tmp_path
):
    from dataclasses import replace

    lifted = replace(settings, samples=replace(settings.samples, box_shift_z=0.2))
    box = world.tracklets[0].boxes[0]
    r0, z0 = cache_region(box, settings)
    r1, z1 = cache_region(box, lifted)
    assert r1 == r0 and z1 == pytest.approx(z0 + 0.2)
    t = world.tracklets[0]
    assert CropCache(tmp_path, settings).key(t) != CropCache(tmp_path, lifted).key(t)


def test_cache_key_changes_with_boxes(world, settings, tmp_path):
    cache = CropCache(tmp_path, settings, "fake")
    t = world.tracklets[0]
    moved = Tracklet(t.dataset, t.scene, t.track_id, t.category, t.frames, t.boxes + 0.1)
    assert cache.key(t) != cache.key(moved)
    assert cache.key(t) != CropCache(tmp_path, settings, "other").key(t)
    cache.build(world, [t])
    assert cache.has(t) and not cache.has(moved)
