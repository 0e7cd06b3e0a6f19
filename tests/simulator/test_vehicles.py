"""Car and van bodies: shaped as a LiDAR sees real ones, always inside their label box."""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import points_to_box_frame
from mcstn.simulator import LidarSensor, object_parts, render_scan, scene_from_boxes
from mcstn.simulator.vehicles import GLASS_ALBEDO, TYRE_ALBEDO, vehicle_style

CAR = (1.7, 4.4, 1.5)  # w, l, h


def _extent(prims):
    """Half extents of each part along the canonical axes (m)."""
    return np.einsum("mij,mj->mi", np.abs(prims.rot), prims.half)


def test_every_body_type_lies_inside_its_box_with_margins():
    for k in range(40):
        rng = np.random.default_rng(k)
        cls = "Van" if k % 5 == 0 else "Car"
        size = (1.95, 5.0, 2.2) if cls == "Van" else CAR
        style = vehicle_style(cls, rng)
        prims = object_parts(cls, size, style=style)
        ext = _extent(prims)
        half = np.array([size[1], size[0], size[2]]) / 2
        assert np.all(np.abs(prims.centres) + ext <= half + 1e-6)
        # the car is shorter and narrower than its label box (labelling slack, mirrors)
        reach = (np.abs(prims.centres) + ext).max(0)
        assert reach[0] <= half[0] - min(style["margin_x"], 0.04) + 1e-6
        assert reach[1] <= half[1] - min(style["margin_y"], 0.04) + 1e-6


def test_body_starts_above_the_ground_and_only_tyres_reach_it():
    style = vehicle_style("Car", np.random.default_rng(3))
    prims = object_parts("Car", CAR, style=style)
    bottoms = prims.centres[:, 2] - _extent(prims)[:, 2] + CAR[2] / 2  # metres above ground
    tyres = prims.albedo == TYRE_ALBEDO
    assert tyres.sum() == 4 and np.all(bottoms[tyres] < 0.05)
    assert np.all(bottoms[~tyres] >= 0.09 * CAR[2] - 1e-6)
    glass = prims.albedo == GLASS_ALBEDO
    assert glass.any() and np.all(prims.porosity[glass] >= 0.5)  # see-through windows


def test_car_points_are_few_at_the_ends_and_none_at_the_bottom():
    """Real cars (issue #18): points start 5-9 % of the height up; few in the end 10 %."""
    sensor = LidarSensor()
    fractions_end, lows = [], []
    for k, yaw in enumerate(np.linspace(0.3, 2.8, 6)):
        box = np.array([9.0, 3.0, -1.73 + CAR[2] / 2, *CAR, yaw])
        scene = scene_from_boxes([("Car", box)], seed=k)
        scan = render_scan(scene, 0, sensor)
        local = points_to_box_frame(scan.points[scan.owner == 0, :3], box)
        local /= np.array([CAR[1], CAR[0], CAR[2]])
        fractions_end.append(np.mean(np.abs(local[:, 0]) > 0.4))
        lows.append(np.percentile(local[:, 2] + 0.5, 2))
    assert np.median(fractions_end) < 0.35
    assert np.median(lows) > 0.02
