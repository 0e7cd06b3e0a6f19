"""Point-cloud files: KITTI ``.bin`` (float32 x, y, z, reflectance), ``.npy`` (N x >=3) and
``.pcd`` (ASCII or binary; fields x y z [intensity]). Points are in the file's sensor frame,
metres; readers return (N, 4) float32 (x, y, z, intensity; intensity 0 when absent)."""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path

import numpy as np

from mcstn.errors import ScanError

log = logging.getLogger(__name__)

SCAN_SUFFIXES = (".bin", ".npy", ".pcd")
_INTENSITY_NAMES = ("intensity", "reflectance", "i", "remission")
# what numpy / parsing may raise on a corrupt file; all become ScanError
_READ_ERRORS = (OSError, ValueError, TypeError, IndexError, KeyError, EOFError, MemoryError)
_READ_ERRORS += (OverflowError, SyntaxError)


def read_scan(
    path: str | Path, return_dropped: bool = False, bin_columns: int = 4
) -> np.ndarray | tuple[np.ndarray, int]:
    """Read a scan as (N, 4) float32. Rows holding NaN/inf are dropped; with
    ``return_dropped`` the result is ``(points, number_dropped)``. Raises :class:`ScanError`
    (naming the file) for a missing, empty, truncated or unreadable file. ``bin_columns`` is
    the number of float32 values per point of a ``.bin`` file (KITTI 4; nuScenes
    ``.pcd.bin`` 5: x, y, z, intensity, ring); the first four are kept."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SCAN_SUFFIXES:
        raise ScanError(f"{path}: unknown scan format {suffix!r} (use .bin, .npy or .pcd)")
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
    try:
        if suffix == ".bin":
            points = _read_bin(path, size, bin_columns)
        elif suffix == ".npy":
            points = _read_npy(path)
        else:
            points = _read_pcd(path)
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


def _read_bin(path: Path, size: int, columns: int = 4) -> np.ndarray:
    if size % (4 * columns):
        raise ScanError(
            f"{path}: size {size} bytes is not a multiple of {4 * columns} "
            f"(float32 x {columns} per point); the file is truncated or of another format"
        )
    return np.fromfile(path, dtype="<f4").reshape(-1, columns)[:, :4]


def _read_npy(path: Path) -> np.ndarray:
    arr = np.load(path, allow_pickle=False)
    if not isinstance(arr, np.ndarray) or arr.ndim != 2 or arr.shape[1] < 3:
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


_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4"}
_PCD_TYPES.update({("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"})


def _read_pcd(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    header: dict[str, list[str]] = {}
    pos = 0
    while "DATA" not in header:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise ScanError(f"{path}: .pcd header has no DATA line")
        try:
            line = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise ScanError(f"{path}: .pcd header is not ASCII") from None
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key.upper()] = values
    for key in ("FIELDS", "SIZE", "TYPE", "DATA"):
        if key not in header:
            raise ScanError(f"{path}: .pcd header lacks {key}")
    fields = header["FIELDS"]
    sizes = [int(s) for s in header["SIZE"]]
    types = [t.upper() for t in header["TYPE"]]
    counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
    if not (len(fields) == len(sizes) == len(types) == len(counts)) or not fields:
        raise ScanError(f"{path}: .pcd FIELDS/SIZE/TYPE/COUNT lengths differ")
    if len(set(fields)) != len(fields):
        raise ScanError(f"{path}: .pcd FIELDS repeat a name")
    if any(c < 1 or c > 1024 for c in counts):
        raise ScanError(f"{path}: .pcd COUNT values must be 1..1024")
    dtype_fields = []
    for name, size, type_, count in zip(fields, sizes, types, counts):
        code = _PCD_TYPES.get((type_, size))
        if code is None:
            raise ScanError(f"{path}: .pcd field {name} has unsupported TYPE {type_} SIZE {size}")
        dtype_fields.append((name, "<" + code, (count,)) if count > 1 else (name, "<" + code))
    dtype = np.dtype(dtype_fields)
    for name in ("x", "y", "z"):
        if name not in fields:
            raise ScanError(f"{path}: .pcd has no field {name!r} (fields: {' '.join(fields)})")
    if "POINTS" in header:
        n = int(header["POINTS"][0])
    else:
        n = int(header.get("WIDTH", ["0"])[0]) * int(header.get("HEIGHT", ["1"])[0])
    if n < 0:
        raise ScanError(f"{path}: .pcd has a negative point count")
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    body = raw[pos:]
    if mode == "binary":
        if len(body) < n * dtype.itemsize:
            raise ScanError(
                f"{path}: .pcd binary body has {len(body)} bytes, {n} points need "
                f"{n * dtype.itemsize}: the file is truncated"
            )
        data = np.frombuffer(body, dtype=dtype, count=n)
    elif mode == "ascii":
        try:
            text = body.decode("ascii")
        except UnicodeDecodeError:
            raise ScanError(f"{path}: .pcd ASCII body is not ASCII") from None
        rows = [r.split() for r in text.splitlines() if r.strip()]
        width = sum(counts)
        if len(rows) < n:
            raise ScanError(f"{path}: .pcd ASCII body has {len(rows)} rows, header says {n}")
        rows = rows[:n]
        if any(len(r) != width for r in rows):
            raise ScanError(f"{path}: .pcd ASCII rows must have {width} values")
        flat = np.array([float(v) for r in rows for v in r], dtype=np.float64).reshape(n, width)
        offsets = np.cumsum([0] + counts)
        col = {name: flat[:, offsets[i]] for i, name in enumerate(fields)}
        inten = next((col[k] for k in _INTENSITY_NAMES if k in col), None)
        return _to_xyzi(np.stack([col["x"], col["y"], col["z"]], 1), inten)
    else:
        raise ScanError(f"{path}: .pcd DATA {mode!r} is not supported (use ascii or binary)")

    def column(name: str) -> np.ndarray:
        values = data[name]
        return values[:, 0] if values.ndim > 1 else values

    xyz = np.stack([column("x"), column("y"), column("z")], 1).astype(np.float64)
    inten = next((column(k) for k in _INTENSITY_NAMES if k in fields), None)
    return _to_xyzi(xyz, inten)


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


def list_scans(directory: str | Path) -> list[Path]:
    """Scan files (.bin, .npy, .pcd) in ``directory``, sorted by name."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ScanError(f"{directory}: scan directory not found")
    return sorted(
        (p for p in directory.iterdir() if p.suffix.lower() in SCAN_SUFFIXES and p.is_file()),
        key=lambda p: p.name,
    )


__all__ = ["SCAN_SUFFIXES", "list_scans", "read_scan", "write_bin", "write_npy", "write_pcd"]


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
