"""``mcstn eval`` folders with known numbers, for the paper-layout tables."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.evaluation.outputs import write_evaluation
from mcstn.evaluation.results import EvaluationResult, TrackletResult

BOX = np.array([10.0, 2.0, -0.9, 1.7, 4.0, 1.5, 0.3])


def _tracklet(tid: str, category: str, hits: int, misses: int) -> TrackletResult:
    gt = np.tile(BOX, (hits + misses, 1))
    pred = gt.copy()
    pred[hits:, 0] += 5.0
    return TrackletResult.from_boxes(tid, category, pred, gt, scene="19", track_id=tid)


def _write_result(out, dataset: str, tracklets, notes=(), meta=None, split="test"):
    cfg = ExperimentConfig()
    cfg.data.dataset = dataset
    result = EvaluationResult(tracklets, meta={"dataset": dataset, "split": split, **(meta or {})})
    result.notes.extend(notes)
    write_evaluation(result, out, cfg)
    return out


@pytest.fixture
def tracklet():
    """``tracklet(tid, category, hits, misses)``: ``hits`` frames predicted exactly (IoU 1,
    distance 0), then ``misses`` frames 5 m off (IoU 0, distance 5 m)."""
    return _tracklet


@pytest.fixture
def write_result():
    """``write_result(out, dataset, tracklets, notes=(), meta=None, split="test")``: the
    ``mcstn eval`` files of those tracklets in ``out``; returns ``out``."""
    return _write_result
