"""What one tracking step returns, for every tracker (learned or not)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class TrackResult:
    """One tracking step's output."""

    box: np.ndarray  # (7,) sensor frame; size = the first box's
    score: float  # heatmap peak (sigmoid), 0..1; 0 for non-learned trackers
    search_points: int  # points in the search region before sampling
    lost: bool  # the evidence says the object is lost (design §3.4); the box is still given
    no_points: bool | None = None  # the search region had too few points (default: ``lost``)
    # who answered in the MCSTN pipeline: network, fallback or registration (design §3.2);
    # None: a tracker of its own (the baselines)
    source: str | None = None
    # why the frame is lost (design §3.4), the first that holds: no_points, low_score (the
    # network answered below tracker.lost.min_score), registration_lost (registration answered
    # and found too few points), jump; "" when not lost or (baselines) not said
    lost_reason: str = ""

    def __post_init__(self) -> None:
        if self.no_points is None:
            self.no_points = bool(self.lost)
