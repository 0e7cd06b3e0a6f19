import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.data.scans import write_bin, write_npy, write_pcd

from .track_scenes import tiny_checkpoint


def _scans(rng, frames=4):
    box = np.array([10.0, 0.0, -0.9, 1.7, 4.0, 1.5, 0.1])
    scans = []
    for i in range(frames):
        centre = box[:3] + [0.5 * i, 0.05 * i, 0]
        obj = centre + rng.uniform(-0.5, 0.5, (300, 3)) * [4.0, 1.7, 1.5]
        ground = np.column_stack(
            [rng.uniform(0, 30, 2000), rng.uniform(-10, 10, 2000), np.full(2000, -1.7)]
        )
        pts = np.concatenate([obj, ground])
        scans.append(np.column_stack([pts, rng.uniform(0, 1, len(pts))]).astype(np.float32))
    return box, scans


@pytest.mark.parametrize("fmt", ["bin", "npy", "pcd-binary", "pcd-ascii"])
def test_track_reads_every_scan_format(tmp_path, rng, fmt, capsys):
    box, scans = _scans(rng)
    folder = tmp_path / "scans"
    folder.mkdir()
    for i, points in enumerate(scans):
        if fmt == "bin":
            write_bin(folder / f"{i:06d}.bin", points)
        elif fmt == "npy":
            write_npy(folder / f"{i:06d}.npy", points)
        else:
            write_pcd(folder / f"{i:06d}.pcd", points, binary=fmt == "pcd-binary")
    ckpt = tiny_checkpoint(tmp_path / "model.pt")
    out = tmp_path / "boxes.json"
    code = main(
        [
            "track",
            "--scans",
            str(folder),
            "--box",
            ",".join(map(str, box)),
            "--checkpoint",
            str(ckpt),
            "--out",
            str(out),
        ]
    )
    assert code == 0
    (track,) = json.loads(out.read_text())["tracks"]
    assert track["track_id"] == 0 and track["status"] == "tracked"
    assert [f["frame"] for f in track["frames"]] == list(range(len(scans)))
    np.testing.assert_allclose(track["frames"][0]["box"], box)
    for frame in track["frames"]:
        assert len(frame["box"]) == 7 and np.isfinite(frame["box"]).all()
    csv_lines = out.with_suffix(".csv").read_text().strip().splitlines()
    assert csv_lines[0].startswith("track_id,class,status,first_box_points,frame,file,time")
    assert len(csv_lines) == 5


def test_track_bad_box_is_a_clear_error(tmp_path, capsys):
    ckpt = tiny_checkpoint(tmp_path / "model.pt")
    (tmp_path / "scans").mkdir()
    code = main(
        [
            "track",
            "--scans",
            str(tmp_path / "scans"),
            "--box",
            "1,2,3",
            "--checkpoint",
            str(ckpt),
            "--out",
            str(tmp_path / "o.json"),
        ]
    )
    assert code == 1
    assert "expected 7 numbers" in capsys.readouterr().err


def test_track_truncated_checkpoint_is_a_clear_error(tmp_path, rng, capsys):
    box, scans = _scans(rng, 2)
    (tmp_path / "scans").mkdir()
    for i, points in enumerate(scans):
        write_bin(tmp_path / "scans" / f"{i:06d}.bin", points)
    ckpt = tiny_checkpoint(tmp_path / "model.pt")
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    code = main(
        [
            "track",
            "--scans",
            str(tmp_path / "scans"),
            "--box",
            ",".join(map(str, box)),
            "--checkpoint",
            str(ckpt),
            "--out",
            str(tmp_path / "o.json"),
        ]
    )
    assert code == 1
    assert "truncated or corrupted" in capsys.readouterr().err


NEGATIVE_BOX = "-0.77,-30.94,0.79,1.65,4.92,2.00,4.67"


@pytest.mark.parametrize("form", ["separate", "equals"])
def test_track_accepts_a_box_of_negative_coordinates(tmp_path, rng, form):
    box = np.array([float(v) for v in NEGATIVE_BOX.split(",")])
    _, scans = _scans(rng, 3)
    folder = tmp_path / "scans"
    for i, points in enumerate(scans):  # move the object (and the ground) to the negative box
        points[:, :3] += box[:3] - [10.0, 0.0, -0.9]
        write_bin(folder / f"{i:06d}.bin", points)
    box_args = ["--box", NEGATIVE_BOX] if form == "separate" else [f"--box={NEGATIVE_BOX}"]
    out = tmp_path / "boxes.json"
    ckpt = tiny_checkpoint(tmp_path / "model.pt")
    argv = ["track", "--scans", str(folder), *box_args, "--checkpoint", str(ckpt)]
    assert main([*argv, "--out", str(out)]) == 0
    frames = json.loads(out.read_text())["tracks"][0]["frames"]
    np.testing.assert_allclose(frames[0]["box"], box)
    assert len(frames) == 3 and frames[2]["box"][1] < -25  # tracked near y = -30.9


def test_negative_lists_glue_only_to_the_option_before_them():
    from mcstn.cli.main import glue_negative_lists

    argv = ["track", "--box", "-1,-2.5,3e-1, -4,5,6,7", "--set", "a=-1", "--max", "-3", "-h"]
    assert glue_negative_lists(argv) == [
        "track",
        "--box=-1,-2.5,3e-1, -4,5,6,7",
        "--set",
        "a=-1",
        "--max",
        "-3",
        "-h",
    ]
    assert glue_negative_lists(["--", "-1,2"]) == ["--", "-1,2"]


def test_track_help_mentions_the_equals_form(capsys):
    with pytest.raises(SystemExit):
        main(["track", "--help"])
    assert "--box=" in capsys.readouterr().out
