import numpy as np
import pytest
import torch

from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.data.tracklets import Tracklet
from mcstn.errors import ConfigError
from mcstn.evaluation.diagnose import (
    DiagnosticOptions,
    baseline_boxes,
    collect_objects,
    diagnose_dataset,
    make_cases,
    network_boxes,
    parse_index_list,
    select_frame_keys,
)
from mcstn.evaluation.diagnose_errors import (
    SETTINGS,
    SUMMARY_KEYS,
    format_diagnostic_table,
    step_errors,
)
from mcstn.model import MCSTN
from mcstn.tracking import KalmanTracker, PreviousBoxTracker


def _box_surface(box, rng, n=400):
    local = rng.uniform(-0.5, 0.5, (n, 3)) * box[[4, 3, 5]]
    face = rng.integers(0, 2, n)  # the two vertical face pairs
    local[np.arange(n), face] = np.sign(local[np.arange(n), face]) * 0.5 * box[[4, 3]][face]
    c, s = np.cos(box[6]), np.sin(box[6])
    x = c * local[:, 0] - s * local[:, 1] + box[0]
    y = s * local[:, 0] + c * local[:, 1] + box[1]
    return np.column_stack([x, y, local[:, 2] + box[2]])


class StillWorld:
    """Two scenes of 3 frames: a car and a pedestrian at rest, a sparse car, ground."""

    name = "still"

    def __init__(self):
        rng = np.random.default_rng(3)
        car = np.array([9.0, 2.0, -0.95, 1.8, 4.2, 1.5, 0.3])
        ped = np.array([6.0, -3.0, -0.9, 0.7, 0.8, 1.7, 1.2])
        sparse = np.array([20.0, -8.0, -0.95, 1.8, 4.2, 1.5, -0.4])
        self.tracklets, self._scans = [], {}
        for scene in (0, 1):
            frames = [0, 1, 2]
            self.tracklets += [
                Tracklet("still", scene, 0, "Car", frames, np.tile(car, (3, 1))),
                Tracklet("still", scene, 1, "Pedestrian", frames, np.tile(ped, (3, 1))),
                Tracklet("still", scene, 2, "Car", frames, np.tile(sparse, (3, 1))),
            ]
            for frame in frames:
                ground = np.column_stack(
                    [rng.uniform(0, 30, 4000), rng.uniform(-12, 12, 4000), np.full(4000, -1.7)]
                )
                parts = [ground, _box_surface(car, rng), _box_surface(ped, rng, 150)]
                parts.append(_box_surface(sparse, rng, 5))
                self._scans[(scene, frame)] = np.concatenate(parts).astype(np.float32)

    def load_points(self, tracklet, index):
        return self._scans[(tracklet.scene, tracklet.frames[index])]


def test_frame_selection_and_objects_with_enough_points():
    world = StillWorld()
    keys = select_frame_keys(world, DiagnosticOptions(frames=[0, 2]))
    assert keys == [(0, 0), (0, 2), (1, 0), (1, 2)]
    assert select_frame_keys(world, DiagnosticOptions(max_frames=2)) == [(0, 0), (1, 2)]
    objects, scans, _ = collect_objects(world, keys, min_points=20)
    assert len(objects) == 8  # car and pedestrian of 4 scans; the 5-point car is left out
    assert set(scans) == set(keys)
    assert all(o.points >= 20 for o in objects)


def test_parse_index_list():
    assert parse_index_list("0,10,20-22") == [0, 10, 20, 21, 22]
    assert parse_index_list(None) is None
    with pytest.raises(ConfigError, match="--frames"):
        parse_index_list("a,b")


def test_displaced_starts_are_seeded_and_move_the_box():
    world = StillWorld()
    objects, _, _ = collect_objects(world, [(0, 0)], 20)
    options = DiagnosticOptions(offsets=3, offset_sigma=(0.5, 0.5, 0.1, 5.0), seed=4)
    cases = make_cases(objects, options)
    again = make_cases(objects, options)
    assert len(cases) == 2 * 4 and [c.offset_index for c in cases[:4]] == [0, 1, 2, 3]
    assert np.array_equal(cases[0].start, objects[0].box)
    for a, b in zip(cases, again):
        assert np.array_equal(a.start, b.start)
    for case in cases[1:4]:
        assert case.obj is objects[0]
        assert np.hypot(*(case.start[:2] - objects[0].box[:2])) > 0
        assert np.allclose(case.start[3:6], objects[0].box[3:6])  # size unchanged


