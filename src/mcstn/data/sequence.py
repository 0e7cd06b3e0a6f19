"""Sequences of scans, one per frame, whatever they are read from (a folder of scan files
or a recording's PointCloud2 topic): frame ``i``'s points as (N, 4) float32 x, y, z,
intensity in the sensor frame (metres), a name per frame for the outputs, and the frame's
time in seconds where the source records it (``timestamps``, None where unknown)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mcstn.data.pointcloud2 import decode_pointcloud2, is_pointcloud2, stamp_seconds
from mcstn.data.scans import check_scan_file, list_scans, read_scan
from mcstn.errors import ScanError

SMALL_SCAN = 0.25  # a scan file under this share of the folder's median size is reported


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

    def check(self) -> tuple[dict[int, str], list[str]]:
        """What can be checked of every frame before any is read in full: ({frame: why it
        cannot be read}, warnings). The base class checks nothing."""
        return {}, []

    def frames(
        self, skip: dict[int, str] | None = None, errors: str = "raise"
    ) -> Iterator[tuple[int, np.ndarray | None, str | None]]:
        """``(index, points, None)`` of every frame in order; ``(index, None, why)`` for a
        frame of ``skip`` ({index: why}, not read) and, with ``errors="skip"``, for one whose
        read raises :class:`ScanError` (``errors="raise"``: it propagates, naming the frame)."""
        skip = skip or {}
        for index, load in self._loaders():
            if index in skip:
                yield index, None, skip[index]
                continue
            try:
                points = load()
            except ScanError as exc:
                if errors != "skip":
                    raise
                yield index, None, str(exc)
                continue
            yield index, points, None

    def _loaders(self) -> Iterator[tuple[int, object]]:
        """(index, a call that reads that frame) in frame order (default: :meth:`read`)."""
        for index in range(len(self)):
            yield index, lambda index=index: self.read(index)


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

    def check(self) -> tuple[dict[int, str], list[str]]:
        """Every file's size and header (:func:`~mcstn.data.scans.check_scan_file`): the
        frames that cannot be read, and a warning for each file much smaller than the
        folder's median (a copy cut short at a block boundary passes the size checks)."""
        bad: dict[int, str] = {}
        sizes: dict[int, int] = {}
        for index, path in enumerate(self.paths):
            try:
                sizes[index] = check_scan_file(path)
            except ScanError as exc:
                bad[index] = str(exc)
        warnings = []
        if len(sizes) >= 3:
            median = statistics.median(sizes.values())
            for index, size in sizes.items():
                if size < SMALL_SCAN * median:
                    warnings.append(
                        f"{self.paths[index]}: {size} bytes, {100 * size / median:.0f} % of the "
                        f"folder's median scan ({median:.0f} bytes): cut short?"
                    )
        return bad, warnings

    def use_timestamps(self, path: str | Path) -> None:
        """Take the frames' times from ``path`` (:func:`read_timestamps`)."""
        self.timestamps = read_timestamps(path, self.names)


def read_timestamps(path: str | Path, names: list[str]) -> list[float]:
    """The time of each of ``names`` (seconds) from a text file of one line per scan: ``TIME``
    (in the order of the scans) or ``NAME TIME`` / ``NAME,TIME`` (any order, every scan once).
    Blank lines, ``#`` comments and a header line (``file,time``) are skipped. The times must
    be finite and increase from scan to scan. Raises :class:`ScanError` naming the line."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScanError(f"--timestamps {path}: cannot read ({exc})") from None
    entries: list[tuple[int, str | None, float]] = []
    for number, line in enumerate(lines, 1):
        words = line.split("#", 1)[0].replace(",", " ").split()
        if not words:
            continue
        try:
            time = float(words[-1])
        except ValueError:
            if not entries and not any(_is_number(w) for w in words):
                continue  # a header line
            raise ScanError(
                f"--timestamps {path}:{number}: {line.strip()!r} is not a time"
            ) from None
        if len(words) > 2 or not math.isfinite(time):
            raise ScanError(
                f"--timestamps {path}:{number}: expected TIME or NAME TIME (seconds), got "
                f"{line.strip()!r}"
            )
        entries.append((number, words[0] if len(words) == 2 else None, time))
    if len(entries) != len(names):
        raise ScanError(
            f"--timestamps {path}: {len(entries)} times for {len(names)} scans (one line per scan)"
        )
    named = [e for e in entries if e[1] is not None]
    if named and len(named) != len(entries):
        raise ScanError(f"--timestamps {path}: name every scan or none")
    if named:
        by_name = {}
        for number, name, time in entries:
            if name in by_name:
                raise ScanError(f"--timestamps {path}:{number}: {name} given twice")
            by_name[name] = (number, time)
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ScanError(
                f"--timestamps {path}: no time for {', '.join(missing[:3])}"
                + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
                + f" (its names: {', '.join(list(by_name)[:3])}, ...)"
            )
        entries = [(by_name[n][0], n, by_name[n][1]) for n in names]
    for (_, _, before), (number, _, time) in zip(entries, entries[1:]):
        if time <= before:
            raise ScanError(
                f"--timestamps {path}:{number}: {time:g} s does not come after {before:g} s "
                "(one time per scan, in the order of the scans' names)"
            )
    return [time for _, _, time in entries]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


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

    def _loaders(self):
        """The frames' decoders in one pass over the recording (:meth:`ScanSequence.frames`)."""
        for index, (_, msg) in enumerate(self.messages()):
            if index >= len(self):
                break
            yield index, lambda msg=msg, index=index: self._decode(msg, index)

    def _decode(self, msg, index: int) -> np.ndarray:
        try:
            return decode_pointcloud2(msg)
        except ScanError as exc:
            raise ScanError(f"{self.source}: {self.topic} message {index}: {exc}") from None
