"""Writers of small recordings for the reader tests, with the libraries' own writers:
PointCloud2 payloads of any layout, ROS 1 / ROS 2 bags (rosbags), MCAP files (mcap-ros2),
PLY (plyfile) and LAS (laspy)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
# sensor_msgs/PointField datatypes by numpy code
DATATYPE = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}
POINTCLOUD2_MSGDEF = """std_msgs/Header header
uint32 height
uint32 width
sensor_msgs/PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8=1
uint8 UINT8=2
uint8 INT16=3
uint8 UINT16=4
uint8 INT32=5
uint8 UINT32=6
uint8 FLOAT32=7
uint8 FLOAT64=8
string name
uint32 offset
uint8 datatype
uint32 count
"""


@dataclass
class Cloud:
    """A PointCloud2 payload: fields [(name, offset, datatype, count)], layout and bytes."""

    fields: list[tuple[str, int, int, int]]
    height: int
    width: int
    point_step: int
    row_step: int
    is_bigendian: bool
    data: bytes


def make_cloud(
    points: np.ndarray,
    xyz_type: str = "f4",
    intensity_type: str | None = "f4",
    padding: int = 4,
    height: int = 1,
    row_padding: int = 0,
    bigendian: bool = False,
) -> Cloud:
    """``points`` (N, 4) as a PointCloud2 payload: x, y, z of ``xyz_type``, ``padding`` bytes,
    intensity of ``intensity_type`` (None: no intensity), a uint16 ``ring``, then 3 bytes;
    ``height`` rows (N must divide), each followed by ``row_padding`` bytes."""
    order = ">" if bigendian else "<"
    size = np.dtype(xyz_type).itemsize
    names, formats, offsets = ["x", "y", "z"], [order + xyz_type] * 3, [0, size, 2 * size]
    offset = 3 * size + padding
    if intensity_type is not None:
        names.append("intensity")
        formats.append(order + intensity_type)
        offsets.append(offset)
        offset += np.dtype(intensity_type).itemsize
    names.append("ring")
    formats.append(order + "u2")
    offsets.append(offset)
    step = offset + 2 + 3
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    records = np.zeros(len(points), dtype=dtype)
    for k, name in enumerate(names[: 4 if intensity_type else 3]):
        records[name] = points[:, k]
    records["ring"] = np.arange(len(points)) % 64
    width = len(points) // height
    rows = np.frombuffer(records.tobytes(), np.uint8).reshape(height, width * step)
    rows = np.concatenate([rows, np.full((height, row_padding), 0xAB, np.uint8)], axis=1)
    fields = [(n, o, DATATYPE[f[1:]], 1) for n, f, o in zip(names, formats, offsets)]
    return Cloud(fields, height, width, step, width * step + row_padding, bigendian, rows.tobytes())


def scan_points(rng: np.random.Generator, n: int = 120) -> np.ndarray:
    """(n, 4) float32 points (x, y, z, intensity)."""
    xyz = rng.uniform(-30, 30, (n, 3))
    return np.column_stack([xyz, rng.uniform(0, 100, n)]).astype(np.float32)


def _ros_message(typestore, cloud: Cloud, stamp: tuple[int, int], ros1: bool):
    types = typestore.types
    time = types["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1])
    header_type = types["std_msgs/msg/Header"]
    header = (
        header_type(seq=0, stamp=time, frame_id="lidar")
        if ros1
        else header_type(stamp=time, frame_id="lidar")
    )
    field_type = types["sensor_msgs/msg/PointField"]
    return types[POINTCLOUD2](
        header=header,
        height=cloud.height,
        width=cloud.width,
        fields=[field_type(name=n, offset=o, datatype=d, count=c) for n, o, d, c in cloud.fields],
        is_bigendian=cloud.is_bigendian,
        point_step=cloud.point_step,
        row_step=cloud.row_step,
        data=np.frombuffer(cloud.data, np.uint8).copy(),
        is_dense=False,
    )


def write_bag(
    path: Path,
    clouds: list[Cloud],
    stamps: list[tuple[int, int]],
    topic: str | None = "/points",
    version: str = "ros1",
    extra_topic: str | None = "/status",
) -> Path:
    """A bag holding ``clouds`` on ``topic`` (log time = stamp + 5 ms) and, on
    ``extra_topic``, std_msgs/String messages (one, when ``topic`` is None). ``version``:
    "ros1" (a .bag file), "sqlite3" or "mcap" (a ROS 2 bag folder with that storage)."""
    from rosbags.typesys import Stores, get_typestore

    if version == "ros1":
        from rosbags.rosbag1 import Writer

        typestore = get_typestore(Stores.ROS1_NOETIC)
        writer, serialize = Writer(path), typestore.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        typestore = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if version == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
        serialize = typestore.serialize_cdr
    with writer:
        clouds_conn = topic and writer.add_connection(topic, POINTCLOUD2, typestore=typestore)
        text_conn = None
        if extra_topic:
            text_conn = writer.add_connection(
                extra_topic, "std_msgs/msg/String", typestore=typestore
            )
        for cloud, stamp in zip(clouds, stamps):
            log_time = stamp[0] * 10**9 + stamp[1] + 5_000_000
            msg = _ros_message(typestore, cloud, stamp, version == "ros1")
            writer.write(clouds_conn, log_time, serialize(msg, POINTCLOUD2))
            if text_conn is not None:
                text = typestore.types["std_msgs/msg/String"](data="ok")
                writer.write(text_conn, log_time + 1, serialize(text, "std_msgs/msg/String"))
        if text_conn is not None and not clouds:
            text = typestore.types["std_msgs/msg/String"](data="ok")
            writer.write(text_conn, 1, serialize(text, "std_msgs/msg/String"))
    return path


def write_mcap(
    path: Path,
    clouds: list[Cloud],
    stamps: list[tuple[int, int]],
    topic: str = "/points",
    extra_topic: str | None = "/status",
) -> Path:
    """An MCAP file (mcap-ros2's writer) with ``clouds`` on ``topic``, log time = stamp +
    5 ms, and std_msgs/String messages on ``extra_topic``."""
    from mcap_ros2.writer import Writer

    with path.open("wb") as stream:
        writer = Writer(stream)
        schema = writer.register_msgdef("sensor_msgs/msg/PointCloud2", POINTCLOUD2_MSGDEF)
        text_schema = writer.register_msgdef("std_msgs/msg/String", "string data\n")
        for cloud, stamp in zip(clouds, stamps):
            log_time = stamp[0] * 10**9 + stamp[1] + 5_000_000
            message = {
                "header": {"stamp": {"sec": stamp[0], "nanosec": stamp[1]}, "frame_id": "lidar"},
                "height": cloud.height,
                "width": cloud.width,
                "fields": [
                    {"name": n, "offset": o, "datatype": d, "count": c}
                    for n, o, d, c in cloud.fields
                ],
                "is_bigendian": cloud.is_bigendian,
                "point_step": cloud.point_step,
                "row_step": cloud.row_step,
                "data": cloud.data,
                "is_dense": False,
            }
            writer.write_message(topic, schema, message, log_time=log_time, publish_time=log_time)
            if extra_topic:
                writer.write_message(
                    extra_topic, text_schema, {"data": "ok"}, log_time=log_time + 1
                )
        writer.finish()
    return path


def write_ply(path: Path, points: np.ndarray, text: bool = False, intensity: str = "intensity"):
    """A ``.ply`` (plyfile) of ``points`` (N, 4): float x, y, z, the intensity property
    ``intensity`` (None: none) and a uchar ``red``."""
    from plyfile import PlyData, PlyElement

    names = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    if intensity:
        names.append((intensity, "f4"))
    names.append(("red", "u1"))
    vertices = np.zeros(len(points), dtype=names)
    for k, (name, _) in enumerate(names[:-1]):
        vertices[name] = points[:, k]
    PlyData([PlyElement.describe(vertices, "vertex")], text=text).write(str(path))
    return path


def write_las(path: Path, points: np.ndarray, offset=(0.0, 0.0, 0.0)) -> Path:
    """A ``.las`` / ``.laz`` (laspy) of ``points`` (N, 4), millimetre scale, integer
    intensity; ``offset`` added to x, y, z (a georeferenced file)."""
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.asarray(offset, dtype=np.float64)
    las = laspy.LasData(header)
    las.x = points[:, 0].astype(np.float64) + offset[0]
    las.y = points[:, 1].astype(np.float64) + offset[1]
    las.z = points[:, 2].astype(np.float64) + offset[2]
    las.intensity = points[:, 3].astype(np.uint16)
    las.write(str(path))
    return path
