"""Rerun recordings of tiny synthetic runs, written by the CLI and read back with the SDK's
reader (and ``rerun rrd verify``): entities, frames, boxes, bounded scans."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.geometry import box_corners, rotation_z
from mcstn.viz.rerun import box_fields, subsample

REPO = Path(__file__).resolve().parents[2]


def test_box_fields_give_the_box_corners():
    boxes = np.array([[1.0, -2.0, 0.5, 1.8, 4.2, 1.5, 0.7], [-3.0, 4.0, -1.0, 0.6, 0.8, 1.7, -2.5]])
    centres, halves, yaws = box_fields(boxes)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for box, centre, half, yaw in zip(boxes, centres, halves, yaws):
        corners = centre + (signs * half) @ rotation_z(yaw).T
        expected = box_corners(box[None])[0]
        # the same eight points, whatever their order
        distances = np.linalg.norm(corners[:, None] - expected[None], axis=2)
        assert np.allclose(distances.min(axis=1), 0, atol=1e-9)


def test_subsample_is_bounded_ordered_and_repeatable(rng):
    points = rng.normal(size=(1000, 4))
    kept = subsample(points, 100, seed=3)
    assert kept.shape == (100, 4)
    index = [int(np.flatnonzero((points == row).all(1))[0]) for row in kept]
    assert index == sorted(index)
    np.testing.assert_array_equal(kept, subsample(points, 100, seed=3))
    assert subsample(points, 5000) is points


def read_recording(path: Path) -> dict[str, dict]:
    """``{entity: {"frames": sorted frame values, column: [values per row]}}`` of a .rrd."""
    from rerun.chunk import RrdReader

    entities: dict[str, dict] = defaultdict(lambda: defaultdict(list))
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        columns = entities[chunk.entity_path]
        if "Clear:is_recursive" in batch.schema.names:  # a clear: when, not data
            columns["cleared"] += batch.column("frame").to_pylist()
            continue
        for name in batch.schema.names:
            if name not in ("rerun.controls.RowId", "log_time"):
                columns[name] += batch.column(name).to_pylist()
    return {
        entity: {**columns, "frames": sorted(columns.get("frame", []))}
        for entity, columns in entities.items()
    }


def verify_with_cli(path: Path, home: Path) -> None:
    """``rerun rrd verify`` with the CLI's analytics disabled (in a throw-away config dir)."""
    env = {**os.environ, "XDG_CONFIG_HOME": str(home / "config")}
    env["XDG_DATA_HOME"] = str(home / "data")
    cli = [sys.executable, "-m", "rerun_cli"]
    subprocess.run([*cli, "analytics", "disable"], env=env, check=True, capture_output=True)
    done = subprocess.run([*cli, "rrd", "verify", str(path)], env=env, capture_output=True)
    assert done.returncode == 0, done.stderr.decode()


