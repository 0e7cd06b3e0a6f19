"""Point-cloud files: KITTI ``.bin`` (float32 x, y, z, reflectance), ``.npy`` (N x >=3),
``.pcd`` (PCL's layout, :mod:`mcstn.data.pcd`: ascii, binary or binary_compressed; fields
x y z [intensity], padding skipped), and with the ``[recordings]`` extra ``.ply``
(:mod:`mcstn.data.ply`) and ``.las`` / ``.laz`` (:mod:`mcstn.data.las`). Points are in the
file's sensor frame, metres; readers return (N, 4) float32 (x, y, z, intensity; intensity 0
when absent)."""

from __future__ import annotations

import logging
import zipfile
from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path

import numpy as np

from mcstn.data.pcd import read_pcd
from mcstn.errors import ScanError

log = logging.getLogger(__name__)

SCAN_SUFFIXES = (".bin", ".npy", ".pcd", ".ply", ".las", ".laz")
SUFFIX_LIST = ".bin, .npy, .pcd, .ply, .las or .laz"
# what numpy / parsing may raise on a corrupt file; all become ScanError
_READ_ERRORS = (OSError, ValueError, TypeError, IndexError, KeyError, EOFError, MemoryError)
_READ_ERRORS += (OverflowError, SyntaxError, zipfile.BadZipFile)  # .npy read as .npz


def _scan_file(path: Path) -> tuple[str, int]:
    """(suffix, size in bytes) of a scan file that exists, is a file, is not empty and has a
    known suffix; else :class:`ScanError` naming it."""
    suffix = path.suffix.lower()
    if suffix not in SCAN_SUFFIXES:
        raise ScanError(f"{path}: unknown scan format {suffix!r} (use {SUFFIX_LIST})")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ScanError(f"{path}: scan file not found") from None
    except OSError as exc:
        raise ScanError(f"{path}: cannot read scan ({exc})") from None
    if not path.is_file():
        raise ScanError(f"{path}: not a file")
    if size == 0:
        raise ScanError(f"{path}: empty scan file")
    return suffix, size


def read_scan(
    path: str | Path, return_dropped: bool = False, bin_columns: int = 4
) -> np.ndarray | tuple[np.ndarray, int]:
    """Read a scan as (N, 4) float32. Rows holding NaN/inf are dropped; with
    ``return_dropped`` the result is ``(points, number_dropped)``. Raises :class:`ScanError`
    (naming the file) for a missing, empty, truncated or unreadable file. ``bin_columns`` is
    the number of float32 values per point of a ``.bin`` file (KITTI 4; nuScenes
    ``.pcd.bin`` 5: x, y, z, intensity, ring); the first four are kept."""
    path = Path(path)
    suffix, size = _scan_file(path)
    try:
        if suffix == ".bin":
            points = _read_bin(path, size, bin_columns)
        elif suffix == ".npy":
            points = _read_npy(path)
        else:
            cloud = _OTHER_READERS[suffix](path)  # (N, 4) float64
            points = _to_xyzi(cloud[:, :3], cloud[:, 3])
    except ScanError:
        raise
    except _READ_ERRORS as exc:
        raise ScanError(f"{path}: cannot read scan ({type(exc).__name__}: {exc})") from None
    finite = np.all(np.isfinite(points), axis=1)
    dropped = int(len(points) - finite.sum())
    if dropped:
        log.warning("%s: dropped %d of %d points holding NaN/inf", path, dropped, len(points))
        points = points[finite]
    points = np.ascontiguousarray(points, dtype=np.float32)
    return (points, dropped) if return_dropped else points


def _read_ply(path: Path) -> np.ndarray:
    from mcstn.data.ply import read_ply

    return read_ply(path)


def _read_las(path: Path) -> np.ndarray:
    from mcstn.data.las import read_las

    return read_las(path)


# suffix -> reader of (N, 4) float64 x, y, z, intensity
_OTHER_READERS = {".pcd": read_pcd, ".ply": _read_ply, ".las": _read_las, ".laz": _read_las}


def _read_bin(path: Path, size: int, columns: int = 4) -> np.ndarray:
    if size % (4 * columns):
        raise ScanError(
            f"{path}: size {size} bytes is not a multiple of {4 * columns} "
            f"(float32 x {columns} per point); the file is truncated or of another format"
        )
    return np.fromfile(path, dtype="<f4").reshape(-1, columns)[:, :4]


