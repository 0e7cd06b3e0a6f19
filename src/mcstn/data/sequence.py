"""Sequences of scans, one per frame, whatever they are read from (a folder of scan files
or a recording's PointCloud2 topic): frame ``i``'s points as (N, 4) float32 x, y, z,
intensity in the sensor frame (metres), a name per frame for the outputs, and the frame's
time in seconds where the source records it (``timestamps``, None where unknown)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mcstn.data.pointcloud2 import decode_pointcloud2, is_pointcloud2, stamp_seconds
from mcstn.data.scans import list_scans, read_scan
from mcstn.errors import ScanError


class ScanSequence:
    """Scans in frame order. Subclasses set ``source``, ``kind``, ``names`` and
    ``timestamps`` and implement :meth:`read`."""

    source: Path
    kind: str  # what the source is, in words ("folder of scans", "ROS 1 bag", ...)
    names: list[str]  # one per frame: the file name, or "<recording>#<index>"
    timestamps: list[float | None]  # seconds per frame (sensor clock); None: unknown

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: int) -> np.ndarray:
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame {index} of {len(self)}")
        return self.read(index % len(self))

    def __iter__(self) -> Iterator[np.ndarray]:
        for index in range(len(self)):
            yield self.read(index)

    def read(self, index: int) -> np.ndarray:
        """The points of frame ``index`` (N, 4) float32."""
        raise NotImplementedError

    @property
    def has_timestamps(self) -> bool:
        """Whether every frame's time is known."""
        return bool(self.timestamps) and all(t is not None for t in self.timestamps)


class FolderScans(ScanSequence):
    """One scan file per frame in a folder, sorted by name (:mod:`mcstn.data.scans`)."""

    kind = "folder of scans"

    def __init__(self, folder: str | Path) -> None:
        self.source = Path(folder)
        self.paths = list_scans(self.source)
        self.names = [p.name for p in self.paths]
        self.timestamps = [None] * len(self.paths)

    def read(self, index: int) -> np.ndarray:
        return read_scan(self.paths[index])


def choose_topic(source: Path, topics: dict[str, str], topic: str | None) -> str:
    """The PointCloud2 topic to read among ``topics`` ({name: message type}): ``topic``, or
    the only PointCloud2 topic when ``topic`` is None. Errors list the PointCloud2 topics."""
    clouds = sorted(name for name, type_name in topics.items() if is_pointcloud2(type_name))
    listed = ", ".join(clouds) if clouds else "none"
    if topic is None:
        if len(clouds) == 1:
            return clouds[0]
        if not clouds:
            others = ", ".join(f"{n} ({t})" for n, t in sorted(topics.items())) or "none"
            raise ScanError(f"{source}: no sensor_msgs/PointCloud2 topic (topics: {others})")
        raise ScanError(f"{source}: several PointCloud2 topics ({listed}); choose one: --topic")
    if topic not in topics:
        raise ScanError(f"{source}: no topic {topic!r}; its PointCloud2 topics: {listed}")
    if not is_pointcloud2(topics[topic]):
        raise ScanError(
            f"{source}: topic {topic} holds {topics[topic]}, not sensor_msgs/PointCloud2; "
            f"its PointCloud2 topics: {listed}"
        )
    return topic


class RecordingScans(ScanSequence):
    """The messages of one PointCloud2 topic of a recording, in log-time order. Opening reads
    the topic once for every message's log time and header stamp; frames are decoded when
    read. ``timestamps``: the header stamp, or the log time where the stamp is zero.

    Subclasses implement :meth:`topics` ({name: message type}) and :meth:`messages`
    (``(log time ns, decoded message)`` of the topic between two log times)."""

    def __init__(self, source: str | Path, topic: str | None = None) -> None:
        self.source = Path(source)
        self.topic = choose_topic(self.source, self.topics(), topic)
        self.log_times: list[int] = []  # ns, per frame
        self.timestamps = []
        for log_time, msg in self.messages():
            self.log_times.append(int(log_time))
            stamp = stamp_seconds(msg)
            self.timestamps.append(stamp if stamp is not None else log_time * 1e-9)
        if not self.log_times:
            raise ScanError(f"{self.source}: topic {self.topic} holds no messages")
        self.names = [f"{self.source.name}#{i}" for i in range(len(self.log_times))]

    def topics(self) -> dict[str, str]:
        raise NotImplementedError

    def messages(self, start: int | None = None, stop: int | None = None):
        """``(log time ns, message)`` of ``self.topic`` with start <= log time < stop."""
        raise NotImplementedError

    def read(self, index: int) -> np.ndarray:
        log_time = self.log_times[index]
        nth = index - self.log_times.index(log_time)  # messages sharing one log time
        for k, (_, msg) in enumerate(self.messages(log_time, log_time + 1)):
            if k == nth:
                return self._decode(msg, index)
        raise ScanError(f"{self.source}: message {index} of {self.topic} is gone")

    def __iter__(self) -> Iterator[np.ndarray]:
        for index, (_, msg) in enumerate(self.messages()):
            if index >= len(self):
                break
            yield self._decode(msg, index)

    def _decode(self, msg, index: int) -> np.ndarray:
        try:
            return decode_pointcloud2(msg)
        except ScanError as exc:
            raise ScanError(f"{self.source}: {self.topic} message {index}: {exc}") from None
