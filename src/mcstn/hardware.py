"""What the CPU can do for the network's arithmetic, and the precision a run really uses.

bfloat16 is only fast where the CPU computes it natively: Intel AMX (``amx_bf16``) or
AVX512-BF16 (``avx512_bf16``) on x86, the BF16 extension (``bf16``) on Arm. Elsewhere PyTorch
emulates it, and ``tracker.precision=bf16`` ran about 8x slower than float32 end to end on a
2-core AVX2-only AMD EPYC (``make bench``). :func:`resolve_precision` therefore runs float32
there, saying so once; ``tracker.precision=bf16-force`` runs bf16 whatever the CPU.
"""

from __future__ import annotations

import functools
import logging
import platform
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)

CPUINFO = Path("/proc/cpuinfo")
NATIVE_BF16_FLAGS = ("amx_bf16", "avx512_bf16", "bf16")  # x86 AMX, x86 AVX-512, Arm
# the flags that matter to the network's speed, reported by ``make bench``
RELEVANT_FLAGS = (
    "fma",
    "avx2",
    "avx512f",
    "avx512_vnni",
    "avx512_bf16",
    "amx_tile",
    "amx_bf16",
    "asimd",
    "sve",
    "bf16",
)
PRECISIONS = ("fp32", "bf16", "bf16-force")


@dataclass(frozen=True)
class CpuInfo:
    """The CPU's model name, the :data:`RELEVANT_FLAGS` it has, torch's dispatch level
    (``torch.backends.cpu.get_cpu_capability()``: DEFAULT, AVX2, AVX512, ...) and whether it
    computes bfloat16 natively."""

    model: str
    flags: tuple[str, ...]
    torch_capability: str
    native_bf16: bool

    def describe(self) -> str:
        """One line: model, flags, torch level, native bf16 or not."""
        flags = " ".join(self.flags) or "none of " + "/".join(RELEVANT_FLAGS)
        bf16 = "native bf16" if self.native_bf16 else "no native bf16"
        return f"{self.model} [{flags}; torch {self.torch_capability}; {bf16}]"

    def as_dict(self) -> dict:
        return {
            "cpu": self.model,
            "cpu_flags": list(self.flags),
            "torch_cpu_capability": self.torch_capability,
            "native_bf16": self.native_bf16,
        }


def parse_cpuinfo(text: str) -> tuple[str, set[str]]:
    """Model name and flag set of the first processor in ``/proc/cpuinfo`` text (x86
    ``model name`` / ``flags``; Arm ``Features``, model from ``CPU part`` when unnamed)."""
    model, flags = "", set()
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if not sep:
            if model and flags:
                break  # the first processor's block is over
            continue
        key = key.strip().lower()
        if key in ("model name", "hardware", "cpu model") and not model:
            model = value.strip()
        elif key in ("flags", "features") and not flags:
            flags = set(value.split())
    return model, flags


def _torch_native_bf16() -> tuple[str, bool]:
    try:
        import torch

        capability = str(torch.backends.cpu.get_cpu_capability())
        # private but long-standing helpers (torch >= 2.1); absent elsewhere
        probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
        native = any(getattr(torch.cpu, name, lambda: False)() for name in probes)
    except (ImportError, AttributeError, RuntimeError):
        return "unknown", False
    return capability, bool(native)


@functools.lru_cache(maxsize=4)
def cpu_info(cpuinfo: str | Path = CPUINFO) -> CpuInfo:
    """This machine's :class:`CpuInfo` (``/proc/cpuinfo`` on Linux, torch's probes and
    ``platform`` elsewhere; cached)."""
    try:
        model, flags = parse_cpuinfo(Path(cpuinfo).read_text(errors="replace"))
    except OSError:
        model, flags = "", set()
    capability, torch_native = _torch_native_bf16()
    native = torch_native or any(flag in flags for flag in NATIVE_BF16_FLAGS)
    model = model or platform.processor() or platform.machine() or "unknown CPU"
    present = tuple(flag for flag in RELEVANT_FLAGS if flag in flags)
    return CpuInfo(model, present, capability, native)


_said: set[str] = set()


def resolve_precision(
    precision: str, device="cpu", cpu: CpuInfo | None = None, setting: str = "tracker.precision"
) -> str:
    """The precision a run uses, ``"fp32"`` or ``"bf16"``, for the requested one.

    ``bf16`` on a CPU without native bfloat16 (or a GPU without bf16) becomes ``fp32`` with
    one logged line; ``bf16-force`` stays ``bf16`` (one line too, when emulated). ``setting``:
    the config key the messages name (``train.precision`` for training)."""
    if precision not in PRECISIONS:
        from mcstn.errors import ConfigError

        raise ConfigError(f"{setting} {precision!r}: use one of {', '.join(PRECISIONS)}")
    if precision == "fp32":
        return "fp32"
    device_type = getattr(device, "type", str(device).split(":")[0])
    if device_type == "cuda":
        import torch

        native, where = torch.cuda.is_bf16_supported(), "this GPU"
    else:
        cpu = cpu or cpu_info()
        native, where = cpu.native_bf16, f"this CPU ({cpu.describe()})"
    if native:
        return "bf16"
    if precision == "bf16-force":
        _say_once(f"{setting}=bf16-force: {where} emulates bfloat16; expect it slow")
        return "bf16"
    _say_once(
        f"{setting}=bf16: {where} has no native bfloat16 (AMX-BF16 / AVX512-BF16), "
        "where bf16 runs several times slower; running float32 (bf16-force runs bf16 anyway)"
    )
    return "fp32"


def _say_once(message: str) -> None:
    if message not in _said:
        _said.add(message)
        log.warning(message)


__all__ = ["PRECISIONS", "CpuInfo", "cpu_info", "parse_cpuinfo", "resolve_precision"]
