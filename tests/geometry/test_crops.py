"""Search-region / template crops (SPEC §1) and point sampling."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.geometry.boxes import points_in_box, points_to_box_frame
from mcstn.geometry.crops import (
    CropSettings,
    crop_search_region,
    crop_template,
    sample_points,
    search_half_extent,
    template_half_extent,
)

CAR = np.array([10.0, 5.0, -1.0, 1.6, 3.9, 1.5, 0.7])


def _scan(rng: np.random.Generator, centre: np.ndarray, n: int = 20000, spread: float = 8.0):
    pts = rng.uniform(-spread, spread, (n, 4))
    pts[:, 2] = rng.uniform(-4, 4, n)
    pts[:, :3] += centre[:3]
    return pts


def _in_cube(local: np.ndarray, cube=(4.8, 4.8, 2.4)) -> np.ndarray:
    return np.all(np.abs(local) < np.asarray(cube), axis=1)


def test_search_half_extent_of_a_car():
    half = search_half_extent(CAR)
    np.testing.assert_allclose(half, [3.9 * 1.25 / 2 + 2, 1.6 * 1.25 / 2 + 2, 1.5 * 1.25 / 2 + 1])
    bus = np.array([0, 0, 0, 2.5, 12.0, 3.5, 0.0])
    np.testing.assert_allclose(search_half_extent(bus), [4.8, 2.5 * 1.25 / 2 + 2, 2.4])
    np.testing.assert_allclose(template_half_extent(CAR), [3.9 * 0.625, 1.6 * 0.625, 1.5 * 0.625])


def test_search_region_holds_exactly_the_points_in_the_grown_box(rng):
    scan = _scan(rng, CAR)
    crop = crop_search_region(scan, CAR)
    mask = points_in_box(scan, CAR, scale=1.25, margin=(2.0, 2.0, 1.0))
    expected = points_to_box_frame(scan[mask], CAR)
    expected = expected[_in_cube(expected)]
    assert len(crop) > 100 and len(crop) == len(expected)
    np.testing.assert_allclose(crop, expected, atol=1e-12)
    assert crop.shape[1] == 3  # intensity dropped


def test_search_region_is_capped_by_the_cube(rng):
    bus = np.array([-3.0, 7.0, 0.5, 2.5, 12.0, 3.5, -1.2])
    scan = _scan(rng, bus, spread=12.0)
    crop = crop_search_region(scan, bus)
    local = points_to_box_frame(scan, bus)
    grown = points_in_box(scan, bus, scale=1.25, margin=(2.0, 2.0, 1.0))
    expected = local[grown & _in_cube(local)]
    assert len(crop) == len(expected) and len(expected) < grown.sum()
    np.testing.assert_allclose(crop, expected, atol=1e-12)
    assert np.all(np.abs(crop[:, 0]) < 4.8) and np.all(np.abs(crop[:, 2]) < 2.4)


def test_template_crop(rng):
    scan = _scan(rng, CAR, spread=4.0)
    crop = crop_template(scan, CAR)
    expected = points_to_box_frame(scan[points_in_box(scan, CAR, scale=1.25)], CAR)
    assert len(crop) > 50
    np.testing.assert_allclose(crop, expected, atol=1e-12)
    settings = CropSettings(scale=1.0)
    plain = crop_template(scan, CAR, settings)
    assert len(plain) == points_in_box(scan, CAR).sum() < len(crop)


def test_sample_points_exact_count_and_deterministic(rng):
    region = crop_search_region(_scan(rng, CAR), CAR)
    a, empty_a = sample_points(region, 1024, np.random.default_rng(7))
    b, empty_b = sample_points(region, 1024, np.random.default_rng(7))
    c, _ = sample_points(region, 1024, np.random.default_rng(8))
    assert a.shape == (1024, 3) and a.dtype == np.float32
    assert not empty_a and not empty_b
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # every sample is a point of the region
    region32 = region.astype(np.float32)
    d = np.abs(a[:, None, :] - region32[None, :, :]).sum(-1).min(1)
    np.testing.assert_array_equal(d, 0.0)


def test_sample_points_fewer_points_than_count_uses_replacement():
    region = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
    out, empty = sample_points(region, 512, np.random.default_rng(0))
    assert out.shape == (512, 3) and not empty
    assert {tuple(p) for p in out.tolist()} <= {tuple(p) for p in region.tolist()}


@pytest.mark.parametrize("n", [0, 1, 2])
def test_sample_points_too_few_points_gives_zeros_and_flag(n):
    region = np.ones((n, 3))
    out, empty = sample_points(region, 1024, np.random.default_rng(0))
    assert empty
    assert out.shape == (1024, 3) and out.dtype == np.float32
    np.testing.assert_array_equal(out, 0.0)
