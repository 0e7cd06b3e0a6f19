"""Named LiDAR models and the per-scene random sensor."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.errors import DataError
from mcstn.simulator import (
    SENSOR_PRESETS,
    LidarSensor,
    RandomSensor,
    generate_world,
    render_scan,
    scene_from_boxes,
    sensor_preset,
)
from mcstn.simulator.writer import frame_labels

# (beams, top, bottom elevation in degrees) of the makers' data sheets
DATASHEET = {
    "hdl64": (64, 2.0, -24.9),
    "pandar64": (64, 15.0, -25.0),
    "hdl32": (32, 10.67, -30.67),
    "vlp32c": (32, 15.0, -25.0),
    "os1-64": (64, 16.6, -16.6),
}


@pytest.mark.parametrize("name", sorted(SENSOR_PRESETS))
def test_presets_match_their_datasheets(name):
    sensor = sensor_preset(name)
    beams, top, bottom = DATASHEET[name]
    elev = np.rad2deg(sensor.elevations)
    assert sensor.n_beams == beams == len(elev)
    assert elev[0] == pytest.approx(top, abs=1e-3) and elev[-1] == pytest.approx(bottom, abs=1e-3)
    assert np.all(np.diff(elev) < 0)  # one ring per elevation, top to bottom


def test_pandar64_is_densest_near_the_horizon():
    elev = np.rad2deg(sensor_preset("pandar64").elevations)
    near = np.abs(np.diff(elev))[(elev[1:] > -6) & (elev[1:] < 2)]
    assert np.allclose(near, 0.167, atol=1e-3) and len(near) >= 40


def test_unknown_preset_is_an_error():
    with pytest.raises(ValueError, match="hdl64"):
        sensor_preset("velodyne-9000")
    with pytest.raises(DataError):
        generate_world("/tmp/never-written", sensor="velodyne-9000")


def test_random_sensor_draws_within_ranges_and_repeats_for_a_seed():
    drawn = [RandomSensor(400).draw(np.random.default_rng(k)) for k in range(60)]
    heights = np.array([s.height for s in drawn])
    assert heights.min() >= 1.6 and heights.max() <= 2.1 and heights.std() > 0.1
    assert {s.n_beams for s in drawn} == {32, 64}
    assert len({round(float(s.elevations[0]), 4) for s in drawn}) >= 4  # several models
    assert all(0.01 <= s.range_noise <= 0.03 and 0 <= s.dropout <= 0.1 for s in drawn)
    assert all(s.n_azimuth < 600 for s in drawn)  # 400 / 2000 of each model's resolution
    again = RandomSensor(400).draw(np.random.default_rng(7))
    assert again.height == drawn[7].height and again.n_beams == drawn[7].n_beams
    assert {s.max_range for s in drawn} == {100.0, 120.0}  # each model's own


def test_a_random_sensors_max_range_replaces_every_models_and_keeps_the_draws():
    far = [RandomSensor(400, max_range=200.0).draw(np.random.default_rng(k)) for k in range(20)]
    base = [RandomSensor(400).draw(np.random.default_rng(k)) for k in range(20)]
    assert {s.max_range for s in far} == {200.0}
    assert [(s.height, s.n_beams, s.range_noise) for s in far] == [
        (s.height, s.n_beams, s.range_noise) for s in base
    ]


def test_elevation_table_must_have_one_angle_per_beam():
    with pytest.raises(ValueError, match="elevations"):
        LidarSensor(n_beams=4, elevation_table=(1.0, 0.0, -1.0))


def test_a_32_beam_sensor_sees_fewer_points_than_a_64_beam_one():
    box = np.array([12.0, 2.0, -1.73 + 0.75, 1.7, 4.2, 1.5, 0.4])
    scene = scene_from_boxes([("Car", box)])
    counts = {
        name: int((render_scan(scene, 0, sensor_preset(name, n_azimuth=800)).owner == 0).sum())
        for name in ("hdl64", "hdl32")
    }
    assert counts["hdl32"] < 0.75 * counts["hdl64"], counts


def test_label_view_all_labels_objects_behind_the_sensor():
    from mcstn.data.calibration import KittiCalibration

    front = np.array([15.0, 0.0, -1.73 + 0.75, 1.7, 4.2, 1.5, 0.0])
    behind = np.array([-12.0, 3.0, -1.73 + 0.75, 1.7, 4.2, 1.5, 0.0])
    scene = scene_from_boxes([("Car", front), ("Car", behind)])
    sensor = LidarSensor(n_azimuth=500)
    scan = render_scan(scene, 0, sensor)
    calib = KittiCalibration.default()
    camera = frame_labels(scene, 0, scan, sensor, calib, label_view="camera")
    everything = frame_labels(scene, 0, scan, sensor, calib, label_view="all")
    assert [i for i, _ in camera] == [0]
    assert [i for i, _ in everything] == [0, 1]
    assert everything[1][1].bbox == (0.0, 0.0, 0.0, 0.0)  # outside the image: no 2D box
    assert everything[0][1].bbox == camera[0][1].bbox
    with pytest.raises(ValueError):
        frame_labels(scene, 0, scan, sensor, calib, label_view="left")
