"""Point-cloud files: .bin / .npy / .pcd readers and writers and their failure modes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcstn.data.scans import list_scans, read_scan, write_bin, write_npy, write_pcd
from mcstn.errors import MCSTNError, ScanError


@pytest.fixture
def points(rng) -> np.ndarray:
    return rng.normal(size=(257, 4)).astype(np.float32) * 10


def test_real_scan(kitti_shared_root):
    pts = read_scan(kitti_shared_root / "velodyne" / "0000" / "000000.bin")
    assert pts.shape == (123397, 4) and pts.dtype == np.float32


@pytest.mark.parametrize("writer, suffix", [(write_bin, ".bin"), (write_npy, ".npy")])
def test_bin_npy_round_trip(tmp_path, points, writer, suffix):
    writer(tmp_path / f"s{suffix}", points)
    back = read_scan(tmp_path / f"s{suffix}")
    assert back.dtype == np.float32 and back.shape == (257, 4)
    np.testing.assert_array_equal(back, points)


@pytest.mark.parametrize("binary", [True, False])
def test_pcd_round_trip(tmp_path, points, binary):
    write_pcd(tmp_path / "s.pcd", points, binary=binary)
    head = (tmp_path / "s.pcd").read_bytes()[:300]
    assert (b"DATA binary" in head) == binary
    back = read_scan(tmp_path / "s.pcd")
    np.testing.assert_array_equal(back, points)


def test_xyz_only_gets_zero_intensity(tmp_path, points):
    np.save(tmp_path / "xyz.npy", points[:, :3].astype(np.float64))
    back = read_scan(tmp_path / "xyz.npy")
    np.testing.assert_allclose(back[:, :3], points[:, :3])
    assert np.all(back[:, 3] == 0)
    write_pcd(tmp_path / "xyz.pcd", points[:, :3], binary=False)
    assert np.all(read_scan(tmp_path / "xyz.pcd")[:, 3] == 0)


def test_pcd_with_other_field_layout(tmp_path):
    header = (
        "VERSION 0.7\nFIELDS intensity x y z ring\nSIZE 1 8 8 8 2\nTYPE U F F F U\n"
        "COUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
    )
    dtype = np.dtype([("i", "u1"), ("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("r", "<u2")])
    body = np.array([(7, 1.0, 2.0, 3.0, 5), (9, 4.0, 5.0, 6.0, 1)], dtype=dtype).tobytes()
    (tmp_path / "o.pcd").write_bytes(header.encode() + body)
    np.testing.assert_array_equal(read_scan(tmp_path / "o.pcd"), [[1, 2, 3, 7], [4, 5, 6, 9]])


def test_nan_rows_dropped_and_counted(tmp_path, points):
    points[[3, 10, 11], [0, 2, 3]] = [np.nan, np.inf, -np.inf]
    for path, writer in ((tmp_path / "n.bin", write_bin), (tmp_path / "n.pcd", write_pcd)):
        writer(path, points)
        pts, dropped = read_scan(path, return_dropped=True)
        assert dropped == 3 and pts.shape == (254, 4)
        assert np.all(np.isfinite(pts))
        assert read_scan(path).shape == (254, 4)


def test_truncated_bin(tmp_path, points):
    write_bin(tmp_path / "t.bin", points)
    data = (tmp_path / "t.bin").read_bytes()
    (tmp_path / "t.bin").write_bytes(data[:-6])
    with pytest.raises(ScanError, match=r"t\.bin.*not a multiple of 16"):
        read_scan(tmp_path / "t.bin")


def test_empty_and_missing(tmp_path):
    (tmp_path / "e.bin").write_bytes(b"")
    with pytest.raises(ScanError, match=r"e\.bin.*empty"):
        read_scan(tmp_path / "e.bin")
    with pytest.raises(ScanError, match=r"gone\.bin.*not found"):
        read_scan(tmp_path / "gone.bin")
    with pytest.raises(ScanError, match="unknown scan format"):
        read_scan(tmp_path / "x.xyz")


def test_truncated_pcd_and_bad_npy(tmp_path, points):
    write_pcd(tmp_path / "t.pcd", points)
    data = (tmp_path / "t.pcd").read_bytes()
    (tmp_path / "t.pcd").write_bytes(data[:-10])
    with pytest.raises(ScanError, match="truncated"):
        read_scan(tmp_path / "t.pcd")
    np.save(tmp_path / "flat.npy", np.zeros(12))
    with pytest.raises(ScanError, match="N x >=3"):
        read_scan(tmp_path / "flat.npy")


def test_list_scans(tmp_path, points):
    for name in ("000002.bin", "000000.pcd", "000001.npy"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "notes.txt").write_text("x")
    assert [p.name for p in list_scans(tmp_path)] == ["000000.pcd", "000001.npy", "000002.bin"]
    with pytest.raises(ScanError):
        list_scans(tmp_path / "missing")


_PCD_HEADER = (
    b"VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
    b"WIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA "
)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from([".bin", ".pcd", ".npy"]),
    st.sampled_from(
        [b"", b"\x93NUMPY"]
        + [_PCD_HEADER + k for k in (b"binary\n", b"ascii\n", b"binary_compressed\n")]
    ),
    st.binary(max_size=300),
)
def test_random_bytes_raise_only_project_errors(tmp_path, suffix, prefix, data):
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(prefix + data)
    try:
        pts = read_scan(path)
    except MCSTNError:
        return
    assert pts.ndim == 2 and pts.shape[1] == 4 and pts.dtype == np.float32
    assert np.all(np.isfinite(pts))


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_mutated_pcd_headers_raise_only_project_errors(tmp_path, data):
    tokens = (_PCD_HEADER + b"binary\n").decode().replace("\n", " \n ").split(" ")
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(tokens) - 1))
        tokens[i] = data.draw(
            st.sampled_from(["", "0", "-1", "99999999999", "x", "F", "I", "U", "3", "\n", "é"])
        )
    path = tmp_path / "fuzz.pcd"
    path.write_bytes(" ".join(tokens).encode() + np.zeros(12, np.float32).tobytes())
    try:
        read_scan(path)
    except MCSTNError:
        pass


def test_npy_that_is_a_zip_is_a_scan_error(tmp_path):
    bad = tmp_path / "a.npy"
    bad.write_bytes(b"PK\x03\x04")
    with pytest.raises(ScanError):
        read_scan(bad)
    archive = tmp_path / "b.npy"
    with open(archive, "wb") as fh:
        np.savez(fh, x=np.zeros((3, 4)))
    with pytest.raises(ScanError, match="one N x >=3 array"):
        read_scan(archive)


def test_check_scan_file_reads_only_sizes_and_headers(tmp_path):
    from mcstn.data.scans import check_scan_file

    points = np.arange(40, dtype=np.float32).reshape(10, 4)
    for name, write in (("a.bin", write_bin), ("a.npy", write_npy), ("a.pcd", write_pcd)):
        write(tmp_path / name, points)
        size = check_scan_file(tmp_path / name)
        assert size == (tmp_path / name).stat().st_size
        (tmp_path / f"cut_{name}").write_bytes((tmp_path / name).read_bytes()[:-8])
        with pytest.raises(ScanError, match=f"cut_{name}"):
            check_scan_file(tmp_path / f"cut_{name}")
    (tmp_path / "wide.npy").write_bytes(b"")
    np.save(tmp_path / "wide.npy", np.zeros((4, 2)))
    with pytest.raises(ScanError, match="N x >=3"):
        check_scan_file(tmp_path / "wide.npy")
    (tmp_path / "a.ply").write_bytes(b"not a ply")
    with pytest.raises(ScanError, match="signature"):
        check_scan_file(tmp_path / "a.ply")
    with pytest.raises(ScanError, match="not found"):
        check_scan_file(tmp_path / "gone.bin")


def test_a_folder_check_names_bad_and_small_scans(tmp_path):
    from mcstn.data.sequence import FolderScans

    for i in range(4):
        write_bin(tmp_path / f"{i:06d}.bin", np.ones((1000 if i != 2 else 10, 4)))
    (tmp_path / "000004.bin").write_bytes(b"\0" * 7)
    bad, warnings = FolderScans(tmp_path).check()
    assert list(bad) == [4] and "000004.bin: size 7 bytes" in bad[4]
    assert len(warnings) == 1 and "000002.bin: 160 bytes, 1 % of the folder's median" in warnings[0]


def test_read_timestamps_takes_plain_and_named_lines(tmp_path):
    from mcstn.data.sequence import read_timestamps

    names = ["a.bin", "b.bin"]
    (tmp_path / "t.txt").write_text("time\n1.5\n1.6  # comment\n")
    assert read_timestamps(tmp_path / "t.txt", names) == [1.5, 1.6]
    (tmp_path / "n.txt").write_text("b.bin 2.0\na.bin 1.0\n")
    assert read_timestamps(tmp_path / "n.txt", names) == [1.0, 2.0]
    (tmp_path / "m.txt").write_text("a.bin 1.0\nc.bin 2.0\n")
    with pytest.raises(ScanError, match="no time for b.bin"):
        read_timestamps(tmp_path / "m.txt", names)
    (tmp_path / "x.txt").write_text("1.0\nnan\n")
    with pytest.raises(ScanError, match="x.txt:2"):
        read_timestamps(tmp_path / "x.txt", names)