def test_step_errors_along_the_box_axes():
    true = np.array([[10.0, 0.0, -1.0, 2.0, 4.0, 1.5, np.pi / 2]])  # heading +y
    pred = true.copy()
    pred[0, 1] -= 0.3  # 0.3 m backwards along the length, sideways 0
    pred[0, 0] += 0.1  # along +x = the box's right (-width axis)
    err = step_errors(pred, true)
    assert err["length_m"][0] == pytest.approx(-0.3)
    assert err["width_m"][0] == pytest.approx(-0.1)
    assert err["range_m"][0] == pytest.approx(0.1)  # away from the sensor along +x
    assert err["centre_error_m"][0] == pytest.approx(np.hypot(0.3, 0.1))
    flipped = true.copy()
    flipped[0, 6] -= np.pi
    assert step_errors(flipped, true)["yaw_error_deg"][0] == pytest.approx(0.0, abs=1e-9)


def test_previous_box_keeps_the_true_box_and_network_gives_finite_boxes():
    world = StillWorld()
    torch.manual_seed(0)
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    cfg.eval.batch_size = 3  # several forward passes
    model = MCSTN(cfg.model).eval()
    methods = {
        "MCSTN": lambda cases, scans: network_boxes(model, cfg, cases, scans),
        "Previous box": lambda cases, scans: baseline_boxes(PreviousBoxTracker, cases, scans),
        "Kalman (CV)": lambda cases, scans: baseline_boxes(KalmanTracker, cases, scans),
        "MCSTN + calibration": lambda cases, scans: network_boxes(
            model, cfg, cases, scans, calibrated=True
        ),
    }
    options = DiagnosticOptions(offsets=2, seed=1)
    summary, rows = diagnose_dataset(world, methods, options)
    assert set(summary) == {"Car", "Pedestrian"}
    for part in summary.values():
        assert part["objects"] == 6 and part["scans"] == 6
        # calibration zeroes the same-scan errors by construction: measured on the next scan
        assert "MCSTN + calibration" not in part["zero_offset"]
        assert "MCSTN + calibration" not in part["displaced"]
        assert part["next_scan"]["MCSTN + calibration"]["objects"] == 4  # frames 0, 1 -> 1, 2
        for setting in SETTINGS:
            expected = set(methods) - ({"MCSTN + calibration"} if setting != "next_scan" else set())
            assert set(part[setting]) == expected
            for s in part[setting].values():
                assert set(s) == set(SUMMARY_KEYS)
                assert all(np.isfinite(v) for v in s.values())
        still = part["zero_offset"]["Previous box"]
        assert still["iou3d"] == pytest.approx(1.0) and still["centre_error_m"] == 0.0
        displaced = part["displaced"]["Previous box"]
        assert displaced["objects"] == 12 and displaced["iou3d"] < 1.0
        assert displaced["centre_error_m"] > 0.0
        assert part["next_scan"]["Previous box"]["iou3d"] == pytest.approx(1.0)  # at rest
    assert len(rows) == 3 * (12 + 24 + 8) + 8
    table = format_diagnostic_table(summary, "title")
    assert "Previous box" in table and "displaced" in table and "Pedestrian" in table


def test_test_time_defaults_on_the_next_scan_only():
    """The whole tracker's next-scan step (tracker_boxes) is measured on the next scan only;
    with registration beside the network on every frame (a threshold above any score) a
    still object's next-scan box is registration's, which holds it."""
    from dataclasses import replace

    from mcstn.evaluation.diagnose import tracker_boxes

    world = StillWorld()
    torch.manual_seed(0)
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    model = MCSTN(cfg.model).eval()
    registration = replace(cfg.tracker.registration, enabled=True, below_score=2.0)
    beside = replace(cfg, tracker=replace(cfg.tracker, registration=registration))
    methods = {
        "beside": lambda cases, scans: tracker_boxes(model, beside, cases, scans),
        "network": lambda cases, scans: network_boxes(model, cfg, cases, scans),
    }
    summary, _ = diagnose_dataset(world, methods, DiagnosticOptions(offsets=1, seed=1))
    for part in summary.values():
        assert "beside" not in part["zero_offset"] and "beside" not in part["displaced"]
        held = part["next_scan"]["beside"]
        assert held["objects"] == 4 and held["centre_error_m"] < 0.05 and held["iou3d"] > 0.9
        assert part["next_scan"]["network"]["centre_error_m"] > held["centre_error_m"]
