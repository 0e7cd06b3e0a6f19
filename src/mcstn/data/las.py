"""LAS / LAZ point clouds (``.las``, ``.laz``) read with ``laspy`` (the ``[recordings]``
extra; ``.laz`` also needs its ``lazrs`` back end: ``laspy[lazrs]``). x, y, z are the file's
scaled coordinates (metres), intensity its 16-bit intensity. The tracker wants the sensor
frame: a georeferenced file (map coordinates, hundreds of km from the origin) is read as it
is, with a warning."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np

from mcstn.data.extras import require
from mcstn.errors import ScanError

log = logging.getLogger(__name__)

FAR = 10_000.0  # metres; coordinates beyond this are map coordinates, not a sensor frame
_ERRORS = (OSError, ValueError, TypeError, IndexError, KeyError, EOFError, struct.error)


def read_las(path: str | Path) -> np.ndarray:
    """The points of a ``.las`` / ``.laz`` file as (N, 4) float64 x, y, z, intensity."""
    path = Path(path)
    laspy = require("laspy", ".las / .laz scans")
    try:
        las = laspy.read(str(path))
        xyz = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
        intensity = np.asarray(las.intensity, dtype=np.float64)
    except (laspy.errors.LaspyException, *_ERRORS) as exc:
        hint = ""
        if path.suffix.lower() == ".laz" and "backend" in str(exc).lower():
            hint = "; .laz needs a LAZ back end: pip install 'laspy[lazrs]'"
        raise ScanError(f"{path}: cannot read LAS ({type(exc).__name__}: {exc}){hint}") from None
    if len(xyz) and float(np.abs(xyz).max()) > FAR:
        log.warning(
            "%s: coordinates reach %.0f m: map coordinates? The tracker expects points in the "
            "sensor frame (metres around the LiDAR)",
            path,
            float(np.abs(xyz).max()),
        )
    return np.column_stack([xyz, intensity])
