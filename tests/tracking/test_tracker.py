import numpy as np
import pytest

from mcstn.errors import TrackerInputError
from mcstn.evaluation.runner import evaluate_baseline, evaluate_tracking
from mcstn.hardware import cpu_info
from mcstn.tracking import KalmanTracker, PreviousBoxTracker, Tracker, TrackResult
from mcstn.tracking.lockstep import track_lockstep, track_sequential

from .runs import configured, seeded_model


def test_untrained_tracker_gives_valid_boxes(toy_dataset, tiny_config):
    tracker = Tracker(seeded_model(tiny_config), tiny_config)
    tracklet = toy_dataset.tracklets[0]
    tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
    for i in range(1, len(tracklet)):
        result = tracker.track(toy_dataset.load_points(tracklet, i))
        assert isinstance(result, TrackResult)
        assert result.box.shape == (7,) and np.isfinite(result.box).all()
        np.testing.assert_allclose(result.box[3:6], tracklet.boxes[0][3:6])  # size kept
        assert 0.0 <= result.score <= 1.0
        assert result.search_points > 0 and not result.no_points
        # the prediction stays inside the previous search region (the grid covers ±4.8 m)
        assert np.abs(result.box[:2] - tracker.state.history[-2][:2]).max() < 4.8 * 1.5


def test_batched_equals_sequential(toy_dataset, tiny_config):
    model = seeded_model(tiny_config)
    tracklets = toy_dataset.tracklets
    batched = track_lockstep(
        model, tiny_config, toy_dataset, tracklets, batch_size=3, progress=False
    )
    one_by_one = track_sequential(
        lambda: Tracker(model, tiny_config), tiny_config, toy_dataset, tracklets, progress=False
    )
    by_id = {r.tracklet.id: r for r in batched.runs}
    assert len(by_id) == len(tracklets)
    for run in one_by_one.runs:
        other = by_id[run.tracklet.id]
        np.testing.assert_allclose(np.stack(run.boxes), np.stack(other.boxes), atol=1e-4)
        assert run.search_points == other.search_points


class OracleTracker:
    """Returns the ground truth: scores must be (100, 100)."""

    def __init__(self, tracklet):
        self.boxes = iter(tracklet.boxes[1:])

    def init(self, points, box, seed=None):
        pass

    def track(self, points):
        return TrackResult(next(self.boxes), 1.0, 0, False)


def test_ground_truth_tracker_scores_100(toy_dataset, tiny_config):
    for tracklet in toy_dataset.tracklets:
        result = evaluate_baseline(
            lambda t=tracklet: OracleTracker(t),
            "oracle",
            toy_dataset,
            tiny_config,
            [tracklet],
            progress=False,
        )
        assert result.success() == pytest.approx(100.0)
        assert result.precision() == pytest.approx(100.0)


def test_evaluate_tracking_pools_first_frames(toy_dataset, tiny_config):
    result = evaluate_tracking(seeded_model(tiny_config), toy_dataset, tiny_config, progress=False)
    assert result.num_frames() == sum(len(t) for t in toy_dataset.tracklets)
    assert 0 <= result.success() <= 100 and 0 <= result.precision() <= 100
    for t in result.tracklets:  # first frame = GT
        assert t.iou_exact[0] == pytest.approx(1.0) and t.distances[0] == pytest.approx(0.0)


def test_baselines_follow_a_moving_object(toy_dataset, tiny_config):
    tracklets = toy_dataset.tracklets
    kalman = evaluate_baseline(KalmanTracker, "kalman", toy_dataset, tiny_config, tracklets, False)
    still = evaluate_baseline(
        PreviousBoxTracker, "prev", toy_dataset, tiny_config, tracklets, False
    )
    assert kalman.precision() > still.precision()
    for t in still.tracklets:
        np.testing.assert_allclose(t.pred_boxes, np.repeat(t.gt_boxes[:1], len(t), 0))


def test_no_points_policies(toy_dataset, tiny_config):
    tracklet = toy_dataset.tracklets[0]
    points = toy_dataset.load_points(tracklet, 0)
    far_away = np.array([[500.0, 500.0, 0.0, 0.0]] * 10, dtype=np.float32)
    for policy in ("network", "keep", "constant_velocity"):
        enabled = str(policy != "network").lower()
        fallback = "keep" if policy == "network" else policy
        cfg = configured(
            tiny_config,
            f"tracker.empty_search.enabled={enabled}",
            f"tracker.empty_search.fallback={fallback}",
        )
        tracker = Tracker(seeded_model(cfg), cfg)
        tracker.init(points, tracklet.boxes[0])
        tracker.track(toy_dataset.load_points(tracklet, 1))
        before = tracker.state.previous_box.copy()
        first = tracker.state.history[0]
        velocity = before[[0, 1, 2, 6]] - first[[0, 1, 2, 6]]
        result = tracker.track(far_away)
        assert result.lost and result.search_points == 0 and result.no_points
        assert (result.score == 0.0) is (policy != "network")
        assert result.source == ("network" if policy == "network" else "fallback")
        if policy == "keep":
            np.testing.assert_allclose(result.box, before)
        elif policy == "constant_velocity":
            np.testing.assert_allclose(result.box[[0, 1, 2, 6]], before[[0, 1, 2, 6]] + velocity)


