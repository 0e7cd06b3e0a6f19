"""A real car driven past the object in a training pair's search scan (design §4.9)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mcstn.geometry.boxes import apply_offset, boxes_to_box_frame, points_in_box
from mcstn.samples.distractors import densest_views, passer_beside, with_passer_beside
from mcstn.samples.pairs import ScanFrames, make_sample, sample_rng

BOX = np.array([12.0, 4.0, -0.9, 1.8, 4.4, 1.5, 0.2])


def test_a_passer_is_beside_the_object_on_the_sensors_side(rng, seen_car):
    for _ in range(50):
        passer = passer_beside(BOX, seen_car, rng)
        local = boxes_to_box_frame(passer, BOX)
        gap = -local[1] - BOX[3] / 2 - seen_car.size[0] / 2  # the sensor is on the -y side
        assert 0.3 - 1e-9 <= gap <= 1.2 + 1e-9
        assert abs(local[0]) <= 6.0
        assert passer[2] - passer[5] / 2 == pytest.approx(BOX[2] - BOX[5] / 2)
        np.testing.assert_allclose(passer[3:6], seen_car.size)


def test_the_passer_is_drawn_in_unless_the_lane_is_solid(rng, seen_car):
    road = np.column_stack([rng.uniform(0, 30, (2000, 2)) - [0, 15], np.full(2000, -1.7)])
    drawn = with_passer_beside(road, BOX, [seen_car], rng)
    assert len(drawn) >= len(road) + len(seen_car.points) - 400  # it hides some road
    assert drawn.shape[1] == 4
    wall = np.column_stack(
        [rng.uniform(4, 20, 20000), rng.uniform(0.5, 2.2, 20000), rng.uniform(-1.0, 1.0, 20000)]
    )  # a wall filling the lane on the sensor's side
    blocked = with_passer_beside(wall, BOX, [seen_car], rng)
    assert len(blocked) == len(wall)


def test_a_share_of_samples_sees_a_passing_car_and_the_rest_are_unchanged(
    world, settings, seen_car
):
    tracklet = world.tracklets[0]
    frames = ScanFrames(world, tracklet)
    with_passers = replace(
        settings, samples=replace(settings.samples, passers=1.0), passer_shapes=(seen_car,)
    )
    off = replace(settings, samples=replace(settings.samples, passers=1.0))  # no shapes given
    for i in range(6):
        plain, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), settings)
        same, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), off)
        np.testing.assert_array_equal(plain.search, same.search)
        passed, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), with_passers)
        again, _ = make_sample(frames, 3, 1, sample_rng(0, 0, 0, i), with_passers)
        np.testing.assert_array_equal(passed.search, again.search)  # one seed, one sample
        back = apply_offset(passed.reference, passed.gt.astype(np.float64))
        np.testing.assert_allclose(back, tracklet.boxes[3], atol=1e-5)  # still the object
    # with every sample passed, the search scans hold the passer's intensity-0.2 points
    scan = with_passer_beside(
        frames.points(3), tracklet.boxes[3], [seen_car], sample_rng(0, 0, 0, 9)
    )
    assert (scan[:, 3] == np.float32(0.2)).sum() > 0.5 * len(seen_car.points)


def test_densest_views_take_the_cars_with_most_points(world):
    views = densest_views(world, world.tracklets, 1)
    assert len(views) == 1
    counts = [
        max(
            int(points_in_box(world.load_points(t, i)[:, :3], t.boxes[i]).sum())
            for i in range(len(t))
        )
        for t in world.tracklets
    ]
    assert 0.7 * max(counts) <= len(views[0].points) <= max(counts)


def test_a_share_of_passers_outside_zero_to_one_is_refused():
    from mcstn.config.schema import RealPairsConfig, SampleConfig
    from mcstn.errors import ConfigError

    with pytest.raises(ConfigError, match="passers"):
        SampleConfig(passers=1.5).validate()
    with pytest.raises(ConfigError, match="passers"):
        RealPairsConfig(passers=-0.1).validate()
