"""PCL .pcd files built byte by byte: every DATA kind, padding fields (repeated, COUNT 0),
extra fields before x, and malformed headers that must name the file and the field."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from mcstn.data import pcd
from mcstn.data.pcd import lzf_decompress, lzf_decompress_python, parse_header, read_pcd
from mcstn.data.scans import read_scan
from mcstn.errors import ScanError

# the header of the issue (a LiDAR labelling tool's files): 48 bytes a point
LABELLER_FIELDS = [
    ("x", 4, "F", 1),
    ("y", 4, "F", 1),
    ("z", 4, "F", 1),
    ("_", 1, "U", 4),
    ("intensity", 4, "F", 1),
    ("_", 1, "U", 0),
    ("timestamp", 8, "F", 1),
    ("_", 1, "U", 6),
    ("ring", 2, "U", 1),
    ("_", 1, "U", 12),
]
KINDS = ("ascii", "binary", "binary_compressed")


def lzf_compress(data: bytes) -> bytes:
    """Reference greedy LZF compressor (liblzf's format): literal runs of up to 32 bytes,
    back-references of 3..264 bytes up to 8192 bytes back."""
    out, literal, last_seen = bytearray(), bytearray(), {}

    def flush() -> None:
        while literal:
            chunk = literal[:32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
            del literal[:32]

    i = 0
    while i < len(data):
        key = data[i : i + 3]
        ref = last_seen.get(key) if len(key) == 3 else None
        if len(key) == 3:
            last_seen[key] = i
        if ref is None or i - ref > 8192:
            literal.append(data[i])
            i += 1
            continue
        length, longest = 3, min(264, len(data) - i)
        while length < longest and data[ref + length] == data[i + length]:
            length += 1
        flush()
        back, code = i - ref - 1, length - 2
        out.append((min(code, 7) << 5) | (back >> 8))
        if code >= 7:
            out.append(code - 7)
        out.append(back & 0xFF)
        i += length
    flush()
    return bytes(out)


def _values(rng, n, size, type_, count):
    if type_ == "F":
        return rng.normal(0, 20, (n, count)).astype(f"<f{size}")
    kind = "u" if type_ == "U" else "i"
    return rng.integers(0, 100, (n, count)).astype(f"<{kind}{size}")


def build_pcd(fields, n, kind, rng, extra_header=""):
    """A .pcd file's bytes and the values written per named field ((n, count) arrays)."""
    columns = [_values(rng, n, size, t, c) for _, size, t, c in fields]
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(f[0] for f in fields)}\nSIZE {' '.join(str(f[1]) for f in fields)}\n"
        f"TYPE {' '.join(f[2] for f in fields)}\nCOUNT {' '.join(str(f[3]) for f in fields)}\n"
        f"{extra_header}WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n"
    )
    as_bytes = [c.view(np.uint8).reshape(n, c.shape[1] * c.itemsize) for c in columns]
    if kind == "binary":
        body = np.hstack(as_bytes).tobytes() if n else b""
    elif kind == "binary_compressed":
        raw = b"".join(c.tobytes() for c in as_bytes)
        packed = lzf_compress(raw)
        body = struct.pack("<II", len(packed), len(raw)) + packed
    else:
        lines = [" ".join(repr(float(v)) for c in columns for v in c[i]) for i in range(n)]
        body = "".join(line + "\n" for line in lines).encode()
    named = {f[0]: c for f, c in zip(fields, columns) if f[0] != "_"}
    return header.encode() + body, named


@pytest.mark.parametrize("kind", KINDS)
def test_labelling_tool_layout_reads_as_written(tmp_path, rng, kind):
    data, named = build_pcd(LABELLER_FIELDS, 500, kind, rng)
    path = tmp_path / f"{kind}.pcd"
    path.write_bytes(data)
    header = parse_header(path, data)
    assert header.point_step == 48 and header.points == 500 and header.data == kind
    points = read_pcd(path)
    for i, name in enumerate(("x", "y", "z", "intensity")):
        np.testing.assert_array_equal(points[:, i], named[name][:, 0].astype(np.float64))
    scan = read_scan(path)
    assert scan.dtype == np.float32 and scan.shape == (500, 4)
    np.testing.assert_array_equal(scan[:, 0], named["x"][:, 0])


@pytest.mark.parametrize("kind", KINDS)
def test_fields_before_x_padding_first_and_no_intensity(tmp_path, rng, kind):
    fields = [
        ("_", 4, "F", 0),
        ("ring", 2, "U", 1),
        ("t", 8, "F", 1),
        ("_", 1, "U", 3),
        ("normal", 4, "F", 3),
        ("x", 8, "F", 1),
        ("y", 4, "F", 1),
        ("_", 2, "I", 5),
        ("z", 2, "I", 1),
    ]
    data, named = build_pcd(fields, 37, kind, rng)
    path = tmp_path / "s.pcd"
    path.write_bytes(data)
    points = read_pcd(path)
    expected = np.stack([named[k][:, 0].astype(np.float64) for k in "xyz"], 1)
    np.testing.assert_array_equal(points[:, :3], expected)
    assert np.all(points[:, 3] == 0)


@pytest.mark.parametrize("kind", KINDS)
def test_integer_intensity_and_empty_cloud(tmp_path, rng, kind):
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1), ("reflectance", 1, "U", 1)]
    data, named = build_pcd(fields, 9, kind, rng)
    (tmp_path / "a.pcd").write_bytes(data)
    np.testing.assert_array_equal(read_pcd(tmp_path / "a.pcd")[:, 3], named["reflectance"][:, 0])
    empty, _ = build_pcd(fields, 0, kind, rng)
    (tmp_path / "e.pcd").write_bytes(empty)
    assert read_pcd(tmp_path / "e.pcd").shape == (0, 4)


