"""Search-region / template crops (design §1) and point sampling."""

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
    size_factor,
    size_scales,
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


def _reference_crop(points: np.ndarray, box: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The crop by its definition: every point to the box frame, then the strict test."""
    local = points_to_box_frame(points, box)
    return local[np.all(np.abs(local) < half, axis=1)]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_window_crops_equal_full_scan_crops(dtype):
    """Crops that read a tracking window return the same points, in the same order and with
    the same values, as crops of the full scan and as the crop's definition; a box whose
    region leaves the window falls back to the full scan."""
    from mcstn.geometry.crops import tracking_window

    rng = np.random.default_rng(3)
    settings = CropSettings()
    for trial in range(40):
        reference = CAR.copy()
        reference[[0, 1, 6]] += rng.normal(0, [3.0, 3.0, 1.0])
        scan = _scan(rng, reference, n=6000).astype(dtype)
        window = tracking_window(scan, reference, settings)
        assert len(window) < len(scan)
        # new boxes near the reference (covered by the window) and far away (fall back)
        shift = rng.normal(0, 1.0 if trial % 4 else 12.0, 3)
        new_box = reference.copy()
        new_box[:3] += shift
        new_box[6] += rng.normal(0, 0.5)
        for crop, box, half in (
            (crop_search_region, reference, search_half_extent(reference, settings)),
            (crop_template, new_box, template_half_extent(new_box, settings)),
        ):
            full = crop(scan, box, settings)
            windowed = crop(scan, box, settings, window)
            np.testing.assert_array_equal(windowed, full)
            np.testing.assert_array_equal(full, _reference_crop(scan, box, half))


# ----------------------------------------------------------------------------- size normalisation


def _scaled_scene(points: np.ndarray, box: np.ndarray, factor: float):
    """The scene scaled by ``factor`` about ``box``'s centre: points and the box."""
    scaled = points[:, :3].astype(np.float64).copy()
    scaled = box[:3] + factor * (scaled - box[:3])
    big = box.copy()
    big[3:6] *= factor
    return scaled, big


def test_size_factor_known_answers():
    long_car = CAR.copy()
    long_car[4] = 4.45
    assert size_factor(long_car) == 1.0  # off: the paper
    on = CropSettings(reference_length=3.9)
    assert size_factor(long_car, on) == pytest.approx(3.9 / 4.45)
    assert size_factor(CAR, on) == pytest.approx(1.0)


def test_size_scales_leave_the_height_where_scale_height_is_off():
    long_car = CAR.copy()
    long_car[4] = 4.45
    f = 3.9 / 4.45
    np.testing.assert_allclose(size_scales(long_car, CropSettings(reference_length=3.9)), [f] * 3)
    flat = CropSettings(reference_length=3.9, scale_height=False)
    np.testing.assert_allclose(size_scales(long_car, flat), [f, f, 1.0])
    np.testing.assert_array_equal(size_scales(long_car, CropSettings(scale_height=False)), 1.0)
    tall = CropSettings(reference_length=3.9, reference_height=1.5)  # every box 1.5 m tall
    np.testing.assert_allclose(size_scales(long_car, tall), [f, f, 1.5 / long_car[5]])


def test_max_height_scales_only_boxes_taller_than_it():
    """``max_height`` with the height unscaled: a van (5 m long, 2.2 m tall) is seen 1.8 m
    tall, a car under it keeps its height; off (0), with the height scaled or without size
    normalisation it changes nothing."""
    van, car = CAR.copy(), CAR.copy()
    van[3:6] = (1.9, 5.0, 2.2)
    car[3:6] = (1.6, 4.45, 1.5)
    capped = CropSettings(reference_length=3.9, scale_height=False, max_height=1.8)
    np.testing.assert_allclose(size_scales(van, capped), [3.9 / 5.0, 3.9 / 5.0, 1.8 / 2.2])
    np.testing.assert_allclose(size_scales(car, capped), [3.9 / 4.45, 3.9 / 4.45, 1.0])
    flat = CropSettings(reference_length=3.9, scale_height=False)
    np.testing.assert_array_equal(size_scales(van, flat)[2], 1.0)
    iso = CropSettings(reference_length=3.9, max_height=1.8)
    np.testing.assert_allclose(size_scales(van, iso), [3.9 / 5.0] * 3)
    np.testing.assert_array_equal(
        size_scales(van, CropSettings(max_height=1.8, scale_height=False)), 1.0
    )


@pytest.mark.parametrize("length", [3.2, 4.45, 7.5])
def test_height_kept_crops_are_the_crops_of_the_scene_scaled_across(length):
    """``scale_height=False``: the crop of the scene scaled along the ground only (about the
    box's centre), its heights the scan's metres."""
    rng = np.random.default_rng(4)
    box = CAR.copy()
    box[4] = length
    scan = _scan(rng, box, spread=10.0)
    flat, off = CropSettings(reference_length=3.9, scale_height=False), CropSettings()
    factor = 3.9 / length
    scaled = scan[:, :3].astype(np.float64).copy()
    scaled[:, :2] = box[:2] + factor * (scaled[:, :2] - box[:2])
    big = box.copy()
    big[3:5] *= factor
    for crop in (crop_search_region, crop_template):
        seen = crop(scan, box, flat)
        plain = crop(scaled, big, off)
        assert len(seen) == len(plain) > 50
        np.testing.assert_allclose(seen, plain, atol=1e-4)
    scales = np.array([factor, factor, 1.0])
    np.testing.assert_allclose(
        search_half_extent(box, flat), search_half_extent(big, off) / scales, rtol=1e-12
    )
    np.testing.assert_allclose(
        template_half_extent(box, flat), template_half_extent(big, off) / scales, rtol=1e-12
    )


@pytest.mark.parametrize("length", [3.2, 4.45, 7.5])
def test_size_normalised_crops_are_the_crops_of_the_scaled_scene(length):
    """Design §1.1: a crop under size normalisation is the plain crop of the scene scaled about
    the box's centre so that the box is ``reference_length`` long (margins and the cube in the
    network's metres, a long box's cube cap included)."""
    rng = np.random.default_rng(3)
    box = CAR.copy()
    box[4] = length
    scan = _scan(rng, box, spread=10.0)
    on, off = CropSettings(reference_length=3.9), CropSettings()
    factor = 3.9 / length
    scaled, big = _scaled_scene(scan, box, factor)
    np.testing.assert_allclose(big[4], 3.9)
    for crop in (crop_search_region, crop_template):
        seen = crop(scan, box, on)
        plain = crop(scaled, big, off)
        assert len(seen) == len(plain) > 50
        np.testing.assert_allclose(seen, plain, atol=1e-4)
        assert np.all(_in_cube(seen, np.asarray(on.cube) + 1e-4))
    # the regions in the scan's metres: the network's extents over the factor
    np.testing.assert_allclose(
        search_half_extent(box, on), search_half_extent(big, off) / factor, rtol=1e-12
    )
    np.testing.assert_allclose(
        template_half_extent(box, on), template_half_extent(big, off) / factor, rtol=1e-12
    )
