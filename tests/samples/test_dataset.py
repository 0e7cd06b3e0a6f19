"""The sample dataset of design §4: skipped samples and determinism."""

from __future__ import annotations

import numpy as np

from mcstn.samples.dataset import SampleDataset, collate_samples


def test_empty_tracklet_redraws_bounded_and_counted(settings, fake_world, line_tracklet):
    far = line_tracklet(5, 1, np.array([500.0, 500.0, 100.0, 1.8, 4.0, 1.5, 0.0]), 4)
    world = fake_world([far], points_per_object=0)  # no point near the object
    data = SampleDataset(world, world.tracklets, settings, seed=0)
    assert len(data) == 3 * 4
    items = [data[(0, i)] for i in range(len(data))]
    assert all(it["skipped"] == 1 for it in items)
    assert all(it["attempts"] == settings.samples.max_redraws + 1 for it in items)
    batch = collate_samples(items)
    assert batch["skipped"] == 12 and batch["size"] == 0 and batch["search"] is None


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
