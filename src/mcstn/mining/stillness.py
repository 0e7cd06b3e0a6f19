"""Free space seen through a box: is a mined object there in every scan that looks at it?

Each scan is kept as a coarse range image (:func:`range_image`: the nearest return per
azimuth x elevation cell, in the scan's own sensor frame). A still car is there in every scan:
the rays towards the inside of its lower body (:func:`probe_points`: 0.5-0.9 m above the
ground, below the windows, 0.3 m inside its faces) end on the car, before the probe, or on
something in front of it. A car that drove off, a moving car's streak cut to a car's size, or
a wrongly placed box shows free space there: the rays pass the probe and end behind it
(:func:`seen_through`). Scans with no return near a probe's direction say nothing.
"""

from __future__ import annotations

import numpy as np

AZ_STEP = np.deg2rad(0.3)  # rad, azimuth cell of the range images
EL_STEP = np.deg2rad(0.3)  # rad, elevation cell
EL_RANGE = (np.deg2rad(-40.0), np.deg2rad(15.0))  # rad, elevations kept
N_AZ = int(round(2 * np.pi / AZ_STEP))
N_EL = int(round((EL_RANGE[1] - EL_RANGE[0]) / EL_STEP))


def _cells(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat cell index, range, inside the elevation window) of points (..., 3), sensor frame."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    rng = np.sqrt(x * x + y * y + z * z)
    az = np.floor((np.arctan2(y, x) + np.pi) / AZ_STEP).astype(np.int64) % N_AZ
    el = np.floor((np.arctan2(z, np.hypot(x, y)) - EL_RANGE[0]) / EL_STEP).astype(np.int64)
    ok = (el >= 0) & (el < N_EL)
    return az * N_EL + np.clip(el, 0, N_EL - 1), rng, ok


def range_image(points: np.ndarray) -> np.ndarray:
    """The nearest return (m, float16; inf where none) per cell of a scan's points (N, >=3)
    in its own sensor frame: (``N_AZ``, ``N_EL``)."""
    flat, rng, ok = _cells(np.asarray(points, dtype=np.float64)[:, :3])
    out = np.full(N_AZ * N_EL, np.inf, dtype=np.float32)
    np.minimum.at(out, flat[ok], rng[ok].astype(np.float32))
    return out.astype(np.float16).reshape(N_AZ, N_EL)


def probe_points(
    box: np.ndarray,
    ground: float,
    heights: tuple[float, ...] = (0.5, 0.7, 0.9),
    inset: float = 0.3,
    step: float = 0.2,
) -> np.ndarray:
    """Points (P, 3) inside a box (7,) of scan 0's frame: a ``step`` m grid ``inset`` m inside
    its faces, at ``heights`` m above the ground height ``ground`` (m, scan 0's frame)."""
    half = np.maximum(np.array([box[4], box[3]]) / 2 - inset, step / 2)
    u = np.arange(-half[0], half[0] + 1e-9, step)
    v = np.arange(-half[1], half[1] + 1e-9, step)
    uu, vv, hh = np.meshgrid(u, v, np.asarray(heights), indexing="ij")
    c, s = np.cos(box[6]), np.sin(box[6])
    x = box[0] + c * uu - s * vv
    y = box[1] + s * uu + c * vv
    return np.stack([x, y, ground + hh], -1).reshape(-1, 3)


def seen_through(
    probes: np.ndarray,
    poses: np.ndarray,
    images: np.ndarray,
    margin: float = 0.4,
    max_range: float = 80.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Per scan, (probes whose ray ends more than ``margin`` m behind them: free, probes whose
    ray ends before that: blocked), both (T,) ints. ``probes`` (P, 3) in scan 0's frame,
    ``poses`` (T, 4, 4) scan i's frame into scan 0's, ``images`` (T, N_AZ, N_EL) from
    :func:`range_image`. Probes beyond ``max_range`` m or whose cell has no return count in
    neither."""
    inv = np.linalg.inv(poses)
    local = np.einsum("tij,pj->tpi", inv[:, :3, :3], probes) + inv[:, None, :3, 3]
    flat, rng, ok = _cells(local)
    ok &= rng <= max_range
    t = np.broadcast_to(np.arange(len(poses))[:, None], flat.shape)
    measured = images.reshape(len(images), -1)[t, flat].astype(np.float32)
    known = ok & np.isfinite(measured)
    free = known & (measured > rng + margin)
    return free.sum(1), (known & ~free).sum(1)
