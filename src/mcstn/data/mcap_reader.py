"""MCAP files read with ``mcap`` and ``mcap-ros2-support`` (the ``[recordings]`` extra):
ROS 2 (CDR-encoded) PointCloud2 channels. One topic becomes a
:class:`~mcstn.data.sequence.RecordingScans`. (A ROS 2 bag folder with MCAP storage is read
by :mod:`mcstn.data.rosbag`; either reads its ``.mcap`` file.)"""

from __future__ import annotations

import contextlib
from pathlib import Path

from mcstn.data.extras import require
from mcstn.data.sequence import RecordingScans
from mcstn.errors import ScanError


@contextlib.contextmanager
def open_mcap(path: Path):
    """An ``mcap`` reader of ``path`` decoding ROS 2 messages; its errors become ScanError."""
    require("mcap", "MCAP files")
    require("mcap_ros2", "ROS 2 messages in MCAP files")
    from mcap.exceptions import DecoderNotFoundError, McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    try:
        with path.open("rb") as stream:
            yield make_reader(stream, decoder_factories=[DecoderFactory()])
    except ScanError:
        raise
    except DecoderNotFoundError as exc:
        raise ScanError(
            f"{path}: {exc}; this reader decodes ROS 2 (cdr) messages of MCAP files"
        ) from None
    except (McapError, OSError, ValueError, KeyError, EOFError) as exc:
        message = f"cannot read the MCAP file ({type(exc).__name__}: {exc})"
        raise ScanError(f"{path}: {message}") from None


class McapScans(RecordingScans):
    """The scans of one PointCloud2 topic of an MCAP file."""

    kind = "MCAP file"

    def topics(self) -> dict[str, str]:
        with open_mcap(self.source) as reader:
            summary = reader.get_summary()
            if summary is not None:
                channels, schemas = summary.channels.values(), summary.schemas
                return {c.topic: _schema_name(schemas.get(c.schema_id)) for c in channels}
            return {c.topic: _schema_name(s) for s, c, _ in reader.iter_messages()}

    def messages(self, start: int | None = None, stop: int | None = None):
        with open_mcap(self.source) as reader:
            for item in reader.iter_decoded_messages(
                topics=[self.topic], starting_at=start, ending_before=stop
            ):
                yield item.message.log_time, item.decoded_message


def _schema_name(schema) -> str:
    return schema.name if schema is not None else "(no schema)"
