"""The machine a benchmark ran on (CPU model and flags, torch, threads: every report's header)
and the process set-up every benchmark script does first.
"""

from __future__ import annotations

import argparse
import os
import platform

import torch

from mcstn.hardware import cpu_info
from mcstn.runtime import retain_freed_memory


def machine_info(device: torch.device) -> dict:
    """The machine every figure was measured on: CPU model, its speed-relevant flags (AVX2,
    AVX-512, AMX, ...), torch's CPU dispatch level, native bf16 or not (mcstn.hardware)."""
    info = {
        **cpu_info().as_dict(),
        "logical_cores": os.cpu_count(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "retain_freed_memory": retain_freed_memory(),  # mcstn.runtime, as the CLI sets it
    }
    if device.type == "cuda":
        info["gpu"] = torch.cuda.get_device_name(device)
    return info


def prepare_process(parser: argparse.ArgumentParser, args: argparse.Namespace) -> torch.device:
    """What each benchmark script does first: the runtime the ``mcstn`` command sets up (freed
    memory retained, ``mcstn.runtime``), ``--threads`` torch threads if given, and the
    ``--device`` (an argument error where CUDA is asked for and missing)."""
    retain_freed_memory()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    return device
