"""PLY point clouds (``.ply``, ascii or binary) read with ``plyfile`` (the ``[recordings]``
extra): the ``vertex`` element's x, y, z and, when present, its intensity (``intensity``,
``reflectance``, ``i``, ``remission`` or CloudCompare's ``scalar_intensity``, any case).
Points are in the file's frame, metres."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from mcstn.data.extras import require
from mcstn.data.pcd import INTENSITY_NAMES
from mcstn.errors import ScanError

PLY_INTENSITY_NAMES = (*INTENSITY_NAMES, "scalar_intensity", "scalar_reflectance")
_ERRORS = (OSError, ValueError, TypeError, IndexError, KeyError, EOFError, struct.error)


def read_ply(path: str | Path) -> np.ndarray:
    """The vertices of a ``.ply`` file as (N, 4) float64 x, y, z, intensity (0 when absent)."""
    path = Path(path)
    plyfile = require("plyfile", ".ply scans")
    try:
        ply = plyfile.PlyData.read(str(path))
        elements = {element.name: element for element in ply.elements}
        if "vertex" not in elements:
            names = ", ".join(elements) or "none"
            raise ScanError(f"{path}: .ply file has no vertex element (elements: {names})")
        vertices = elements["vertex"].data
    except ScanError:
        raise
    except (plyfile.PlyParseError, *_ERRORS) as exc:
        raise ScanError(f"{path}: cannot read .ply ({type(exc).__name__}: {exc})") from None
    return vertex_points(path, vertices)


def vertex_points(path: Path, vertices: np.ndarray) -> np.ndarray:
    """(N, 4) float64 of a structured vertex array (fields matched case-insensitively)."""
    fields = {name.lower(): name for name in (vertices.dtype.names or ())}
    missing = [axis for axis in "xyz" if axis not in fields]
    if missing:
        listed = ", ".join(fields.values()) or "none"
        raise ScanError(f"{path}: .ply vertices have no {missing[0]!r} (properties: {listed})")
    out = np.zeros((len(vertices), 4), dtype=np.float64)
    for k, axis in enumerate("xyz"):
        out[:, k] = _numbers(path, vertices[fields[axis]], axis)
    intensity = next((fields[n] for n in PLY_INTENSITY_NAMES if n in fields), None)
    if intensity is not None:
        out[:, 3] = _numbers(path, vertices[intensity], intensity)
    return out


def _numbers(path: Path, column: np.ndarray, name: str) -> np.ndarray:
    if column.dtype.kind not in "fiub":
        raise ScanError(f"{path}: .ply property {name!r} is a list or not numeric")
    return column.astype(np.float64)
