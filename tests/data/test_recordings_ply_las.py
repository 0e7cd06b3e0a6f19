"""``.ply`` and ``.las`` / ``.laz`` scans (plyfile's and laspy's writers) in a folder."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from mcstn.data.recordings import open_scans
from mcstn.data.scans import list_scans, read_scan
from mcstn.errors import ScanError

from .recording_files import scan_points, write_las, write_ply


@pytest.mark.parametrize("text", [False, True], ids=["binary", "ascii"])
@pytest.mark.parametrize("intensity", ["intensity", "scalar_Intensity", None])
def test_ply_round_trip(tmp_path, rng, text, intensity):
    pytest.importorskip("plyfile")
    points = scan_points(rng, 30)
    write_ply(tmp_path / "000000.ply", points, text=text, intensity=intensity)
    read = read_scan(tmp_path / "000000.ply")
    np.testing.assert_array_equal(read[:, :3], points[:, :3])
    np.testing.assert_array_equal(read[:, 3], points[:, 3] if intensity else 0)


def test_ply_errors(tmp_path):
    plyfile = pytest.importorskip("plyfile")
    faces = np.zeros(2, dtype=[("a", "i4")])
    plyfile.PlyData([plyfile.PlyElement.describe(faces, "face")]).write(str(tmp_path / "f.ply"))
    with pytest.raises(ScanError, match="no vertex element .*face"):
        read_scan(tmp_path / "f.ply")
    (tmp_path / "g.ply").write_bytes(b"ply\nformat nonsense\n" + bytes(range(200)))
    with pytest.raises(ScanError, match="g.ply: cannot read .ply"):
        read_scan(tmp_path / "g.ply")


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_round_trip(tmp_path, rng, suffix):
    pytest.importorskip("laspy")
    if suffix == ".laz":
        pytest.importorskip("lazrs")
    points = scan_points(rng, 30)
    points[:, :3] = np.round(points[:, :3], 3)
    points[:, 3] = np.round(points[:, 3])
    write_las(tmp_path / f"000000{suffix}", points)
    read = read_scan(tmp_path / f"000000{suffix}")
    np.testing.assert_allclose(read[:, :3], points[:, :3], atol=1e-6, rtol=0)
    np.testing.assert_array_equal(read[:, 3], points[:, 3])


def test_las_in_map_coordinates_warns(tmp_path, rng, caplog):
    pytest.importorskip("laspy")
    write_las(tmp_path / "utm.las", scan_points(rng, 5), offset=(500_000.0, 5_400_000.0, 0))
    with caplog.at_level(logging.WARNING):
        read_scan(tmp_path / "utm.las")
    assert "map coordinates" in caplog.text


def test_garbage_las_is_a_scan_error(tmp_path):
    pytest.importorskip("laspy")
    (tmp_path / "x.las").write_bytes(b"LASF" + bytes(range(256)))
    with pytest.raises(ScanError, match="x.las: cannot read LAS"):
        read_scan(tmp_path / "x.las")


def test_a_folder_mixes_every_format(tmp_path, rng):
    pytest.importorskip("plyfile")
    pytest.importorskip("laspy")
    write_ply(tmp_path / "000001.ply", scan_points(rng, 10))
    write_las(tmp_path / "000002.las", np.round(scan_points(rng, 10), 3))
    assert [p.name for p in list_scans(tmp_path)] == ["000001.ply", "000002.las"]
    assert len(open_scans(tmp_path)) == 2


def test_missing_library_names_the_extra(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "plyfile", None)  # as if not installed
    (tmp_path / "a.ply").write_bytes(b"ply\n")
    with pytest.raises(
        ScanError, match=r"needs the plyfile package: pip install 'mcstn\[recordings\]'"
    ):
        read_scan(tmp_path / "a.ply")
