"""PCL ``.pcd`` point clouds, read as PCL reads them: ``ascii``, ``binary`` and
``binary_compressed`` (LZF) data; fields found by name; padding fields ``_`` (any SIZE, TYPE,
COUNT, including COUNT 0, and repeated) skipped. Points are in the file's sensor frame, metres.
LZF is decoded by the C library ``python-lzf`` (optional extra ``pcd``) when it is installed,
else in pure Python (the same bytes, about 100x slower).

:func:`read_pcd` returns (N, 4) float64 x, y, z, intensity (0 when the file has none);
:func:`mcstn.data.scans.read_scan` turns it into the project's float32 scan.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.errors import ScanError

try:  # optional extra ``pcd``: liblzf's C decoder
    import lzf as _lzf_library
except ImportError:  # pragma: no cover - depends on the environment
    _lzf_library = None

PADDING = "_"
INTENSITY_NAMES = ("intensity", "reflectance", "i", "remission")
DATA_KINDS = ("ascii", "binary", "binary_compressed")
_NUMPY_TYPES = {("F", 4): "f4", ("F", 8): "f8"}
_NUMPY_TYPES.update({("I", n): f"i{n}" for n in (1, 2, 4, 8)})
_NUMPY_TYPES.update({("U", n): f"u{n}" for n in (1, 2, 4, 8)})
_MAX_COUNT = 1 << 20  # elements of one field; far above any real file
_LZF_MAX_RATIO = 100  # one 3-byte LZF back-reference expands to at most 264 bytes


@dataclass(frozen=True)
class PcdField:
    """One entry of FIELDS with its SIZE (bytes), TYPE (F / I / U) and COUNT (elements)."""

    name: str
    size: int
    type: str
    count: int

    @property
    def padding(self) -> bool:
        """True for PCL's padding field ``_``, which holds no data."""
        return self.name == PADDING

    @property
    def nbytes(self) -> int:
        """Bytes the field takes in one point (SIZE x COUNT)."""
        return self.size * self.count


@dataclass(frozen=True)
class PcdHeader:
    """A parsed header: the fields in file order, the number of points, the DATA kind and the
    byte offset where the data starts."""

    fields: tuple[PcdField, ...]
    points: int
    data: str
    data_offset: int

    @property
    def point_step(self) -> int:
        """Bytes of one point in ``binary`` data (padding included)."""
        return sum(f.nbytes for f in self.fields)

    def field(self, name: str) -> PcdField | None:
        """The non-padding field called ``name``, or None."""
        return next((f for f in self.fields if f.name == name), None)


def read_pcd(path: str | Path) -> np.ndarray:
    """The points of a ``.pcd`` file as (N, 4) float64 x, y, z, intensity. Raises
    :class:`ScanError` naming the file (and the field) for a malformed file."""
    path = Path(path)
    raw = path.read_bytes()
    header = parse_header(path, raw)
    wanted = _wanted_fields(path, header)
    body = memoryview(raw)[header.data_offset :]
    if header.data == "binary":
        columns = _binary_columns(path, header, wanted, body)
    elif header.data == "binary_compressed":
        columns = _compressed_columns(path, header, wanted, body)
    else:
        columns = _ascii_columns(path, header, wanted, bytes(body))
    out = np.zeros((header.points, 4), dtype=np.float64)
    for i, name in enumerate(wanted):
        if name is not None:
            with np.errstate(over="ignore", invalid="ignore"):
                out[:, i] = columns[name]
    return out


def parse_header(path: Path, raw: bytes) -> PcdHeader:
    """Parse the header of ``raw`` (the whole file) up to and including its DATA line."""
    lines, offset = _header_lines(path, raw)
    for key in ("FIELDS", "SIZE", "TYPE", "DATA"):
        if key not in lines:
            raise ScanError(f"{path}: .pcd header lacks {key}")
    names = lines["FIELDS"]
    if not names:
        raise ScanError(f"{path}: .pcd FIELDS is empty")
    columns = {"SIZE": lines["SIZE"], "TYPE": lines["TYPE"]}
    columns["COUNT"] = lines.get("COUNT", ["1"] * len(names))
    for key, values in columns.items():
        if len(values) != len(names):
            raise ScanError(f"{path}: .pcd {key} has {len(values)} values for {len(names)} FIELDS")
    fields = []
    for i, name in enumerate(names):
        size = _whole(path, columns["SIZE"][i], f"SIZE of field {name!r}", 0, 8)
        count = _whole(path, columns["COUNT"][i], f"COUNT of field {name!r}", 0, _MAX_COUNT)
        fields.append(PcdField(name, size, columns["TYPE"][i].upper(), count))
    seen = [f.name for f in fields if not f.padding]
    for name in seen:
        if seen.count(name) > 1:
            raise ScanError(f"{path}: .pcd FIELDS name {name!r} twice")
    data = lines["DATA"][0].lower() if lines["DATA"] else ""
    if data not in DATA_KINDS:
        raise ScanError(f"{path}: .pcd DATA {data!r} is not one of {', '.join(DATA_KINDS)}")
    return PcdHeader(tuple(fields), _point_count(path, lines), data, offset)