@pytest.mark.parametrize(
    "points, box",
    [
        (np.zeros((10, 2)), np.ones(7)),  # too few columns
        (np.zeros(10), np.ones(7)),  # not 2-D
        (np.array([["a", "b", "c"]]), np.ones(7)),  # not numeric
        (np.zeros((10, 3)), np.array([0, 0, 0, 1, 1, 1, np.nan])),  # NaN box
        (np.zeros((10, 3)), np.array([0, 0, 0, 1, -1, 1, 0])),  # negative size
        (np.zeros((10, 3)), np.ones(6)),  # wrong box shape
    ],
)
def test_bad_tracker_input_is_a_clear_error(tiny_config, points, box):
    tracker = Tracker(seeded_model(tiny_config), tiny_config)
    with pytest.raises(TrackerInputError):
        tracker.init(points, box)


def test_track_before_init_and_nan_points(toy_dataset, tiny_config):
    tracker = Tracker(seeded_model(tiny_config), tiny_config)
    with pytest.raises(TrackerInputError):
        tracker.track(np.zeros((5, 3)))
    tracklet = toy_dataset.tracklets[0]
    tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
    points = toy_dataset.load_points(tracklet, 1)
    points[::7, 0] = np.nan  # NaN rows are dropped, not propagated
    assert np.isfinite(tracker.track(points).box).all()


def test_bf16_tracking_stays_close_to_fp32(toy_dataset):
    """bfloat16 autocast (an opt-in speed mode; forced, so it runs bf16 on any CPU) follows
    the same objects as float32."""
    tracker = Tracker.from_pretrained("synthetic-car")
    cfg = tracker.config
    cfg.tracker.network_only = True  # arithmetic alone (a bias measured in bf16 shifts a track)
    fp32 = track_lockstep(tracker.model, cfg, toy_dataset, toy_dataset.tracklets, progress=False)
    cfg.tracker.precision = "bf16-force"
    bf16 = track_lockstep(tracker.model, cfg, toy_dataset, toy_dataset.tracklets, progress=False)
    gaps = [
        np.linalg.norm(np.stack(a.boxes)[:, :3] - np.stack(b.boxes)[:, :3], axis=1)
        for a, b in zip(fp32.runs, bf16.runs)
    ]
    gaps = np.concatenate(gaps)
    assert np.median(gaps) < 0.05 and gaps.max() < 0.5  # metres


def test_bf16_on_this_cpu_runs_what_it_says(toy_dataset):
    """On a CPU without native bf16 (this AVX2 machine), ``bf16`` gives float32's very boxes
    and ``bf16-force`` really runs bfloat16 (different boxes); natively both run bf16."""
    tracker = Tracker.from_pretrained("synthetic-car")
    cfg = tracker.config
    tracklets = toy_dataset.tracklets[:2]

    def boxes(precision):
        cfg.tracker.precision = precision
        run = track_lockstep(tracker.model, cfg, toy_dataset, tracklets, progress=False)
        return np.concatenate([np.stack(r.boxes) for r in run.runs])

    fp32, bf16, forced = boxes("fp32"), boxes("bf16"), boxes("bf16-force")
    assert not np.array_equal(fp32, forced)
    if cpu_info().native_bf16:
        np.testing.assert_array_equal(bf16, forced)
    else:
        np.testing.assert_array_equal(bf16, fp32)


@pytest.mark.parametrize("workers, crop_threads", [(2, 0), (0, 2), (2, 3)])
def test_loader_and_crop_threads_do_not_change_results(
    toy_dataset, tiny_config, workers, crop_threads
):
    model = seeded_model(tiny_config)
    tracklets = toy_dataset.tracklets

    def run(workers, crop_threads):
        return track_lockstep(
            model,
            tiny_config,
            toy_dataset,
            tracklets,
            batch_size=3,  # slots refill as tracklets end: crops of different frames per step
            workers=workers,
            crop_threads=crop_threads,
            progress=False,
        )

    plain, threaded = run(0, 0), run(workers, crop_threads)
    assert len(plain.runs) == len(threaded.runs) == len(tracklets)
    for outcome in (plain, threaded):  # the network's share of the wall time is reported
        assert 0 < outcome.network_seconds < outcome.seconds
    for a, b in zip(plain.runs, threaded.runs):
        assert a.tracklet.id == b.tracklet.id
        np.testing.assert_array_equal(np.stack(a.boxes), np.stack(b.boxes))
        assert a.search_points == b.search_points and a.no_points == b.no_points


def test_sequential_groups_do_not_change_baseline_results(toy_dataset, tiny_config):
    from mcstn.tracking.registration_tracker import RegistrationTracker

    tracklets = toy_dataset.tracklets
    runs = {
        size: track_sequential(
            RegistrationTracker, tiny_config, toy_dataset, tracklets, False, group_size=size
        ).runs
        for size in (1, 3)
    }
    assert [r.tracklet.id for r in runs[3]] == [t.id for t in tracklets]  # the given order
    for one, grouped in zip(runs[1], runs[3]):
        assert np.array_equal(np.stack(one.boxes), np.stack(grouped.boxes))
        assert one.no_points == grouped.no_points
