"""Success / Precision of design §7."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.evaluation.metrics import (
    PRECISION_THRESHOLDS,
    SUCCESS_THRESHOLDS,
    precision,
    precision_curve,
    success,
    success_curve,
    success_precision,
)


def test_thresholds():
    assert len(SUCCESS_THRESHOLDS) == 21 and len(PRECISION_THRESHOLDS) == 21
    np.testing.assert_allclose(SUCCESS_THRESHOLDS, np.arange(21) * 0.05, atol=1e-12)
    np.testing.assert_allclose(PRECISION_THRESHOLDS, np.arange(21) * 0.1, atol=1e-12)


def test_perfect_tracking():
    s, p = success_precision(np.ones(10), np.zeros(10))
    assert s == pytest.approx(100.0) and p == pytest.approx(100.0)


def test_all_iou_zero_counts_only_the_first_threshold():
    # fraction is 1 at t = 0 and 0 from t = 0.05 on: trapezoid area 0.05 / 2
    assert success(np.zeros(7)) == pytest.approx(2.5)


def test_precision_far_away_is_zero():
    assert precision(np.full(5, 3.0)) == pytest.approx(0.0)
    # exactly 2 m counts only at d = 2 (<=): area 0.1 / 2, × 100 / 2
    assert precision(np.full(5, 2.0)) == pytest.approx(2.5)


def test_hand_computed_mixed_example():
    # IoU 0.5 and 1.0: fraction 1 for t <= 0.5 (>=), 0.5 above.
    # area = 0.5 + (1 + 0.5) / 2 * 0.05 + 0.45 * 0.5 = 0.7625
    # distances 0.05 and 1.0 m: fraction 0 at 0, 0.5 on [0.1, 0.9], 1 from 1.0 (<=).
    # area = 0.025 + 0.4 + 0.075 + 1.0 = 1.5 -> 1.5 * 100 / 2 = 75
    s, p = success_precision([0.5, 1.0], [0.05, 1.0])
    assert s == pytest.approx(76.25)
    assert p == pytest.approx(75.0)


def test_curves():
    x, y = success_curve([0.0, 0.32, 0.77, 1.0])
    assert x.shape == y.shape == (21,)
    assert y[0] == 1.0 and y[-1] == 0.25
    assert np.all(np.diff(y) <= 0)
    assert y[7] == 0.5  # t = 0.35: 0.77 and 1.0
    xd, yd = precision_curve([0.0, 0.45, 1.5, 5.0])
    assert xd[-1] == pytest.approx(2.0)
    assert yd[0] == 0.25 and yd[-1] == 0.75 and np.all(np.diff(yd) >= 0)
    assert yd[5] == 0.5  # d = 0.5 m


def test_matches_direct_trapezoid_on_random_data():
    rng = np.random.default_rng(0)
    ious, dist = rng.uniform(0, 1, 300), rng.exponential(0.8, 300)
    t = np.linspace(0, 1, 21)
    d = np.linspace(0, 2, 21)
    fs = np.array([(ious >= v).mean() for v in t])
    fp = np.array([(dist <= v).mean() for v in d])
    ref_s = np.sum((fs[1:] + fs[:-1]) / 2 * np.diff(t)) * 100
    ref_p = np.sum((fp[1:] + fp[:-1]) / 2 * np.diff(d)) * 100 / 2
    s, p = success_precision(ious, dist)
    assert s == pytest.approx(ref_s, abs=1e-10) and p == pytest.approx(ref_p, abs=1e-10)


def test_empty_input_is_zero_not_nan():
    assert success_precision([], []) == (0.0, 0.0)
    _, y = success_curve([])
    assert y.shape == (21,) and np.all(y == 0)


def test_nan_counts_as_failure_and_lengths_must_match():
    assert success([np.nan]) == 0.0
    assert precision([np.nan, 0.0]) == pytest.approx(50.0)
    with pytest.raises(ValueError):
        success_precision([1.0, 1.0], [0.0])
