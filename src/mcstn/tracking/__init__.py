"""Tracking: the step-by-step MCSTN tracker, non-learned baselines and model loading."""

from mcstn.tracking.baselines import KalmanTracker, PreviousBoxTracker, baseline_trackers
from mcstn.tracking.tracker import Tracker, TrackResult, predict_boxes

__all__ = [
    "KalmanTracker",
    "PreviousBoxTracker",
    "TrackResult",
    "Tracker",
    "baseline_trackers",
    "predict_boxes",
]
