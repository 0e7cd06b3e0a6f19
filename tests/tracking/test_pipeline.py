"""The test-time pipeline (design §3.2): one ordered stage list, one orchestration for the
Tracker, the lockstep evaluator and the diagnostic, per-object random streams."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.pipeline import Pipeline
from mcstn.tracking.stages import STAGES, enabled_stages, only_stages

from .runs import assert_same_boxes, configured, seeded_model

EVERY_STAGE = [f"tracker.{stage.name}.enabled=true" for stage in STAGES]


def test_the_stage_list_is_ordered_and_network_only_turns_every_stage_off(tiny_config):
    names = [stage.name for stage in STAGES]
    assert names == [
        "registration_alone",
        "empty_search",
        "adaptation",
        "hold",
        "calibration",
        "refinement",
        "registration",
        "height_prior",
    ]
    assert enabled_stages(tiny_config.tracker) == []  # the paper's recipe: none
    every = configured(tiny_config, *EVERY_STAGE).tracker
    assert enabled_stages(every) == list(STAGES)
    reordered = configured(tiny_config, *EVERY_STAGE[::-1]).tracker
    assert enabled_stages(reordered) == list(STAGES)  # the order is the list's, not the file's
    alone = configured(tiny_config, *EVERY_STAGE, "tracker.network_only=true").tracker
    assert enabled_stages(alone) == []
    kept = only_stages(every, {"calibration", "height_prior"})
    assert [s.name for s in enabled_stages(kept)] == ["calibration", "height_prior"]


def test_network_only_equals_the_paper_recipe(toy_dataset, tiny_config):
    model, tracklets = seeded_model(tiny_config), toy_dataset.tracklets
    cfg = configured(tiny_config, *EVERY_STAGE, "tracker.network_only=true")
    plain = track_lockstep(model, tiny_config, toy_dataset, tracklets, progress=False)
    alone = track_lockstep(model, cfg, toy_dataset, tracklets, progress=False)
    for a, b in zip(plain.runs, alone.runs):
        np.testing.assert_array_equal(np.stack(a.boxes), np.stack(b.boxes))


@pytest.mark.parametrize("stages", [(), ("calibration", "refinement", "registration")])
def test_the_release_clamp_gives_the_same_boxes_at_every_batch_size(
    toy_dataset, tiny_config, stages
):
    """``model.legacy_clamp`` draws its noise per object: batch size 1, 2 and 5 and the
    one-object Tracker give the same boxes (design §3.8)."""
    sets = [f"tracker.{name}.enabled=true" for name in stages]
    cfg = configured(
        tiny_config, "model.legacy_clamp=true", "tracker.registration.below_score=0.5", *sets
    )
    model, tracklets = seeded_model(cfg), toy_dataset.tracklets
    runs = [
        track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=size, progress=False)
        for size in (1, 2, 5)
    ]
    runs.append(track_sequential(lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, False))
    for other in runs[1:]:
        assert_same_boxes(runs[0].runs, other.runs)
    unclamped = configured(cfg, "model.legacy_clamp=false")
    plain = track_lockstep(model, unclamped, toy_dataset, tracklets, progress=False)
    assert _differ(runs[0].runs, plain.runs) or stages  # the clamp acted on the network's
    # boxes (the stages may undo it: refinement and registration place the object anyway)


def _differ(runs, other_runs) -> bool:
    by_id = {run.tracklet.id: run for run in other_runs}
    return not all(
        np.allclose(np.stack(run.boxes), np.stack(by_id[run.tracklet.id].boxes)) for run in runs
    )


class TimedScans:
    """The toy dataset with a scan time: 0.5 s between scans (five nominal frames)."""

    def __init__(self, dataset) -> None:
        self.inner, self.tracklets, self.name = dataset, dataset.tracklets, dataset.name

    def load_points(self, tracklet, index):
        return self.inner.load_points(tracklet, index)

    def scan_time(self, tracklet, index) -> float:
        return 0.5 * index


def test_scan_times_reach_the_lockstep_evaluator_and_the_tracker(toy_dataset, tiny_config):
    timed, model = TimedScans(toy_dataset), seeded_model(tiny_config)
    cfg = configured(tiny_config, "tracker.height_prior.enabled=true")
    tracklets = toy_dataset.tracklets
    batched = track_lockstep(model, cfg, timed, tracklets, batch_size=2, progress=False)
    single = track_sequential(lambda: Tracker(model, cfg), cfg, timed, tracklets, False)
    assert_same_boxes(single.runs, batched.runs)
    untimed = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    assert _differ(
        batched.runs, untimed.runs
    )  # five frames a scan: the motion prior and the height prior read the gap


def test_a_batch_of_objects_steps_as_each_alone(toy_dataset, tiny_config):
    """``Pipeline.step`` over three objects equals three one-object pipelines."""
    cfg = configured(tiny_config, "tracker.refinement.enabled=true", "tracker.dense_points=50")
    model = seeded_model(cfg)
    tracklets = toy_dataset.tracklets[:3]
    first = [toy_dataset.load_points(t, 0) for t in tracklets]
    second = [toy_dataset.load_points(t, 1) for t in tracklets]
    boxes = [t.boxes[0] for t in tracklets]
    together = Pipeline(model, cfg)
    states = together.start(first, boxes, [7, 8, 9])
    results = together.step(states, second)
    for k in range(3):
        alone = Pipeline(model, cfg)
        state = alone.start(first[k : k + 1], boxes[k : k + 1], [7 + k])
        np.testing.assert_allclose(
            alone.step(state, second[k : k + 1])[0].box, results[k].box, atol=1e-4
        )
    assert {"network", "inputs", "refinement.start", "record"} <= set(together.seconds)
