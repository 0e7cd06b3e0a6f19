"""scripts/template_height_probe.py: lifting every box of a step by s with the points kept is
the same step as lowering the points by s (the crops are in the boxes' frame), and ``follows``
reads 1 for answers that keep their error and 0 for answers that stay where they were."""

import numpy as np
import pytest

from .runs import seeded_model


@pytest.fixture(scope="module")
def probe(repo_script):
    return repo_script("template_height_probe")


class PointsLifted:
    """A dataset whose scans are moved up by ``rise`` metres, its boxes kept."""

    def __init__(self, dataset, rise: float) -> None:
        self.dataset, self.rise, self.tracklets = dataset, rise, dataset.tracklets

    def load_points(self, tracklet, index):
        points = self.dataset.load_points(tracklet, index)
        points[:, 2] += np.float32(self.rise)
        return points


def test_lifting_the_boxes_is_lowering_the_points(probe, toy_dataset, tiny_config):
    model = seeded_model(tiny_config)
    errors = probe.step_errors(model, tiny_config, toy_dataset, shifts=(-0.2, 0.0), steps=2)
    assert len(errors[0.0]) == len(errors[-0.2]) > 5
    lifted = probe.step_errors(model, tiny_config, PointsLifted(toy_dataset, 0.2), (0.0,), 2)
    np.testing.assert_allclose(lifted[0.0], errors[-0.2], atol=2e-3)
    assert np.abs(errors[0.0] - errors[-0.2]).max() > 1e-3  # the lift changes the answers


def test_follows_known_answers(probe):
    shifts = (-0.2, 0.0, 0.2)
    assert probe.follows({s: np.full(4, 0.1) for s in shifts}) == pytest.approx(1.0)
    assert probe.follows({s: np.full(4, 0.1 - s) for s in shifts}) == pytest.approx(0.0)
    assert probe.follows(
        {s: np.array([0.1 - s / 2, 0.3 - s / 2]) for s in shifts}
    ) == pytest.approx(0.5)