def _header_lines(path: Path, raw: bytes) -> tuple[dict[str, list[str]], int]:
    lines: dict[str, list[str]] = {}
    pos = 0
    while "DATA" not in lines:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise ScanError(f"{path}: .pcd header has no DATA line")
        try:
            line = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise ScanError(f"{path}: .pcd header is not ASCII") from None
        pos = end + 1
        if line and not line.startswith("#"):
            key, *values = line.split()
            lines[key.upper()] = values
    return lines, pos


def _whole(path: Path, text: str, what: str, low: int, high: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ScanError(f"{path}: .pcd {what} is {text!r}, not a whole number") from None
    if not low <= value <= high:
        raise ScanError(f"{path}: .pcd {what} is {value}, outside {low}..{high}")
    return value


def _point_count(path: Path, lines: dict[str, list[str]]) -> int:
    if lines.get("POINTS"):
        return _whole(path, lines["POINTS"][0], "POINTS", 0, 1 << 40)
    width = _whole(path, (lines.get("WIDTH") or ["0"])[0], "WIDTH", 0, 1 << 40)
    return width * _whole(path, (lines.get("HEIGHT") or ["1"])[0], "HEIGHT", 0, 1 << 40)


def _wanted_fields(path: Path, header: PcdHeader) -> list[str | None]:
    """Names of the x, y, z and intensity fields (None: no intensity), checked readable."""
    names = [f.name for f in header.fields if not f.padding]
    wanted: list[str | None] = []
    for name in ("x", "y", "z"):
        if header.field(name) is None:
            raise ScanError(f"{path}: .pcd has no field {name!r} (fields: {' '.join(names)})")
        wanted.append(name)
    wanted.append(next((n for n in INTENSITY_NAMES if header.field(n) is not None), None))
    for name in wanted:
        if name is not None:
            _numpy_type(path, header.field(name))
    return wanted


def _numpy_type(path: Path, field: PcdField) -> str:
    code = _NUMPY_TYPES.get((field.type, field.size))
    if code is None:
        raise ScanError(
            f"{path}: .pcd field {field.name!r} has unsupported TYPE {field.type} "
            f"SIZE {field.size} (use F 4/8, I or U 1/2/4/8)"
        )
    if field.count < 1:
        raise ScanError(f"{path}: .pcd field {field.name!r} has COUNT 0: it holds no value")
    return "<" + code


def _binary_columns(path: Path, header: PcdHeader, wanted, body) -> dict[str, np.ndarray]:
    """Interleaved records of ``point_step`` bytes, fields at their offsets."""
    step, n = header.point_step, header.points
    if len(body) < n * step:
        raise ScanError(
            f"{path}: .pcd binary data has {len(body)} bytes, {n} points of {step} bytes "
            f"need {n * step}: the file is truncated"
        )
    if n == 0:
        return {name: np.zeros(0) for name in wanted if name is not None}
    offsets, start = {}, 0
    for field in header.fields:
        offsets.setdefault(field.name, start)
        start += field.nbytes
    names = [name for name in wanted if name is not None]
    dtype = np.dtype(
        {
            "names": names,
            "formats": [_numpy_type(path, header.field(name)) for name in names],
            "offsets": [offsets[name] for name in names],
            "itemsize": step,
        }
    )
    records = np.frombuffer(body, dtype=dtype, count=n)
    return {name: records[name] for name in names}


def _compressed_columns(path: Path, header: PcdHeader, wanted, body) -> dict[str, np.ndarray]:
    """PCL's ``binary_compressed``: uint32 compressed and uncompressed sizes, then LZF of the
    fields stored one after another (all points' x, then all y, ...; padding included)."""
    if len(body) < 8:
        raise ScanError(f"{path}: .pcd binary_compressed data lacks its two size words")
    packed, unpacked = struct.unpack("<II", body[:8])
    expected = header.points * header.point_step
    if unpacked != expected:
        raise ScanError(
            f"{path}: .pcd binary_compressed holds {unpacked} bytes uncompressed, "
            f"{header.points} points of {header.point_step} bytes need {expected}"
        )
    if len(body) < 8 + packed:
        raise ScanError(
            f"{path}: .pcd binary_compressed data has {len(body) - 8} of its {packed} "
            "compressed bytes: the file is truncated"
        )
    if unpacked > _LZF_MAX_RATIO * packed + 64:
        raise ScanError(f"{path}: .pcd binary_compressed sizes {packed} -> {unpacked} are corrupt")
    data = lzf_decompress(bytes(body[8 : 8 + packed]), unpacked, path)
    columns, start, n = {}, 0, header.points
    for field in header.fields:
        if field.name in wanted and field.name not in columns:
            plane = np.frombuffer(data, _numpy_type(path, field), n * field.count, start)
            columns[field.name] = plane.reshape(n, field.count)[:, 0]
        start += n * field.nbytes
    return columns


def _ascii_columns(path: Path, header: PcdHeader, wanted, body: bytes) -> dict[str, np.ndarray]:
    """One line a point, COUNT values a field (padding fields' values skipped)."""
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise ScanError(f"{path}: .pcd ascii data is not ASCII") from None
    rows = [line.split() for line in text.splitlines() if line.strip()]
    n = header.points
    if len(rows) < n:
        raise ScanError(f"{path}: .pcd ascii data has {len(rows)} rows, the header says {n}")
    rows = rows[:n]
    width = sum(f.count for f in header.fields)
    bad = next((i for i, row in enumerate(rows) if len(row) != width), None)
    if bad is not None:
        raise ScanError(
            f"{path}: .pcd ascii row {bad + 1} has {len(rows[bad])} values, the fields need {width}"
        )
    columns, start = {}, 0
    for field in header.fields:
        if field.name in wanted and field.name not in columns:
            try:
                columns[field.name] = np.array([row[start] for row in rows], dtype=np.float64)
            except ValueError:
                raise ScanError(f"{path}: .pcd field {field.name!r} has a non-number") from None
        start += field.count
    return columns


def lzf_decompress(data: bytes, size: int, path: Path | str = "<lzf>") -> bytes:
    """Decompress LZF (liblzf's format, as PCL writes it) into exactly ``size`` bytes, by
    ``python-lzf`` when installed. Malformed data (or an empty result, which that library
    reports as a failure) go through :func:`lzf_decompress_python` for its exact error."""
    if _lzf_library is not None:
        try:
            out = _lzf_library.decompress(data, size)
        except ValueError:  # corrupt data: the pure-Python decoder says where
            out = None
        if out is not None and len(out) == size:
            return out
    return lzf_decompress_python(data, size, path)


def lzf_decompress_python(data: bytes, size: int, path: Path | str = "<lzf>") -> bytes:
    """Pure-Python LZF decoder into exactly ``size`` bytes (raises :class:`ScanError`).
    Control byte < 32: a literal run of ctrl + 1 bytes; else a back-reference of
    ``ctrl >> 5`` (7: plus the next byte) + 2 bytes, ``((ctrl & 31) << 8) + next + 1`` back."""
    out = bytearray()
    pos, end = 0, len(data)
    while pos < end:
        ctrl = data[pos]
        pos += 1
        if ctrl < 32:
            run = ctrl + 1
            if pos + run > end:
                raise ScanError(f"{path}: LZF literal run overruns the compressed data")
            out += data[pos : pos + run]
            pos += run
            continue
        length = ctrl >> 5
        if length == 7:
            if pos >= end:
                raise ScanError(f"{path}: LZF back-reference is cut off")
            length += data[pos]
            pos += 1
        if pos >= end:
            raise ScanError(f"{path}: LZF back-reference is cut off")
        back = ((ctrl & 31) << 8) + data[pos] + 1
        pos += 1
        length += 2
        if back > len(out):
            raise ScanError(f"{path}: LZF back-reference points before the data start")
        start = len(out) - back
        if back >= length:
            out += out[start : start + length]
        else:  # overlapping copy: the last ``back`` bytes repeat
            chunk = out[start:]
            out += (chunk * (length // back + 1))[:length]
        if len(out) > size:
            break
    if len(out) != size:
        raise ScanError(f"{path}: LZF data decompress to {len(out)} bytes, expected {size}")
    return bytes(out)


__all__ = [
    "PcdField",
    "PcdHeader",
    "lzf_decompress",
    "lzf_decompress_python",
    "parse_header",
    "read_pcd",
]
