"""--trajectories replays real KITTI boxes; the CLI; the BEV renderer."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from mcstn.cli.main import main
from mcstn.data.kitti import KittiTracking
from mcstn.simulator import LidarSensor, generate_world
from mcstn.viz.bev import render_bev


def test_trajectories_replay_real_boxes(tmp_path, kitti_shared_root):
    frames = 8
    generate_world(
        tmp_path,
        scenes=1,
        frames=frames,
        seed=0,
        trajectories=kitti_shared_root / "label_02",
        sensor=LidarSensor(n_azimuth=256),
    )
    real = KittiTracking(kitti_shared_root, split=[0], category="all")
    synth = KittiTracking(tmp_path, split=[0], category="all")
    expected = {}
    for t in real.tracklets:
        keep = [i for i, f in enumerate(t.frames) if f < frames]
        if keep:
            expected[(t.track_id, t.category)] = ([t.frames[i] for i in keep], t.boxes[keep])
    got = {(t.track_id, t.category): (t.frames, t.boxes) for t in synth.tracklets}
    assert got.keys() == expected.keys() and got
    for key, (f_exp, b_exp) in expected.items():
        assert got[key][0] == f_exp
        np.testing.assert_allclose(got[key][1], b_exp, atol=1e-6)
    # the replayed objects are in the scans
    t = synth.tracklets[0]
    from mcstn.geometry.boxes import points_in_box

    counts = [points_in_box(synth.load_points(t, i), t.boxes[i]).sum() for i in range(len(t))]
    assert max(counts) > 0


def test_cli_synth_writes_tree_and_preview(tmp_path, capsys):
    out = tmp_path / "world"
    png = tmp_path / "bev.png"
    rc = main(
        [
            "synth",
            "--out",
            str(out),
            "--scenes",
            "1",
            "--frames",
            "3",
            "--seed",
            "2",
            "--azimuth-columns",
            "200",
            "--classes",
            "Car,Pedestrian",
            "--quiet",
            "--preview",
            str(png),
            "--preview-frame",
            "1",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in (out / "velodyne" / "0000").iterdir()) == [
        "000000.bin",
        "000001.bin",
        "000002.bin",
    ]
    assert (out / "label_02" / "0000.txt").is_file() and (out / "calib" / "0000.txt").is_file()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ds = KittiTracking(out, split=[0], category="all")
    assert {t.category for t in ds.tracklets} <= {"Car", "Pedestrian"}
    assert "frames/s" in capsys.readouterr().out


def test_cli_bad_class_is_an_error(tmp_path):
    assert main(["synth", "--out", str(tmp_path), "--classes", "Tram", "--frames", "1"]) == 1


def test_render_bev_figure_and_png(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-20, 20, (500, 4)).astype(np.float32)
    box = np.array([[5.0, 2.0, -1.0, 1.6, 3.9, 1.5, 0.3]])
    fig = render_bev(
        pts,
        box,
        colors="lime",
        labels=["car 1"],
        box_sets=[{"boxes": box + 0.5, "color": "red", "label": "prediction"}],
        search_region=box[0] * [1, 1, 1, 2, 2, 1, 1],
        title="test",
    )
    assert isinstance(fig, Figure)
    out = render_bev(pts, None, extent=None, color_by="intensity", out_path=tmp_path / "a.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    fig = render_bev(None, box, forward_up=True)
    assert isinstance(fig, Figure)


@pytest.mark.parametrize("fmt", ["nuscenes", "waymo-sot"])
def test_synth_writes_other_layouts(tmp_path, fmt):
    from mcstn.cli.main import main

    out = tmp_path / fmt
    code = main(
        [
            "synth",
            "--out",
            str(out),
            "--scenes",
            "1",
            "--frames",
            "12",
            "--seed",
            "3",
            "--azimuth-columns",
            "200",
            "--beams",
            "16",
            "--format",
            fmt,
            "--quiet",
        ]
    )
    assert code == 0
    if fmt == "nuscenes":
        assert (out / "v1.0-trainval" / "sample_annotation.json").is_file()
        assert (out / "splits.json").is_file()
    else:
        assert list((out / "pc" / "raw_pc").glob("*.npz"))
        assert (out / "benchmark" / "validation").is_dir()


def test_cli_replays_the_chosen_sequences(tmp_path, kitti_shared_root):
    from mcstn.cli.synth_cmd import parse_sequences

    assert parse_sequences("19,20") == [19, 20] and parse_sequences("0-2,5") == [0, 1, 2, 5]
    assert parse_sequences(None) is None
    out = tmp_path / "replay"
    labels = str(kitti_shared_root / "label_02")
    args = ["synth", "--out", str(out), "--trajectories", labels, "--frames", "2", "--quiet"]
    assert main([*args, "--sequences", "19,20", "--azimuth-columns", "64"]) == 0
    assert sorted(p.name for p in (out / "velodyne").iterdir()) == ["0019", "0020"]
    real = KittiTracking(kitti_shared_root, split="test", category="all")
    synth = KittiTracking(out, split="test", category="all")
    expected = {
        (t.scene, t.track_id): [f for f in t.frames if f < 2]
        for t in real.tracklets
        if t.frames[0] < 2
    }
    assert {(t.scene, t.track_id): t.frames for t in synth.tracklets} == expected
    assert main([*args, "--sequences", "19,25"]) == 1  # no label file 0025: a clear error
    assert main(["synth", "--out", str(out), "--sequences", "19", "--quiet"]) == 1
