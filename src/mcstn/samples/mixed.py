"""Training samples drawn from two sample sets in a fixed ratio (design §4.5): simulated pairs
and real pairs cut from mined tracklets.

Position ``i`` of an epoch of ``len(mixed)`` samples is real when ``i < n_real``
(``round(fraction * len)``), simulated otherwise; the trainer's shuffled batches mix them. Each
side walks its own permutation of its samples, drawn from (seed, epoch), so every sample is
still a function of (seed, epoch, position) and a resumed run repeats the original.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from torch.utils.data import Dataset

from mcstn.samples.dataset import SampleDataset

_STREAM = 0x5EED  # the permutations' own random stream


class MixedSamples(Dataset):
    """``simulated`` and ``real`` samples, ``fraction`` of every epoch's positions real.

    An epoch has ``len(simulated)`` positions (``len(real)`` without simulated samples); the
    smaller side's samples repeat within an epoch when it is asked for more than it has.
    """

    def __init__(
        self,
        simulated: SampleDataset | None,
        real: SampleDataset,
        fraction: float,
        seed: int = 0,
    ) -> None:
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fraction must be in [0, 1], got {fraction}")
        if simulated is None or len(simulated) == 0:
            simulated, fraction = None, 1.0
        if len(real) == 0:
            fraction = 0.0
        self.simulated, self.real = simulated, real
        self.fraction = float(fraction)
        self.seed = int(seed)
        self.length = len(simulated) if simulated is not None else len(real)
        self.n_real = int(round(self.fraction * self.length))
        self._orders: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return self.length

    def _order(self, epoch: int) -> tuple[np.ndarray, np.ndarray]:
        """(real order, simulated order) of ``epoch``: permutations of each side's samples."""
        cached = self._orders.get(epoch)
        if cached is None:
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, _STREAM, epoch]))
            real = rng.permutation(len(self.real))
            sim = rng.permutation(len(self.simulated)) if self.simulated is not None else None
            cached = self._orders[epoch] = (real, sim)
        return cached

    def source(self, position: int) -> str:
        """``"real"`` or ``"simulated"``: which side position ``position`` of an epoch draws."""
        return "real" if position < self.n_real else "simulated"

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, Any]:
        epoch, i = (0, key) if np.isscalar(key) else key
        epoch, i = int(epoch), int(i)
        real_order, sim_order = self._order(epoch)
        if i < self.n_real:
            item = self.real[(epoch, int(real_order[i % len(real_order)]))]
        else:
            j = i - self.n_real
            item = self.simulated[(epoch, int(sim_order[j % len(sim_order)]))]
        return {**item, "index": i}
