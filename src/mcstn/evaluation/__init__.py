"""Evaluation: Success / Precision (design §7) and containers for per-frame, per-tracklet and
per-run results with JSON and CSV output; result tables in :mod:`mcstn.evaluation.tables`."""

from mcstn.evaluation.frame_records import FrameRecord
from mcstn.evaluation.metrics import (
    PRECISION_THRESHOLDS,
    SUCCESS_THRESHOLDS,
    precision,
    precision_curve,
    success,
    success_curve,
    success_precision,
)
from mcstn.evaluation.results import MEAN, EvaluationResult, TrackletResult, order_categories
from mcstn.evaluation.tables.comparison import format_comparison_table

__all__ = [
    "MEAN",
    "PRECISION_THRESHOLDS",
    "SUCCESS_THRESHOLDS",
    "EvaluationResult",
    "FrameRecord",
    "TrackletResult",
    "format_comparison_table",
    "order_categories",
    "precision",
    "precision_curve",
    "success",
    "success_curve",
    "success_precision",
]
