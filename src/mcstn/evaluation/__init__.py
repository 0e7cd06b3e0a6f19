"""Evaluation: Success / Precision (design §7) and containers for per-frame, per-tracklet and
per-run results with tables, JSON and CSV output."""

from mcstn.evaluation.metrics import (
    PRECISION_THRESHOLDS,
    SUCCESS_THRESHOLDS,
    precision,
    precision_curve,
    success,
    success_curve,
    success_precision,
)
from mcstn.evaluation.results import (
    MEAN,
    EvaluationResult,
    FrameRecord,
    TrackletResult,
    format_comparison_table,
    order_categories,
)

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
