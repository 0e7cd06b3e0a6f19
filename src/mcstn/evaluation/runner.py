"""One-pass evaluation (design §7) of MCSTN or a baseline on a tracking dataset."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from mcstn.config import ExperimentConfig
from mcstn.evaluation.results import EvaluationResult, TrackletResult
from mcstn.tracking.lockstep import LockstepOutcome, TrackletRun, track_lockstep, track_sequential


def run_to_result(run: TrackletRun) -> TrackletResult:
    """Score one tracked tracklet against its ground truth. Where the dataset marks frames
    as not scored (nuScenes sweeps between key frames: ``meta["scored"]``), they are tracked
    but left out of the result."""
    t = run.tracklet
    scored = t.scored

    def keep(values) -> np.ndarray:
        return np.asarray(values)[scored]

    return TrackletResult.from_boxes(
        tracklet_id=t.id,
        category=t.category,
        pred_boxes=keep(np.stack(run.boxes)),
        gt_boxes=keep(t.boxes),
        scene=t.scene,
        track_id=t.track_id,
        frame_indices=keep(t.frames),
        search_points=keep(run.search_points),
        no_points=keep(run.no_points),
        missing_scan=keep(run.missing_scan),
        scores=keep(run.scores),
    )


def outcome_to_result(
    outcome: LockstepOutcome, cfg: ExperimentConfig, method: str, meta: dict | None = None
) -> EvaluationResult:
    result = EvaluationResult(
        [run_to_result(r) for r in outcome.runs],
        iou_mode=cfg.eval.iou_mode,
        meta={
            "method": method,
            "fps": outcome.fps,
            "interrupted": outcome.interrupted,
            **(meta or {}),
        },
    )
    if outcome.interrupted:
        result.notes.append(
            f"INTERRUPTED: only the {len(outcome.runs)} tracklets finished before the interrupt "
            "are counted"
        )
    return result


def select_tracklets(dataset, max_tracklets: int | None = None) -> list:
    """The dataset's tracklets, or an evenly spread subset of ``max_tracklets`` of them
    (deterministic: every k-th tracklet)."""
    tracklets = list(dataset.tracklets)
    if max_tracklets is None or max_tracklets >= len(tracklets):
        return tracklets
    index = np.linspace(0, len(tracklets) - 1, max_tracklets).round().astype(int)
    return [tracklets[i] for i in sorted(set(index.tolist()))]


def evaluate_tracking(
    model: torch.nn.Module,
    dataset,
    cfg: ExperimentConfig,
    device: str | torch.device = "cpu",
    max_tracklets: int | None = None,
    tracklets: Sequence | None = None,
    progress: bool = True,
    meta: dict | None = None,
) -> EvaluationResult:
    """Track every (or a subset of) tracklet(s) with MCSTN in lockstep batches and score them."""
    tracklets = (
        list(tracklets) if tracklets is not None else select_tracklets(dataset, max_tracklets)
    )
    outcome = track_lockstep(model, cfg, dataset, tracklets, device, progress=progress)
    return outcome_to_result(outcome, cfg, "MCSTN", meta)


def evaluate_baseline(
    make_tracker, name: str, dataset, cfg: ExperimentConfig, tracklets: Sequence, progress=True
) -> EvaluationResult:
    """Track the tracklets one by one with a non-learned tracker and score them."""
    outcome = track_sequential(make_tracker, cfg, dataset, tracklets, progress, description=name)
    return outcome_to_result(outcome, cfg, name)
