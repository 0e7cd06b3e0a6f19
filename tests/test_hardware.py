"""CPU capabilities (/proc/cpuinfo, torch's probes) and the precision a run really uses."""

from __future__ import annotations

import logging

import pytest
import torch

from mcstn.errors import ConfigError
from mcstn.hardware import CpuInfo, cpu_info, parse_cpuinfo, resolve_precision

EPYC = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
flags\t\t: fpu sse2 fma avx avx2 bmi2

processor\t: 1
model name\t: AMD EPYC 7B13
flags\t\t: fpu sse2 fma avx avx2 bmi2 avx512_bf16
"""
SAPPHIRE_RAPIDS_FLAGS = "fma avx2 avx512f avx512_vnni avx512_bf16 amx_bf16 amx_tile amx_int8"
GRAVITON3 = (
    "processor\t: 0\nBogoMIPS\t: 2100.00\nFeatures\t: fp asimd sve bf16 i8mm\nCPU part\t: 0xd40\n"
)


def test_parse_cpuinfo_reads_the_first_processor():
    model, flags = parse_cpuinfo(EPYC)
    assert model == "AMD EPYC 7B13"
    assert {"avx2", "fma"} <= flags and "avx512_bf16" not in flags  # processor 1 ignored
    assert parse_cpuinfo(GRAVITON3)[1] >= {"sve", "bf16"}


def _torch_native() -> bool:
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


@pytest.mark.parametrize(
    ("text", "flags", "native"),
    [
        (EPYC, ("fma", "avx2"), False),
        (
            f"model name\t: Intel Xeon Platinum 8481C\nflags\t: {SAPPHIRE_RAPIDS_FLAGS}\n",
            ("fma", "avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile", "amx_bf16"),
            True,
        ),
        (GRAVITON3, ("asimd", "sve", "bf16"), True),
    ],
)
def test_cpu_info_flags_and_native_bf16(tmp_path, text, flags, native):
    path = tmp_path / "cpuinfo"
    path.write_text(text)
    info = cpu_info(path)
    assert info.flags == flags
    # torch's own probes of this machine's CPU count too
    assert info.native_bf16 == (native or _torch_native())
    assert info.torch_capability == torch.backends.cpu.get_cpu_capability()
    assert info.model in info.describe() and set(info.as_dict()) >= {"cpu", "cpu_flags"}


def test_cpu_info_without_cpuinfo_names_the_machine(tmp_path):
    info = cpu_info(tmp_path / "missing")
    assert info.model and info.flags == ()


# a model name of its own: each message is said once per process, whichever test said it
AVX2_ONLY = CpuInfo("AMD EPYC 7B13 (test_hardware)", ("fma", "avx2"), "AVX2", False)
AMX = CpuInfo("Intel Xeon", ("avx512_bf16", "amx_bf16"), "AVX512", True)


def test_resolve_precision_falls_back_once_with_one_line(caplog):
    with caplog.at_level(logging.WARNING, logger="mcstn.hardware"):
        assert resolve_precision("bf16", "cpu", AVX2_ONLY) == "fp32"
        assert resolve_precision("bf16", "cpu", AVX2_ONLY) == "fp32"
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "\n" not in lines[0]
    assert "AMD EPYC" in lines[0] and "running float32" in lines[0]
    assert resolve_precision("bf16", torch.device("cpu"), AMX) == "bf16"
    assert resolve_precision("bf16-force", "cpu", AVX2_ONLY) == "bf16"
    assert resolve_precision("fp32", "cpu", AMX) == "fp32"
    with pytest.raises(ConfigError, match="fp16"):
        resolve_precision("fp16", "cpu", AMX)
