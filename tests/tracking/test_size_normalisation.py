"""Size normalisation (design §1.1): the network sees every object at ``model.reference_length``,
so a tracker with it follows a scene scaled by any factor exactly as the unscaled one."""

import numpy as np
import pytest

from mcstn.errors import ConfigError
from mcstn.tracking import Tracker

from .runs import configured, seeded_model


def _track(model, cfg, dataset, tracklet, factor: float, axes: int = 3) -> np.ndarray:
    """Boxes (T-1, 7) of ``tracklet`` in the scene scaled by ``factor`` about the sensor, along
    its first ``axes`` axes (3: all; 2: along the ground only)."""

    def scan(i):
        points = dataset.load_points(tracklet, i)
        points[:, :axes] *= factor
        return points

    first = tracklet.boxes[0].copy()
    first[:axes] *= factor
    first[3:5] *= factor
    if axes == 3:
        first[5] *= factor
    tracker = Tracker(model, cfg)
    tracker.init(scan(0), first, seed=0)
    return np.stack([tracker.track(scan(i)).box for i in range(1, len(tracklet))])


@pytest.mark.parametrize("normalised", [True, False])
def test_size_normalised_tracking_is_scale_equivariant(toy_dataset, tiny_config, normalised):
    length = "3.9" if normalised else "0"
    cfg = configured(tiny_config, f"model.reference_length={length}", "tracker.network_only=true")
    model = seeded_model(cfg)
    tracklet = toy_dataset.tracklets[0]
    plain = _track(model, cfg, toy_dataset, tracklet, 1.0)
    doubled = _track(model, cfg, toy_dataset, tracklet, 2.0)
    gap = np.abs(doubled[:, :6] - 2 * plain[:, :6]).max()
    if normalised:  # the network saw the same points and said the same, in its metres
        assert gap < 1e-5
        np.testing.assert_allclose(doubled[:, 6], plain[:, 6], atol=1e-7)
    else:  # off (the paper): the margins and the cube are the scan's metres
        assert gap > 1e-3


def test_height_kept_tracking_follows_a_scene_scaled_along_the_ground(toy_dataset, tiny_config):
    """``model.scale_height=false``: a scene stretched along the ground only gives the boxes
    stretched the same way, their heights and yaw as they were."""
    cfg = configured(
        tiny_config,
        "model.reference_length=3.9",
        "model.scale_height=false",
        "tracker.network_only=true",
    )
    model = seeded_model(cfg)
    tracklet = toy_dataset.tracklets[0]
    plain = _track(model, cfg, toy_dataset, tracklet, 1.0, axes=2)
    wide = _track(model, cfg, toy_dataset, tracklet, 2.0, axes=2)
    np.testing.assert_allclose(wide[:, [0, 1, 3, 4]], 2 * plain[:, [0, 1, 3, 4]], atol=1e-5)
    np.testing.assert_allclose(wide[:, [2, 5, 6]], plain[:, [2, 5, 6]], atol=1e-5)
    isotropic = configured(cfg, "model.scale_height=true")
    assert np.abs(_track(model, isotropic, toy_dataset, tracklet, 2.0, axes=2) - wide).max() > 1e-3


def test_height_normalised_tracking_follows_a_scene_stretched_upwards(toy_dataset, tiny_config):
    """``model.reference_height``: every box seen that tall, so a scene stretched upwards (about
    the sensor) gives the boxes stretched the same way, the rest as it was."""
    cfg = configured(
        tiny_config,
        "model.reference_length=3.9",
        "model.reference_height=1.5",
        "tracker.network_only=true",
    )
    model = seeded_model(cfg)
    tracklet = toy_dataset.tracklets[0]

    def track(factor):
        def scan(i):
            points = toy_dataset.load_points(tracklet, i)
            points[:, 2] *= factor
            return points

        first = tracklet.boxes[0].copy()
        first[[2, 5]] *= factor
        tracker = Tracker(model, cfg)
        tracker.init(scan(0), first, seed=0)
        return np.stack([tracker.track(scan(i)).box for i in range(1, len(tracklet))])

    plain, tall = track(1.0), track(2.0)
    np.testing.assert_allclose(tall[:, [2, 5]], 2 * plain[:, [2, 5]], atol=1e-5)
    np.testing.assert_allclose(tall[:, [0, 1, 3, 4, 6]], plain[:, [0, 1, 3, 4, 6]], atol=1e-5)


def test_reference_height_needs_reference_length(tiny_config):
    with pytest.raises(ConfigError, match="reference_height"):
        configured(tiny_config, "model.reference_height=1.5")


def test_max_height_must_not_be_negative(tiny_config):
    with pytest.raises(ConfigError, match="max_height"):
        configured(tiny_config, "model.max_height=-1")


def test_a_run_may_not_change_the_networks_reference_length(tiny_config):
    from mcstn.model.checkpoints import network_config_for_run

    network = configured(tiny_config, "model.reference_length=3.9")
    run = configured(tiny_config, "model.reference_length=4.4")
    with pytest.raises(ConfigError, match="reference_length"):
        network_config_for_run(network, run, ["model.reference_length"])
    kept = network_config_for_run(network, tiny_config, [])
    assert kept.model.reference_length == 3.9
