"""scripts/empty_region_probe.py measures what the tracker does with an empty search region:
the network-only tracker, given an unseen car (no points in its first box nor in the next
scan), moves its box by exactly the offset the probe decodes (design §4.10)."""

import numpy as np
import pytest

from mcstn.geometry.boxes import apply_offset
from mcstn.tracking import Tracker

from .runs import configured, seeded_model


@pytest.fixture(scope="module")
def empty_region_probe(repo_script):
    return repo_script("empty_region_probe")


def test_the_probe_decodes_the_network_only_trackers_step(empty_region_probe, tiny_config):
    cfg = configured(tiny_config, "tracker.network_only=true")
    model = seeded_model(cfg)
    w, length, h = empty_region_probe.CAR
    first = np.array([12.0, -3.0, -0.8, w, length, h, 0.4])
    far_away = np.array([[80.0, 40.0, 0.0]], dtype=np.float32)  # nothing near the car
    tracker = Tracker(model, cfg)
    tracker.init(far_away, first, seed=0)
    box = tracker.track(far_away).box
    templates = empty_region_probe.templates(cfg.model.template_points)
    assert templates["dense template"].shape == (cfg.model.template_points, 3)
    assert np.all(np.abs(templates["dense template"]) <= np.array([length, w, h]) / 2)
    offset, score = empty_region_probe.probe(model, cfg.model, templates["empty template"])
    assert offset.shape == (4,) and 0.0 <= score <= 1.0
    assert np.hypot(*offset[:2]) > 0.01  # an untrained network steps from nothing too
    np.testing.assert_allclose(box, apply_offset(first, offset), atol=1e-4)