def test_lzf_known_answer_and_round_trip(rng):
    # literal "abc", then 6 bytes from 3 back (overlapping): "abcabcabc"
    assert lzf_decompress(b"\x02abc\x80\x02", 9) == b"abcabcabc"
    # a long back-reference (length byte): 7 + 2 + 1 = 10 bytes from 1 back
    assert lzf_decompress(b"\x00z\xe0\x01\x00", 11) == b"z" * 11
    for raw in (
        rng.integers(0, 256, 5000).astype(np.uint8).tobytes(),
        np.repeat(rng.integers(0, 4, 300), 37).astype(np.uint8).tobytes(),
        bytes(20000),
    ):
        packed = lzf_compress(raw)
        assert lzf_decompress(packed, len(raw)) == raw
    assert len(lzf_compress(bytes(20000))) < 400  # the back-references were exercised


LZF_BACKENDS = ("python", "library")


def use_lzf_backend(monkeypatch, backend):
    """Make :func:`lzf_decompress` use ``python-lzf`` ("library", skipped when it is not
    installed) or the pure-Python decoder ("python")."""
    if backend == "library":
        monkeypatch.setattr(pcd, "_lzf_library", pytest.importorskip("lzf"))
    else:
        monkeypatch.setattr(pcd, "_lzf_library", None)


def test_lzf_library_and_pure_python_decode_the_same_bytes(rng):
    library = pytest.importorskip("lzf")
    raw = b"".join(c.tobytes() for c in build_pcd(LABELLER_FIELDS, 3000, "binary", rng)[1].values())
    for data in (raw, bytes(5000), rng.integers(0, 256, 4000).astype(np.uint8).tobytes()):
        for packed in (lzf_compress(data), library.compress(data, 2 * len(data) + 64)):
            assert packed is not None
            assert library.decompress(packed, len(data)) == data
            assert lzf_decompress_python(packed, len(data)) == data


@pytest.mark.parametrize("backend", LZF_BACKENDS)
def test_compressed_points_are_the_same_through_either_lzf_decoder(
    tmp_path, rng, monkeypatch, backend
):
    data, named = build_pcd(LABELLER_FIELDS, 2000, "binary_compressed", rng)
    (tmp_path / "c.pcd").write_bytes(data)
    use_lzf_backend(monkeypatch, backend)
    points = read_pcd(tmp_path / "c.pcd")
    for i, name in enumerate(("x", "y", "z", "intensity")):
        np.testing.assert_array_equal(points[:, i], named[name][:, 0].astype(np.float64))
    assert lzf_decompress(b"", 0) == b""  # python-lzf reports an empty result as a failure


@pytest.mark.parametrize("backend", LZF_BACKENDS)
def test_malformed_lzf_gives_the_same_error_through_either_decoder(monkeypatch, backend):
    use_lzf_backend(monkeypatch, backend)
    cases = [
        (b"\x02ab", 5, "literal run overruns"),
        (b"\x02abc\x80", 9, "back-reference is cut off"),
        (b"\x02abc\x90\x02", 9, "points before the data start"),
        (b"\x02abc\x80\x02", 8, "decompress to 9 bytes, expected 8"),
        (b"\x02abc\x80\x02", 10, "decompress to 9 bytes, expected 10"),
    ]
    for data, size, message in cases:
        with pytest.raises(ScanError, match=f"f.pcd: LZF.*{message}"):
            lzf_decompress(data, size, "f.pcd")


def _header(fields, counts, sizes=None, types=None, data="binary"):
    n = len(fields.split())
    return (
        f"VERSION 0.7\nFIELDS {fields}\nSIZE {sizes or ' '.join(['4'] * n)}\n"
        f"TYPE {types or ' '.join(['F'] * n)}\nCOUNT {counts}\nWIDTH 1\nHEIGHT 1\n"
        f"POINTS 1\nDATA {data}\n"
    ).encode()


@pytest.mark.parametrize(
    ("header", "message"),
    [
        (_header("x y z x", "1 1 1 1"), "FIELDS name 'x' twice"),
        (_header("x y z", "0 1 1"), "field 'x' has COUNT 0"),
        (_header("x y z", "1 1 1", sizes="4 4 a"), "SIZE of field 'z' is 'a'"),
        (_header("x y z", "1 1 1", types="F F Q"), "field 'z' has unsupported TYPE Q"),
        (_header("x y z", "1 1 -2"), "COUNT of field 'z' is -2"),
        (_header("x y z", "1 1"), "COUNT has 2 values for 3 FIELDS"),
        (_header("x y", "1 1"), "no field 'z'"),
        (_header("x y z", "1 1 1", data="binary_lzma"), "DATA 'binary_lzma'"),
        (_header("x y z", "1 1 1", data="binary_compressed"), "holds 0 bytes uncompressed"),
    ],
)
def test_malformed_headers_name_file_and_field(tmp_path, header, message):
    path = tmp_path / "bad.pcd"
    path.write_bytes(header + bytes(64))
    with pytest.raises(ScanError, match="bad.pcd") as info:
        read_scan(path)
    assert message in str(info.value)


def test_corrupt_compressed_data_is_a_scan_error(tmp_path, rng):
    data, _ = build_pcd(LABELLER_FIELDS, 50, "binary_compressed", rng)
    (tmp_path / "cut.pcd").write_bytes(data[:-20])
    with pytest.raises(ScanError, match="cut.pcd.*truncated"):
        read_scan(tmp_path / "cut.pcd")
    head = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    wrong_size = data[:head] + struct.pack("<I", 7) + data[head + 4 :]
    (tmp_path / "size.pcd").write_bytes(wrong_size)
    with pytest.raises(ScanError, match="size.pcd"):
        read_scan(tmp_path / "size.pcd")
