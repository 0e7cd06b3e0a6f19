"""Optional ``torch.compile`` path for inference (``tracker.compile: true``), eager fallback.

The wrapped network compiles lazily with TorchInductor (dynamic shapes, since pillar and
point counts change every frame; weights frozen into the graph, so BatchNorm folding and
conv/element-wise fusion happen at compile time). The first call pays a one-off compile
(about 40 s on 2 CPU cores); a new batch size may trigger another. If compilation or the
compiled graph fails (no C++ compiler, an unsupported backend), the network warns once and runs
eagerly from then on, so tracking never stops because of it.
"""

from __future__ import annotations

import warnings

import torch
from torch import Tensor, nn


class CompiledNetwork(nn.Module):
    """An MCSTN whose ``forward`` and ``forward_peak`` run through ``torch.compile``.

    Meant for inference with fixed weights: the compiled graphs freeze the weights they saw
    at their first call. ``network`` is the eager model (its state dict, under ``network.``).
    """

    def __init__(self, network: nn.Module, mode: str | None = None, backend: str = "inductor"):
        super().__init__()
        self.network = network
        self.cfg = getattr(network, "cfg", None)
        self.mode = mode
        self.backend = backend
        self._compiled: dict[str, object] = {}
        self.failed: str | None = None  # why the compiled path was given up, if it was
        self.train(network.training)

    def _run(self, name: str, *args: Tensor):
        eager = getattr(self.network, name)
        if self.failed is None and not self.network.training:
            try:
                if name not in self._compiled:
                    self._compiled[name] = torch.compile(
                        eager, dynamic=True, mode=self.mode, backend=self.backend
                    )
                import torch._inductor.config as inductor_config

                with inductor_config.patch(freezing=True):
                    return self._compiled[name](*args)
            except Exception as error:  # noqa: BLE001 - any compiler failure means: run eagerly
                self.failed = f"{type(error).__name__}: {error}".splitlines()[0][:300]
                warnings.warn(
                    f"torch.compile failed, running the network eagerly ({self.failed})",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return eager(*args)

    def forward(self, *args: Tensor):
        return self._run("forward", *args)

    def forward_peak(self, *args: Tensor):
        return self._run("forward_peak", *args)


def compile_network(
    network: nn.Module, mode: str | None = None, backend: str = "inductor"
) -> nn.Module:
    """``network`` wrapped for compiled inference (a no-op for an already wrapped one)."""
    if isinstance(network, CompiledNetwork) or not isinstance(network, nn.Module):
        return network  # already wrapped, or not a torch module (e.g. an ONNX session)
    return CompiledNetwork(network, mode, backend)


__all__ = ["CompiledNetwork", "compile_network"]
