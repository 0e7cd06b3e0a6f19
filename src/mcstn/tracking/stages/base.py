"""The interface of a test-time stage (design §3.2).

A stage is one test-time method for one object. It starts at init from the first scan and
box (:class:`FirstScan`; ``start`` returns None where it does not serve that object), adjusts
each frame's candidate box (:class:`Candidate`) given the step's context
(:class:`StepContext`), and is told the frame's final box once every stage has adjusted it
(``commit``). Stages never change the object's shared state: the pipeline records the final
box (:mod:`mcstn.tracking.pipeline`). A stage that draws at random takes its own stream from
``first.state.streams`` (:mod:`mcstn.tracking.streams`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mcstn.config import ExperimentConfig, TrackerConfig
from mcstn.geometry.crops import CropSettings, ScanWindow
from mcstn.tracking.network import NetworkRunner
from mcstn.tracking.state import TrackState

NETWORK = "network"  # the network's box (calibrated, refined, ...)
FALLBACK = "fallback"  # the last box (or moved on) for an empty search region
REGISTRATION = "registration"  # the registration tracker's box (beside or alone)
PREVIOUS = "previous"  # nobody answered yet: the object's last box


@dataclass(frozen=True)
class Candidate:
    """This frame's answer so far: the box and who answered it."""

    box: np.ndarray  # (7,) sensor frame, metres / radians
    score: float  # the network's heatmap peak 0..1 (0 where the network gave no answer)
    source: str  # NETWORK, FALLBACK, REGISTRATION or PREVIOUS
    source_lost: bool  # the answering source's own evidence that it lost the object (§3.4)
    search_points: int  # points in the region the source searched
    no_points: bool  # that region held too few points
    # (K, 4) dx, dy, dz (m), dyaw (rad): where the network's symmetric views that agree put
    # the box, its own view first, as offsets from ``box`` in its frame (design §3.10), so
    # that they move with it; None with one view
    view_offsets: np.ndarray | None = None

    def replaced(self, **changes) -> Candidate:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class StepContext:
    """What every stage may read about one object's step (computed once by the pipeline)."""

    points: np.ndarray  # (N, 3) float32, the scan, sensor frame
    window: ScanWindow | None  # the scan rows around the search reference (None: none cut)
    timestamp: float | None  # seconds, of the scan (None: unknown)
    elapsed: float  # nominal frames since the object's last box (design §3.4)
    velocity: np.ndarray  # (4,) x, y, z (m), yaw (rad) per nominal frame, last two boxes
    previous_box: np.ndarray  # (7,) the object's last box
    # (2,) x, y (m): where the jump checks expect the object (tracker.jump_prediction,
    # motion.jump_reference; design §3.4)
    expected_centre: np.ndarray
    pose: np.ndarray | None = None  # (4, 4) the scan's sensor pose (None: unknown), §3.11
    # (4, 4) the sensor's motion since the object's last box: that scan's frame into this
    # scan's (inv(pose) @ last box's pose); None where either pose is unknown (§3.11)
    ego_motion: np.ndarray | None = None
    # (2,) x, y (m): where the object stands if it is still in the world (tracker.hold,
    # motion.still_centre; design §3.11), else None
    still_centre: np.ndarray | None = None
    # rad: how that still object is turned (its first box carried by the poses; tracker.hold
    # yaw_rad, motion.still_heading), else None
    still_yaw: float | None = None
    # (2,) x, y (m a step): the object's motion in the world over its last boxes, in this
    # scan's axes (motion.world_velocity; tracker.registration.lost_motion "world"), else None
    world_velocity: np.ndarray | None = None


@dataclass(frozen=True)
class FirstScan:
    """What a stage may read at init: the first scan and box, and the network."""

    points: np.ndarray  # (N, 3) float32, sensor frame
    box: np.ndarray  # (7,) the given box
    state: TrackState  # the object's state (templates, first-box point count, streams, head)
    cfg: ExperimentConfig  # the run's config
    tracker: TrackerConfig  # its tracker section
    settings: CropSettings
    network: NetworkRunner

    @property
    def dense(self) -> bool:
        """Whether the given box holds at least ``tracker.dense_points`` first-scan points."""
        return self.state.box_points >= self.tracker.dense_points


class Stage:
    """One test-time method for one object (the default: changes nothing)."""

    name: ClassVar[str] = "stage"
    replaces_network: ClassVar[bool] = False  # True: the network never runs for the object

    @classmethod
    def start(cls, first: FirstScan) -> Stage | None:
        """The stage for this object, or None where it does not serve it."""
        raise NotImplementedError

    @classmethod
    def reads_poses(cls, tracker: TrackerConfig) -> bool:
        """Whether the stage, as ``tracker`` configures it, reads the scans' sensor poses
        (design §3.11): the callers then look for them."""
        return False

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        """This frame's candidate after the stage (no lasting change of the stage's state)."""
        return candidate

    def commit(self, box: np.ndarray, context: StepContext) -> None:
        """The frame's final box (7,), after every stage."""

    def restart_from(self, box: np.ndarray) -> None:
        """Take ``box`` (7,) as the object's last box, at rest (a displaced start)."""
