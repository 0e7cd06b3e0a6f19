"""``sensor_msgs/PointCloud2`` messages (ROS 1 and ROS 2) decoded into the project's scans.

Fields are found by name and read by their datatype, offset and the message's byte order
(``is_bigendian``); anything else in a point (padding, ring, time, ...) is skipped, whatever
``point_step``. Organised clouds (``height > 1``) are read row by row (``row_step`` may hold
padding at the end of a row) and flattened. Points holding NaN or inf (no return in an
organised cloud) are dropped. Points stay in the message's frame (``header.frame_id``),
metres. Decoding works on any message object with the PointCloud2 attribute names
(rosbags' and mcap-ros2-support's alike).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.data.pcd import INTENSITY_NAMES
from mcstn.errors import ScanError

# sensor_msgs/PointField datatype -> numpy type code (without byte order)
DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
TYPE_NAMES = ("sensor_msgs/msg/PointCloud2", "sensor_msgs/PointCloud2")


def is_pointcloud2(type_name: str) -> bool:
    """Whether a recording's message type name is ``sensor_msgs/PointCloud2`` (ROS 1 or 2)."""
    return str(type_name) in TYPE_NAMES


@dataclass(frozen=True)
class CloudField:
    """One ``sensor_msgs/PointField``: name, byte offset in a point, datatype (1..8), count."""

    name: str
    offset: int
    datatype: int
    count: int = 1


@dataclass(frozen=True)
class CloudLayout:
    """The layout of a PointCloud2's ``data``: ``height`` rows of ``width`` points,
    ``point_step`` bytes a point, ``row_step`` bytes a row."""

    fields: tuple[CloudField, ...]
    height: int
    width: int
    point_step: int
    row_step: int
    is_bigendian: bool

    @property
    def points(self) -> int:
        return self.height * self.width


def layout_of(msg) -> CloudLayout:
    """The :class:`CloudLayout` of a decoded PointCloud2 message object."""
    fields = tuple(
        CloudField(str(f.name), int(f.offset), int(f.datatype), int(getattr(f, "count", 1)))
        for f in msg.fields
    )
    return CloudLayout(
        fields=fields,
        height=int(msg.height),
        width=int(msg.width),
        point_step=int(msg.point_step),
        row_step=int(msg.row_step),
        is_bigendian=bool(msg.is_bigendian),
    )


def decode_pointcloud2(msg) -> np.ndarray:
    """The points of a PointCloud2 message as (N, 4) float32 x, y, z, intensity (0 when the
    cloud has no intensity field); rows holding NaN/inf dropped."""
    return cloud_points(layout_of(msg), msg.data)


def cloud_points(layout: CloudLayout, data) -> np.ndarray:
    """(N, 4) float32 x, y, z, intensity of the cloud ``data`` (bytes) laid out as ``layout``."""
    chosen = _chosen_fields(layout)
    raw = _point_bytes(layout, data)
    order = ">" if layout.is_bigendian else "<"
    dtype = np.dtype(
        {
            "names": [f"c{k}" for k in range(len(chosen))],
            "formats": [order + DATATYPES[f.datatype] for f in chosen],
            "offsets": [f.offset for f in chosen],
            "itemsize": layout.point_step,
        }
    )
    records = np.frombuffer(raw, dtype=dtype, count=layout.points)
    out = np.zeros((layout.points, 4), dtype=np.float32)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(len(chosen)):
            out[:, k] = records[f"c{k}"]
    finite = np.isfinite(out).all(axis=1)
    return out if finite.all() else np.ascontiguousarray(out[finite])


def _chosen_fields(layout: CloudLayout) -> list[CloudField]:
    """The x, y, z (and intensity, when present) fields, checked readable."""
    by_name = {f.name: f for f in layout.fields}
    names = ", ".join(by_name) or "none"
    missing = [axis for axis in "xyz" if axis not in by_name]
    if missing:
        raise ScanError(f"PointCloud2 has no field {missing[0]!r} (fields: {names})")
    chosen = [by_name[axis] for axis in "xyz"]
    intensity = next((by_name[n] for n in INTENSITY_NAMES if n in by_name), None)
    if intensity is not None:
        chosen.append(intensity)
    if layout.point_step <= 0 or layout.width < 0 or layout.height < 0:
        raise ScanError(
            f"PointCloud2 has point_step {layout.point_step}, width {layout.width}, "
            f"height {layout.height}"
        )
    for field in chosen:
        if field.datatype not in DATATYPES:
            raise ScanError(
                f"PointCloud2 field {field.name!r} has unknown datatype {field.datatype} "
                "(sensor_msgs/PointField uses 1..8)"
            )
        end = field.offset + np.dtype(DATATYPES[field.datatype]).itemsize
        if field.offset < 0 or end > layout.point_step:
            raise ScanError(
                f"PointCloud2 field {field.name!r} (offset {field.offset}) lies outside "
                f"the point_step of {layout.point_step} bytes"
            )
    return chosen


def _point_bytes(layout: CloudLayout, data) -> bytes:
    """The points' bytes, rows joined without their end padding (N * point_step bytes)."""
    buffer = np.frombuffer(memoryview(data), dtype=np.uint8) if len(data) else np.zeros(0, "u1")
    row_bytes = layout.width * layout.point_step
    if layout.height > 1 and layout.row_step < row_bytes:
        raise ScanError(
            f"PointCloud2 row_step {layout.row_step} is smaller than width x point_step "
            f"({layout.width} x {layout.point_step})"
        )
    needed = (layout.height - 1) * layout.row_step + row_bytes if layout.points else 0
    if len(buffer) < needed:
        raise ScanError(
            f"PointCloud2 data holds {len(buffer)} bytes; {layout.height} x {layout.width} "
            f"points of {layout.point_step} bytes (row_step {layout.row_step}) need {needed}"
        )
    if layout.height <= 1 or layout.row_step == row_bytes:
        return buffer[: layout.points * layout.point_step].tobytes()
    rows = np.lib.stride_tricks.as_strided(
        buffer, shape=(layout.height, row_bytes), strides=(layout.row_step, 1), writeable=False
    )
    return np.ascontiguousarray(rows).tobytes()


def stamp_seconds(msg) -> float | None:
    """``header.stamp`` of a message in seconds (None when absent or zero)."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None:
        return None
    sec = getattr(stamp, "sec", getattr(stamp, "secs", 0))
    nsec = getattr(stamp, "nanosec", getattr(stamp, "nsec", getattr(stamp, "nsecs", 0)))
    seconds = int(sec) + int(nsec) * 1e-9
    return seconds if seconds > 0 else None
