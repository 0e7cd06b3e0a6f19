"""Static-object mining: parked cars and vans found in posed, unlabelled LiDAR sequences and
written as a KITTI tracking tree (docs/mining.md). Only objects that stay still are mined."""

from mcstn.mining.accumulate import Accumulated, accumulate, alignment_share
from mcstn.mining.fit import ShapeLimits, fit_footprint, fit_yaw
from mcstn.mining.ground import height_above_ground
from mcstn.mining.mine import (
    MinedObject,
    MiningError,
    MiningResult,
    MiningSettings,
    box_in_scan,
    find_objects,
    mine,
    tracklets,
)
from mcstn.mining.score import match_objects

__all__ = [
    "Accumulated",
    "MinedObject",
    "MiningError",
    "MiningResult",
    "MiningSettings",
    "ShapeLimits",
    "accumulate",
    "alignment_share",
    "box_in_scan",
    "find_objects",
    "fit_footprint",
    "fit_yaw",
    "height_above_ground",
    "match_objects",
    "mine",
    "tracklets",
]
