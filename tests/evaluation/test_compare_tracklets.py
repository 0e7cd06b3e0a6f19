"""scripts/compare_tracklets.py: two eval folders of one world, tracklet by tracklet."""

import numpy as np
import pytest

from mcstn.evaluation.metrics import success_precision
from mcstn.evaluation.results import EvaluationResult, TrackletResult


def write_run(folder, tracklets):
    """An eval folder's result.json of tracklets (name, per-frame IoUs, per-frame scores)."""
    folder.mkdir(parents=True)
    rows = []
    for name, ious, scores in tracklets:
        n = len(ious)
        rows.append(
            TrackletResult(
                tracklet_id=name, category="Car", scene="0", track_id=name,
                frame_indices=np.arange(n), pred_boxes=np.zeros((n, 7)),
                gt_boxes=np.zeros((n, 7)), iou_exact=np.asarray(ious, dtype=np.float64),
                iou_legacy=np.asarray(ious, dtype=np.float64), distances=np.full(n, 0.1),
                search_points=np.array([0] + [50] * (n - 1)), no_points=np.zeros(n, bool),
                missing_scan=np.zeros(n, bool), scores=np.asarray(scores, dtype=np.float64),
            )
        )  # fmt: skip
    EvaluationResult(tracklets=rows).to_json(folder / "result.json")


def test_the_tracklets_that_moved_most_come_first_with_their_low_scores(
    tmp_path, repo_script, capsys
):
    compare = repo_script("compare_tracklets")
    good, bad = [1.0, 0.9, 0.9, 0.9], [1.0, 0.1, 0.0, 0.0]
    write_run(tmp_path / "a", [("0-1", good, [1, 0.9, 0.9, 0.9]), ("0-2", bad, [1, 0.2, 0.3, 0.9])])
    write_run(tmp_path / "b", [("0-1", bad, [1, 0.5, 0.5, 0.9]), ("0-2", good, [1, 0.9, 0.9, 0.9])])
    runs = compare.read_runs(tmp_path / "a", lost_score=0.59)
    assert runs["0-1"].success == pytest.approx(success_precision(np.array(good), [0.1] * 4)[0])
    assert runs["0-2"].low_share == pytest.approx(2 / 3)  # the first (given) frame left out
    assert runs["0-2"].median_score == pytest.approx(0.3)
    assert compare.main([str(tmp_path / "a"), str(tmp_path / "b"), "--most", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].startswith("| 0-1 |") and "| 0.00 / 0.67 |" in lines[2]  # lost most
    assert lines[3].startswith("| 0-2 |") and "| 0.67 / 0.00 |" in lines[3]  # gained most
    assert "2 tracklets" in lines[4] and "change +0.00 Success" in lines[4]


def test_folders_of_different_worlds_are_refused(tmp_path, repo_script):
    compare = repo_script("compare_tracklets")
    write_run(tmp_path / "a", [("0-1", [1.0, 0.5], [1, 0.9])])
    write_run(tmp_path / "b", [("1-1", [1.0, 0.5], [1, 0.9])])
    with pytest.raises(SystemExit, match="share no tracklet"):
        compare.main([str(tmp_path / "a"), str(tmp_path / "b")])
    with pytest.raises(SystemExit, match="result.json is missing"):
        compare.read_runs(tmp_path / "c", 0.59)
