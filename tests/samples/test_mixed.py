"""Simulated and real samples in a fixed ratio (samples/mixed.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.samples.mixed import MixedSamples


class Numbered:
    """A stand-in sample set: sample (epoch, j) of set ``name`` says who it is."""

    def __init__(self, name: str, n: int) -> None:
        self.name, self.n = name, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key):
        epoch, j = key
        return {"source": self.name, "sample": int(j), "epoch": epoch, "index": j}


def test_fraction_of_every_epoch_is_real_and_each_side_is_a_permutation():
    mixed = MixedSamples(Numbered("sim", 100), Numbered("real", 30), 0.25, seed=3)
    assert len(mixed) == 100 and mixed.n_real == 25
    for epoch in (0, 1):
        items = [mixed[(epoch, i)] for i in range(len(mixed))]
        real = [it["sample"] for it in items if it["source"] == "real"]
        sim = [it["sample"] for it in items if it["source"] == "sim"]
        assert len(real) == 25 and len(set(real)) == 25  # no repeat while the real set lasts
        assert len(sim) == 75 and len(set(sim)) == 75
        assert all(it["epoch"] == epoch for it in items)
        assert [it["index"] for it in items] == list(range(100))  # positions, for the trainer
        assert [mixed.source(i) for i in range(100)] == [
            it["source"].replace("sim", "simulated") for it in items
        ]
    assert [mixed[(0, i)] for i in range(30)] != [mixed[(1, i)] for i in range(30)]
    again = MixedSamples(Numbered("sim", 100), Numbered("real", 30), 0.25, seed=3)
    assert [again[(1, i)] for i in range(100)] == [mixed[(1, i)] for i in range(100)]


def test_real_samples_repeat_when_asked_for_more_than_there_are():
    mixed = MixedSamples(Numbered("sim", 100), Numbered("real", 10), 0.5)
    real = [mixed[(0, i)]["sample"] for i in range(mixed.n_real)]
    assert len(real) == 50 and set(real) == set(range(10))
    assert np.bincount(real).tolist() == [5] * 10


def test_edge_fractions_and_missing_sides():
    only_sim = MixedSamples(Numbered("sim", 20), Numbered("real", 5), 0.0)
    assert {only_sim[i]["source"] for i in range(20)} == {"sim"}
    only_real = MixedSamples(None, Numbered("real", 7), 0.3)
    assert len(only_real) == 7 and only_real.fraction == 1.0
    assert {only_real[i]["source"] for i in range(7)} == {"real"}
    no_real = MixedSamples(Numbered("sim", 20), Numbered("real", 0), 0.5)
    assert no_real.n_real == 0
    with pytest.raises(ValueError, match="fraction"):
        MixedSamples(Numbered("sim", 20), Numbered("real", 5), 1.5)
