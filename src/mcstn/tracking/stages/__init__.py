"""The test-time stages (design §3.2), one module each, and their order.

:data:`STAGES` is the one ordered list: at init every enabled stage starts in this order (a
stage that replaces the network, when it starts, is the object's only one), and each frame
every started stage adjusts the candidate box in this order. The next method is one new
module here plus one config section (:class:`mcstn.config.schema.TrackerConfig`).
"""

from __future__ import annotations

from dataclasses import replace

from mcstn.config import TrackerConfig
from mcstn.tracking.stages.adaptation import AdaptationStage
from mcstn.tracking.stages.base import Candidate, FirstScan, Stage, StepContext
from mcstn.tracking.stages.calibration import CalibrationStage
from mcstn.tracking.stages.empty_search import EmptySearchStage
from mcstn.tracking.stages.height_prior import HeightPriorStage
from mcstn.tracking.stages.hold import HoldStage
from mcstn.tracking.stages.refinement import RefinementStage
from mcstn.tracking.stages.registration_alone import RegistrationAloneStage
from mcstn.tracking.stages.registration_beside import RegistrationBesideStage

STAGES: tuple[type[Stage], ...] = (
    RegistrationAloneStage,  # too sparse for the network: registration alone (§3.6)
    EmptySearchStage,  # an empty search region: the last box (§3.2)
    AdaptationStage,  # the object's own head, used by every later network step (§3.5)
    HoldStage,  # an object still in the world held where it stands (§3.11)
    CalibrationStage,  # the network's first-scan error removed (§3.3)
    RefinementStage,  # the first scan's points laid onto the scan (§3.7)
    RegistrationBesideStage,  # registration's box on low scores or a better fit (§3.6)
    HeightPriorStage,  # the height change bounded (§3.9)
)


def enabled_stages(tracker: TrackerConfig) -> list[type[Stage]]:
    """The stages ``tracker`` enables, in :data:`STAGES` order (none with ``network_only``)."""
    if tracker.network_only:
        return []
    return [stage for stage in STAGES if getattr(tracker, stage.name).enabled]


def only_stages(tracker: TrackerConfig, names) -> TrackerConfig:
    """``tracker`` with every stage but those in ``names`` switched off (as configured)."""
    sections = {
        stage.name: replace(getattr(tracker, stage.name), enabled=False)
        for stage in STAGES
        if stage.name not in names
    }
    return replace(tracker, **sections)


__all__ = [
    "STAGES",
    "Candidate",
    "FirstScan",
    "Stage",
    "StepContext",
    "enabled_stages",
    "only_stages",
]
