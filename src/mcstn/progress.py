"""A dependency-free progress line for long loops (stderr, rate-limited, with rate and ETA)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``Progress(total, "eval", unit="frames")``; ``update(n, **metrics)``, then ``close()``."""

    def __init__(
        self,
        total: int | None,
        description: str,
        unit: str = "it",
        enabled: bool = True,
        interval: float = 1.0,  # seconds between printed lines
        stream=None,
    ) -> None:
        self.total = total
        self.description = description
        self.unit = unit
        self.enabled = enabled
        self.interval = interval
        self.stream = stream or sys.stderr
        self.count = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self.metrics: dict[str, float] = {}

    @property
    def rate(self) -> float:
        """Items per second so far."""
        elapsed = time.perf_counter() - self.start
        return self.count / elapsed if elapsed > 0 else 0.0

    def update(self, n: int = 1, **metrics: float) -> None:
        self.count += n
        self.metrics.update(metrics)
        now = time.perf_counter()
        if self.enabled and now - self._last >= self.interval:
            self._last = now
            self._print(end="\r" if self.stream.isatty() else "\n")

    def line(self) -> str:
        parts = [f"{self.description}: {self.count}"]
        if self.total:
            parts[0] += f"/{self.total} ({100 * self.count / self.total:.0f}%)"
        parts.append(f"{self.rate:.1f} {self.unit}/s")
        if self.total and self.rate > 0:
            eta = max(self.total - self.count, 0) / self.rate
            parts.append(f"ETA {int(eta // 60)}:{int(eta % 60):02d}")
        parts += [f"{k} {v:.4g}" for k, v in self.metrics.items()]
        return " | ".join(parts)

    def _print(self, end: str) -> None:
        print(self.line(), end=end, file=self.stream, flush=True)

    def close(self) -> None:
        if self.enabled:
            self._print(end="\n")


class StageBars:
    """One :class:`Progress` bar per named stage of a longer job, the previous one closed when
    the next stage reports: ``bars(stage, done, total)``, then ``close()``."""

    def __init__(self, prefix: str, enabled: bool = True, unit: str = "it") -> None:
        self.prefix, self.enabled, self.unit = prefix, enabled, unit
        self.bars: dict[str, Progress] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        bar = self.bars.get(stage)
        if bar is None:
            self.close()
            bar = self.bars[stage] = Progress(
                total, f"{self.prefix}: {stage}", self.unit, enabled=self.enabled
            )
        bar.update(max(done - bar.count, 0))

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.bars.clear()
