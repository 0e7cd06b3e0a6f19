"""The mined objects as a KITTI tracking tree that ``mcstn data stats``, ``mcstn eval`` and
``mcstn train`` read unchanged (``data.root``): scene ``SSSS`` with ``velodyne/SSSS/`` (the
scans as ``.bin``, or links to the original files), ``label_02/SSSS.txt`` (KITTI rows in the
rectified camera frame through ``calib/SSSS.txt``, KITTI tracking sequence 0000's calibration:
any fixed one round-trips the sensor-frame boxes), ``poses/SSSS.txt`` (the poses used) and
``mined.json`` (the objects in scan 0's frame, the settings and the counts)."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mcstn.atomic import atomic_write
from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.poses import write_poses
from mcstn.data.scans import read_scan, write_bin
from mcstn.errors import DataError
from mcstn.mining.mine import MiningResult, MiningSettings, tracklets

SCAN_FILES = ("bin", "link")


def write_scans(
    velo_dir: Path, scan_paths: Sequence[Path], scan_files: str = "bin", progress=None
) -> None:
    """Scan ``i`` as ``velo_dir/IIIIII.bin`` (read and written again, float32 x, y, z, r) or,
    with ``scan_files="link"``, a symbolic link ``IIIIII<suffix>`` to the original file (any
    format the scan readers know)."""
    if scan_files not in SCAN_FILES:
        raise DataError(f"scan_files must be one of {SCAN_FILES}, got {scan_files!r}")
    velo_dir.mkdir(parents=True, exist_ok=True)
    for i, src in enumerate(scan_paths):
        src = Path(src)
        if scan_files == "bin":
            write_bin(velo_dir / f"{i:06d}.bin", read_scan(src))
        else:
            link = velo_dir / f"{i:06d}{src.suffix.lower()}"
            if link.is_symlink() or link.exists():
                link.unlink()
            os.symlink(src.resolve(), link)
        if progress is not None:
            progress(i)


def _summary(result: MiningResult, settings: MiningSettings, rows: list, sources: dict) -> dict:
    """The JSON summary of a run: objects (box in scan 0's frame), counts, settings."""
    tracks: dict[str, set] = {}
    track_objects: dict[str, int] = {}
    for _, track_id, cls, _, obj in rows:
        tracks.setdefault(cls, set()).add(track_id)
        track_objects[str(track_id)] = int(obj)
    return {
        "frame": "scan 0's sensor frame (x forward, y left, z up; metres, radians)",
        "box_fields": ["x", "y", "z", "w", "l", "h", "yaw"],
        "objects": [
            {
                "index": k,
                "class": obj.cls,
                "box": [round(float(v), 4) for v in obj.box],
                "points": int(obj.fit.points),
                "scans_seen": int((obj.counts >= settings.min_points).sum()),
                "observed_length_width": [round(v, 3) for v in obj.fit.observed],
                "fill": round(obj.fit.fill, 3),
                "body_fill": round(float(obj.fit.extra.get("body", 0.0)), 3),
                "low_share": round(float(obj.fit.extra.get("low", 0.0)), 3),
                "seen_empty_scans": int(obj.fit.extra.get("empty_scans", 0)),
                "seen_through": round(float(obj.fit.extra.get("seen_through", 0.0)), 3),
            }
            for k, obj in enumerate(result.objects)
        ],
        "tracklets": {cls: len(ids) for cls, ids in sorted(tracks.items())},
        # track id (label_02) -> index into "objects": one object's runs are split together
        "track_objects": track_objects,
        "label_rows": len(rows),
        "rejected_clusters": dict(sorted(result.rejected.items())),
        "clusters": result.clusters,
        "alignment": round(result.alignment, 4),
        "settings": dataclasses.asdict(settings),
        **sources,
    }


def write_tree(
    root: str | Path,
    scan_paths: Sequence[Path],
    poses: np.ndarray,
    result: MiningResult,
    settings: MiningSettings | None = None,
    scene: int = 0,
    scan_files: str = "bin",
    sources: dict | None = None,
    progress=None,
) -> dict:
    """Write the tree under ``root`` (scene ``scene``) and return the summary written to
    ``root/mined.json``. ``poses`` (T, 4, 4): scan i's sensor frame into scan 0's."""
    settings = settings or MiningSettings()
    root = Path(root)
    calib = KittiCalibration.default()
    rows = tracklets(result, poses, settings)
    write_scans(root / "velodyne" / f"{scene:04d}", scan_paths, scan_files, progress)
    lines = [label_from_box(box, calib, frame, tid, cls) for frame, tid, cls, box, _ in rows]
    lines.sort(key=lambda lb: (lb.frame, lb.track_id))
    write_labels(root / "label_02" / f"{scene:04d}.txt", lines)
    (root / "calib").mkdir(parents=True, exist_ok=True)
    calib.write(root / "calib" / f"{scene:04d}.txt", spelling="tracking")
    write_poses(root / "poses" / f"{scene:04d}.txt", poses)
    summary = _summary(result, settings, rows, sources or {})
    text = json.dumps(summary, indent=1, default=str) + "\n"
    atomic_write(root / "mined.json", lambda fh: fh.write(text.encode()))
    return summary
