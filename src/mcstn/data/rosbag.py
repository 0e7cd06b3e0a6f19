"""ROS bags read with ``rosbags`` (the ``[recordings]`` extra): a ROS 1 ``.bag`` file, a
ROS 2 bag folder (``metadata.yaml`` + SQLite ``.db3`` or MCAP storage) or a lone ``.db3``.
One PointCloud2 topic becomes a :class:`~mcstn.data.sequence.RecordingScans`."""

from __future__ import annotations

import contextlib
from pathlib import Path

from mcstn.data.extras import require
from mcstn.data.sequence import RecordingScans
from mcstn.errors import ScanError


@contextlib.contextmanager
def open_bag(path: Path):
    """An open ``rosbags.highlevel.AnyReader`` of ``path``; its errors become ScanError."""
    require("rosbags", "ROS bags")
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.typesys import Stores, get_typestore

    errors = (AnyReaderError, Reader1Error, Reader2Error, OSError, ValueError, KeyError)
    try:
        # the default type store serves old ROS 2 bags that carry no message definitions
        with AnyReader([path], default_typestore=get_typestore(Stores.LATEST)) as reader:
            yield reader
    except ScanError:
        raise
    except errors as exc:
        raise ScanError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from None


class BagScans(RecordingScans):
    """The scans of one PointCloud2 topic of a ROS 1 or ROS 2 bag."""

    def __init__(self, path: str | Path, topic: str | None = None) -> None:
        path = Path(path)
        self.kind = "ROS 1 bag" if path.suffix.lower() == ".bag" else "ROS 2 bag"
        super().__init__(path, topic)

    def topics(self) -> dict[str, str]:
        with open_bag(self.source) as reader:
            return {c.topic: c.msgtype for c in reader.connections}

    def messages(self, start: int | None = None, stop: int | None = None):
        with open_bag(self.source) as reader:
            connections = [c for c in reader.connections if c.topic == self.topic]
            for connection, log_time, raw in reader.messages(connections, start, stop):
                yield log_time, reader.deserialize(raw, connection.msgtype)
