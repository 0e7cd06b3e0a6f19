"""One entry point for every source of scans: :func:`open_scans` takes a folder of scan
files (:mod:`mcstn.data.scans`), a ROS 1 bag (``.bag``), a ROS 2 bag (its folder holding
``metadata.yaml``, SQLite or MCAP storage, or a lone ``.db3``) or an MCAP file (``.mcap``)
and returns a :class:`~mcstn.data.sequence.ScanSequence`: frame ``i``'s points (N, 4)
float32 in the sensor frame, a name per frame and the frames' times in seconds
(``timestamps``: a recording's header stamps; None for scan files).

>>> scans = open_scans("drive.bag", topic="/velodyne_points")
>>> for points, t in zip(scans, scans.timestamps): ...
"""

from __future__ import annotations

from pathlib import Path

from mcstn.data.scans import SCAN_SUFFIXES, SUFFIX_LIST
from mcstn.data.sequence import FolderScans, ScanSequence
from mcstn.errors import ScanError

BAG_SUFFIXES = (".bag", ".db3")  # read by mcstn.data.rosbag (a ROS 2 bag folder too)
MCAP_SUFFIXES = (".mcap",)  # read by mcstn.data.mcap_reader
RECORDING_SUFFIXES = (*BAG_SUFFIXES, *MCAP_SUFFIXES)
SOURCES = (
    f"a folder of {SUFFIX_LIST} scans (one per frame), a ROS 1 .bag, "
    "a ROS 2 bag folder (or its .db3), or an .mcap file"
)


def is_ros2_bag_folder(path: Path) -> bool:
    """Whether ``path`` is a ROS 2 bag folder (it holds ``metadata.yaml``)."""
    return path.is_dir() and (path / "metadata.yaml").is_file()


def open_scans(path: str | Path, topic: str | None = None) -> ScanSequence:
    """The scans of ``path`` (see the module doc). ``topic``: the PointCloud2 topic of a
    recording (None: its only one). Raises :class:`ScanError` naming what ``path`` should be,
    or the recording's PointCloud2 topics when ``topic`` is not one of them."""
    path = Path(path)
    if is_ros2_bag_folder(path):
        from mcstn.data.rosbag import BagScans

        return BagScans(path, topic)
    if path.is_dir():
        return _folder(path, topic)
    if path.is_file():
        suffix = path.suffix.lower()
        if suffix in BAG_SUFFIXES:
            from mcstn.data.rosbag import BagScans

            return BagScans(path, topic)
        if suffix in MCAP_SUFFIXES:
            from mcstn.data.mcap_reader import McapScans

            return McapScans(path, topic)
        if suffix in SCAN_SUFFIXES:
            raise ScanError(
                f"{path} is one scan file; give the folder that holds one scan per frame "
                f"(--scans {path.parent}) or a recording"
            )
        raise ScanError(f"{path} is a file but not a recording; the scans are {SOURCES}")
    raise ScanError(f"{path}: not found; the scans are {SOURCES}")


def _folder(path: Path, topic: str | None) -> FolderScans:
    if topic is not None:
        raise ScanError(f"{path} is a folder of scan files: --topic is for recordings only")
    scans = FolderScans(path)
    if not len(scans):
        recordings = sorted(
            p.name for p in path.iterdir() if p.suffix.lower() in RECORDING_SUFFIXES
        )
        hint = f"; it holds a recording: --scans {path / recordings[0]}" if recordings else ""
        raise ScanError(f"{path}: no {SUFFIX_LIST} scans found{hint}")
    return scans


__all__ = ["RECORDING_SUFFIXES", "SOURCES", "ScanSequence", "open_scans"]