def test_track_writes_a_recording_of_every_frame(tmp_path, scan_folder, tiny_checkpoint):
    pytest.importorskip("rerun")
    folder, box = scan_folder
    out = tmp_path / "run.rrd"
    argv = ["track", "--scans", str(folder), "--box", ",".join(map(str, box))]
    argv += ["--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "boxes.json")]
    assert main([*argv, "--rerun", str(out)]) == 0
    rec = read_recording(out)
    scans = rec["/world/scans/scans"]
    assert scans["frames"] == [0, 1, 2, 3]
    # scans of 30,300 points are subsampled to the bound
    assert [len(p) for p in scans["Points3D:positions"]] == [20_000] * 4
    track = "/world/tracklets/track"
    assert rec[f"{track}/MCSTN"]["frames"] == [0, 1, 2, 3]
    assert rec[f"{track}/search"]["frames"] == [1, 2, 3]  # a search region from frame 1 on
    assert rec[f"{track}/template"]["frames"] == [0, 1, 2, 3]
    assert rec["/metrics/track/MCSTN/score"]["frames"] == [0, 1, 2, 3]
    assert "cleared" not in rec[f"{track}/MCSTN"]  # the last frame stays in view
    centres = rec[f"{track}/MCSTN"]["Boxes3D:centers"]
    np.testing.assert_allclose(centres[0][0], box[:3], atol=1e-5)  # frame 0: the given box
    assert f"{track}/ground_truth" not in rec
    verify_with_cli(out, tmp_path)


def test_track_without_rerun_sdk_says_how_to_install(
    tmp_path, scan_folder, tiny_checkpoint, monkeypatch, capsys
):
    """The core install has no rerun-sdk: --rerun then fails at once with the extra's name."""
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    folder, box = scan_folder
    argv = ["track", "--scans", str(folder), "--box", ",".join(map(str, box))]
    argv += ["--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "b.json")]
    assert main([*argv, "--rerun", str(tmp_path / "r.rrd")]) == 1
    assert "pip install -e '.[viz]'" in capsys.readouterr().err
    assert not (tmp_path / "b.json").exists()  # refused before tracking


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory, tiny_checkpoint):
    """``mcstn eval --rerun`` of a tiny synthetic KITTI world (2 Car tracklets)."""
    pytest.importorskip("rerun")
    base = tmp_path_factory.mktemp("eval")
    argv = ["synth", "--out", str(base / "world"), "--scenes", "1", "--frames", "5"]
    assert main([*argv, "--beams", "16", "--azimuth-columns", "256", "--quiet"]) == 0
    argv = ["eval", "--config", str(REPO / "configs" / "synthetic_car.yaml")]
    argv += ["--set", f"data.root={base / 'world'}", "--checkpoint", str(tiny_checkpoint)]
    argv += ["--split", "all", "--category", "all", "--max-tracklets", "2", "--quiet"]
    assert main([*argv, "--out", str(base / "eval"), "--rerun", str(base / "eval.rrd")]) == 0
    from mcstn.evaluation.results import EvaluationResult

    return base, EvaluationResult.from_json(base / "eval" / "result.json")


def test_eval_recording_has_every_tracklet_and_frame(evaluation):
    base, result = evaluation
    rec = read_recording(base / "eval.rrd")
    assert len(result.tracklets) >= 2
    for tracklet in result.tracklets:
        frames = sorted(int(f) for f in tracklet.frame_indices)
        path = f"/world/tracklets/{tracklet.tracklet_id}"
        assert rec[f"{path}/MCSTN"]["frames"] == frames
        assert rec[f"{path}/ground_truth"]["frames"] == frames
        centres = np.array([row[0] for row in rec[f"{path}/ground_truth"]["Boxes3D:centers"]])
        np.testing.assert_allclose(centres, tracklet.gt_boxes[:, :3], atol=1e-4)
        for metric in ("iou", "centre_error"):
            values = rec[f"/metrics/{tracklet.tracklet_id}/MCSTN/{metric}"]["Scalars:scalars"]
            expected = tracklet.iou_exact if metric == "iou" else tracklet.distances
            np.testing.assert_allclose([v[0] for v in values], expected, atol=1e-9)
        assert set(frames) <= set(rec[f"/world/scans/{tracklet.scene}"]["frames"])
        # a tracklet that ends before its scene is hidden from the next frame on
        ends = [max(t.frame_indices) for t in result.tracklets if t.scene == tracklet.scene]
        cleared = rec[f"{path}/MCSTN"].get("cleared", [])
        assert cleared == ([frames[-1] + 1] if frames[-1] < max(ends) else [])
    verify_with_cli(base / "eval.rrd", base)


def test_viz_rerun_colours_each_method_and_selects_tracklets(evaluation):
    base, result = evaluation
    chosen = result.tracklets[0].tracklet_id
    out = base / "two.rrd"
    argv = ["viz", "rerun", str(base / "eval"), f"copy={base / 'eval'}", "--out", str(out)]
    assert main([*argv, "--tracklet", chosen, "--max-scan-points", "500"]) == 0
    rec = read_recording(out)
    path = f"/world/tracklets/{chosen}"
    colours = {
        rec[f"{path}/{m}"]["Boxes3D:colors"][0][0] for m in ("MCSTN", "copy", "ground_truth")
    }
    assert len(colours) == 3
    assert not any(e.startswith("/world/tracklets/") and chosen not in e for e in rec)
    assert (
        max(
            len(p)
            for scan in rec
            if scan.startswith("/world/scans/")
            for p in rec[scan]["Points3D:positions"]
        )
        <= 500
    )
    assert main([*argv[:-2], "--out", str(base / "x.rrd"), "--tracklet", "no-such"]) == 1