def _read_npy(path: Path) -> np.ndarray:
    arr = np.load(path, allow_pickle=False)
    if not isinstance(arr, np.ndarray):
        raise ScanError(f"{path}: .npy scan must be one N x >=3 array, got {type(arr).__name__}")
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise ScanError(f"{path}: .npy scan must be an N x >=3 array, got shape {arr.shape}")
    if arr.dtype.kind not in "fiu":
        raise ScanError(f"{path}: .npy scan must be numeric, got dtype {arr.dtype}")
    return _to_xyzi(arr[:, :3], arr[:, 3] if arr.shape[1] > 3 else None)


def _to_xyzi(xyz: np.ndarray, intensity: np.ndarray | None) -> np.ndarray:
    out = np.zeros((len(xyz), 4), dtype=np.float32)
    with np.errstate(over="ignore", invalid="ignore"):
        out[:, :3] = xyz
        if intensity is not None:
            out[:, 3] = intensity
    return out


def _as_xyzi(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ScanError(f"points must be an N x >=3 array, got shape {pts.shape}")
    return _to_xyzi(pts[:, :3], pts[:, 3] if pts.shape[1] > 3 else None)


def write_bin(path: str | Path, points: np.ndarray) -> None:
    """Write (N, >=3) points as a KITTI ``.bin`` (float32 x, y, z, r; r = 0 when absent)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _as_xyzi(points).astype("<f4").tofile(path)


def write_pcd(path: str | Path, points: np.ndarray, binary: bool = True) -> None:
    """Write (N, >=3) points as ``.pcd`` with float32 fields x y z intensity."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = _as_xyzi(points)
    n = len(pts)
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\n"
        f"SIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {'binary' if binary else 'ascii'}\n"
    )
    if binary:
        body = pts.astype("<f4").tobytes()
    else:
        body = "".join(" ".join(f"{v:.9g}" for v in row) + "\n" for row in pts.tolist()).encode()
    path.write_bytes(header.encode("ascii") + body)


