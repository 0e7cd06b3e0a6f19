"""An empty search region (design §3.2): fewer than ``tracker.min_points`` points, where the
network saw all-zero points. With ``tracker.empty_search`` enabled the frame keeps the last box
(``fallback: keep``) or moves it on by the last per-frame motion (``constant_velocity``) for
the frames elapsed, instead of the network's box; either scores 0 and is lost. Off, the
network's box is kept (the release's behaviour)."""

from __future__ import annotations

from mcstn.tracking.stages.base import FALLBACK, NETWORK, Candidate, FirstScan, Stage, StepContext


class EmptySearchStage(Stage):
    """The fallback box of an empty search region."""

    name = "empty_search"

    def __init__(self, fallback: str) -> None:
        self.fallback = fallback

    @classmethod
    def start(cls, first: FirstScan) -> EmptySearchStage:
        return cls(first.tracker.empty_search.fallback)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        if candidate.source != NETWORK or not candidate.no_points:
            return candidate
        box = context.previous_box.copy()
        if self.fallback == "constant_velocity":
            box[[0, 1, 2, 6]] += context.velocity * context.elapsed
        return candidate.replaced(box=box, score=0.0, source=FALLBACK, source_lost=True)
