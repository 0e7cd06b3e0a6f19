"""The random box offsets of training samples (design §4)."""

from __future__ import annotations

import numpy as np

from mcstn.samples.offsets import draw_previous_offset, draw_search_offset, max_search_shift

CAR = np.array([0.0, 0.0, 0.0, 1.8, 4.0, 1.5, 0.3])
PED = np.array([0.0, 0.0, 0.0, 0.6, 0.8, 1.7, 0.0])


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
