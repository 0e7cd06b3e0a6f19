"""One random stream per object and per stage (design §3.2).

The object's own generator (from its seed: ``Tracker.init(seed=...)``, or the evaluator's
:func:`mcstn.tracking.lockstep.tracklet_seed`) samples the network's points. Every stage that
draws gets a stream of its own, derived from the object's seed and the stage's name, so that
switching a stage on never moves another's draws: a stage that changes no box leaves every box
bit-equal. ``model.legacy_clamp``'s noise comes from the object's ``clamp`` stream, so a batch
of objects draws what each would draw alone.
"""

from __future__ import annotations

import zlib

import numpy as np
import torch


class ObjectStreams:
    """The random streams of one object (numpy generators, a torch generator for the clamp)."""

    def __init__(self, seed) -> None:
        self.network = np.random.default_rng(seed)  # a Generator given is used as it is
        sequence = getattr(self.network.bit_generator, "seed_seq", None)
        if not isinstance(sequence, np.random.SeedSequence):  # a bit generator without one
            sequence = np.random.SeedSequence(int(self.network.integers(2**63)))
        self._sequence = sequence

    def stage(self, name: str) -> np.random.Generator:
        """The stream of the stage ``name``: the same stream on every call (a stage takes it
        once, at start)."""
        seq = self._sequence
        key = (*seq.spawn_key, zlib.crc32(name.encode()))
        child = np.random.SeedSequence(seq.entropy, spawn_key=key, pool_size=seq.pool_size)
        return np.random.Generator(np.random.PCG64(child))

    def torch_generator(self, name: str) -> torch.Generator:
        """A CPU torch generator seeded from the stream ``name``."""
        return torch.Generator().manual_seed(int(self.stage(name).integers(2**63)))
