import dataclasses
import json

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.evaluation.results import MEAN, EvaluationResult, TrackletResult
from mcstn.evaluation.seeds import (
    SeedStatistics,
    mean_std,
    seed_list,
    seeded_config,
    write_seed_statistics,
)

BOX = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.5, 0.0])


def _result(car_shift: float, ped_shift: float) -> EvaluationResult:
    """Car: 3 frames, Pedestrian: 2; every frame after the first moved by ``shift`` m in x."""

    def tracklet(name, category, shift, n):
        gt = np.tile(BOX, (n, 1))
        pred = gt.copy()
        pred[1:, 0] += shift
        return TrackletResult.from_boxes(name, category, pred, gt)

    return EvaluationResult(
        [tracklet("c", "Car", car_shift, 3), tracklet("p", "Pedestrian", ped_shift, 2)]
    )


def test_mean_std_and_seed_list():
    assert mean_std([1.0, 2.0, 6.0]) == pytest.approx((3.0, np.sqrt(7.0)))
    assert mean_std([4.0]) == (4.0, 0.0)
    assert seed_list(5, 3) == [5, 6, 7]
    with pytest.raises(ValueError):
        seed_list(0, 0)
    cfg = ExperimentConfig()
    assert seeded_config(cfg, 4).tracker.seed == 4 and cfg.tracker.seed == 0


def test_statistics_pool_each_seed_then_average():
    # Precision of a frame with centre error e (m): the fraction of the 21 thresholds d >= e
    results = [_result(0.0, 3.0), _result(3.0, 0.0)]
    stats = SeedStatistics.from_results(results, [0, 1])
    # seed 0: Car all exact (100), Pedestrian first frame only; seed 1: the other way round
    car = [r.precision("Car") for r in results]
    assert car[0] == pytest.approx(100.0) and car[1] < 50
    assert stats.precision("Car") == pytest.approx((np.mean(car), np.std(car, ddof=1)))
    # the Mean row pools both classes per seed (5 frames), then averages over seeds
    pooled = [r.precision(MEAN) for r in results]
    assert stats.precision(MEAN) == pytest.approx(mean_std(pooled))
    assert stats.rows[MEAN]["frames"] == 5 and list(stats.rows) == ["Car", "Pedestrian", MEAN]
    text = stats.table(title="t")
    assert "2 sampling seeds (0–1)" in text
    s, sd = stats.success("Pedestrian")
    assert f"{s:.1f} ± {sd:.1f}" in text


def test_statistics_round_trip(tmp_path):
    stats = SeedStatistics.from_results([_result(0.1, 0.2), _result(0.3, 0.0)], [3, 4])
    path = write_seed_statistics(stats, tmp_path)

    back = SeedStatistics.from_dict(json.loads(path.read_text()))
    assert dataclasses.asdict(back) == dataclasses.asdict(stats)
    assert (tmp_path / "seeds.txt").read_text().startswith("Category")
    with pytest.raises(ValueError):
        SeedStatistics.from_results([_result(0, 0)], [0, 1])


def test_one_seed_shows_the_values_alone():
    stats = SeedStatistics.from_results([_result(0.0, 3.0)], [7])
    s, p = stats.success("Car")[0], stats.precision("Car")[0]
    assert stats.cell("Car") == f"{s:.1f} / {p:.1f}" and "±" not in stats.table()
    assert "1 sampling seed (7)" in stats.table()