def write_npy(path: str | Path, points: np.ndarray) -> None:
    """Write (N, >=3) points as ``.npy`` (float32, N x 4)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, _as_xyzi(points))


# the first bytes of the formats whose header is not parsed here (it needs an extra)
_SIGNATURES = {".ply": (b"ply\n", b"ply\r\n"), ".las": (b"LASF",), ".laz": (b"LASF",)}
_HEADER_BYTES = 1 << 16  # a .pcd header is read from the first 64 KiB (then the whole file)


def check_scan_file(path: str | Path, bin_columns: int = 4) -> int:
    """Check ``path`` as :func:`read_scan` would read it, from its size and header only (fast
    on a folder of thousands): it exists and is readable, is not empty, a ``.bin`` holds whole
    points, a ``.npy`` is an N x >=3 numeric array with all its data, a ``.pcd`` has a valid
    header and (binary, binary_compressed) all its data, a ``.ply`` / ``.las`` / ``.laz``
    starts with its signature. Returns the size in bytes; raises :class:`ScanError` naming
    the file and the problem. A file that passes can still hold unparsable values (an ascii
    ``.pcd``, a ``.ply`` body): :func:`read_scan` finds those."""
    path = Path(path)
    suffix, size = _scan_file(path)
    try:
        with path.open("rb") as f:
            head = f.read(_HEADER_BYTES)
    except OSError as exc:
        raise ScanError(f"{path}: cannot read scan ({exc})") from None
    if suffix == ".bin" and size % (4 * bin_columns):
        raise ScanError(
            f"{path}: size {size} bytes is not a multiple of {4 * bin_columns} "
            f"(float32 x {bin_columns} per point); the file is truncated or of another format"
        )
    if suffix == ".npy":
        _check_npy_header(path, size)
    elif suffix == ".pcd":
        _check_pcd_header(path, size, head)
    elif suffix in _SIGNATURES and not head.startswith(_SIGNATURES[suffix]):
        raise ScanError(f"{path}: not a {suffix} file (it does not start with its signature)")
    return size


def _check_npy_header(path: Path, size: int) -> None:
    try:
        with path.open("rb") as f:
            version = np.lib.format.read_magic(f)
            read = getattr(np.lib.format, f"read_array_header_{version[0]}_0", None)
            if read is None:
                raise ValueError(f"unknown .npy version {version}")
            shape, _, dtype = read(f)
            offset = f.tell()
    except _READ_ERRORS as exc:
        raise ScanError(f"{path}: not a .npy array ({type(exc).__name__}: {exc})") from None
    if len(shape) != 2 or shape[1] < 3:
        raise ScanError(f"{path}: .npy scan must be an N x >=3 array, got shape {shape}")
    if dtype.kind not in "fiu":
        raise ScanError(f"{path}: .npy scan must be numeric, got dtype {dtype}")
    needed = offset + int(np.prod(shape)) * dtype.itemsize
    if size < needed:
        raise ScanError(f"{path}: .npy data cut short ({size} of {needed} bytes); truncated")


def _check_pcd_header(path: Path, size: int, head: bytes) -> None:
    from mcstn.data.pcd import _wanted_fields, parse_header

    if b"DATA" not in head and size > len(head):
        head = path.read_bytes()
    header = parse_header(path, head)
    _wanted_fields(path, header)  # x, y, z present, of types it reads
    body = size - header.data_offset
    if header.data == "binary":
        needed = header.points * header.point_step
        if body < needed:
            raise ScanError(
                f"{path}: .pcd binary data cut short ({body} of {needed} bytes for "
                f"{header.points} points); truncated"
            )
    elif header.data == "binary_compressed":
        sizes = head[header.data_offset : header.data_offset + 8]
        if len(sizes) < 8:
            raise ScanError(f"{path}: .pcd binary_compressed data cut short; truncated")
        compressed, uncompressed = (int(v) for v in np.frombuffer(sizes, dtype="<u4"))
        if uncompressed != header.points * header.point_step:
            raise ScanError(
                f"{path}: .pcd binary_compressed holds {uncompressed} bytes uncompressed, "
                f"{header.points} points of {header.point_step} bytes need "
                f"{header.points * header.point_step}"
            )
        if body < 8 + compressed:
            raise ScanError(
                f"{path}: .pcd binary_compressed data cut short ({body - 8} of {compressed} "
                "bytes); truncated"
            )
    elif header.points and body <= 0:
        raise ScanError(f"{path}: .pcd ascii data missing ({header.points} points announced)")


def list_scans(directory: str | Path) -> list[Path]:
    """Scan files (.bin, .npy, .pcd, .ply, .las, .laz) in ``directory``, sorted by name."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ScanError(f"{directory}: scan directory not found")
    return sorted(
        (p for p in directory.iterdir() if p.suffix.lower() in SCAN_SUFFIXES and p.is_file()),
        key=lambda p: p.name,
    )


__all__ = [
    "SCAN_SUFFIXES",
    "SUFFIX_LIST",
    "check_scan_file",
    "list_scans",
    "read_scan",
    "write_bin",
    "write_npy",
    "write_pcd",
]


class ScanCache:
    """Bounded LRU cache of scans (``size`` scans; 0 = no caching) shared by the readers.

    ``missing="error"`` lets a :class:`ScanError` of the reader propagate; ``"flag"`` returns
    an empty (0, 4) array instead and records the key in ``missing``. Callers get a copy, so
    they may modify what they receive.
    """

    def __init__(self, size: int = 8, missing: str = "error") -> None:
        if missing not in ("error", "flag"):
            raise ScanError(f"missing must be 'error' or 'flag', got {missing!r}")
        self.size = max(0, int(size))
        self.policy = missing
        self.missing: set = set()
        self._scans: OrderedDict[Hashable, np.ndarray] = OrderedDict()

    def __len__(self) -> int:
        """Scans held now (at most ``size``)."""
        return len(self._scans)

    def get(self, key: Hashable, read: Callable[[], np.ndarray]) -> np.ndarray:
        """The scan of ``key``, read with ``read()`` unless cached."""
        cached = self._scans.get(key)
        if cached is not None:
            self._scans.move_to_end(key)
            return cached.copy()
        try:
            points = read()
        except ScanError:
            if self.policy == "error":
                raise
            self.missing.add(key)
            return np.zeros((0, 4), dtype=np.float32)
        if not self.size:
            return points
        self._scans[key] = points
        while len(self._scans) > self.size:
            self._scans.popitem(last=False)
        return points.copy()
