"""retain_freed_memory: freed tensors are reused without page faults (glibc on Linux)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from mcstn.runtime import retain_freed_memory

BATCH = 8  # forward batch of the probe: dense BEV canvases of 4 MB

glibc = pytest.mark.skipif(
    not sys.platform.startswith("linux") or os.confstr("CS_GNU_LIBC_VERSION") is None,
    reason="glibc malloc only",
)

# minor page faults per forward of the default network (batch BATCH), after a warm-up
PROBE = textwrap.dedent(
    """
    import resource, sys, torch
    from mcstn.config.schema import ModelConfig
    from mcstn.model import MCSTN
    from mcstn.model.flops import example_inputs
    from mcstn.runtime import retain_freed_memory

    applied = retain_freed_memory() if sys.argv[1] == "retain" else False
    torch.set_num_threads(1)
    model = MCSTN(ModelConfig()).eval()
    template, search = example_inputs(model.cfg, int(sys.argv[2]))
    with torch.inference_mode():
        for _ in range(10):
            model(template, search)
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(10):
            model(template, search)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    print(applied, (after - before) / 10)
    """
)


def _probe(mode: str, env: dict | None = None, batch: int = BATCH) -> tuple[bool, float]:
    run_env = {**os.environ, **(env or {})}
    command = [sys.executable, "-c", PROBE, mode, str(batch)]
    out = subprocess.run(command, capture_output=True, text=True, env=run_env, check=True)
    out = out.stdout.split()
    return out[0] == "True", float(out[1])


# glibc's initial mmap threshold, fixed: blocks above 128 KiB are mmap-ed and unmapped when
# freed. By default glibc raises the threshold as it sees large blocks freed, so how many of a
# forward's canvases and conv outputs go back to the kernel depends on the heap's history:
# 150-7,100 faults per forward were seen here from run to run. Fixing the threshold makes the
# allocator's worst case reproducible (about 60,000 faults per forward here).
FIXED_THRESHOLD = {"MALLOC_MMAP_THRESHOLD_": "131072"}


@glibc
def test_freed_tensor_memory_is_reused_without_page_faults():
    _, default_faults = _probe("default", FIXED_THRESHOLD)
    assert default_faults > 5000  # every freed canvas faulted in again, 4 KiB at a time
    # the mallopt settings override the environment's: 0.5-180 faults seen here
    applied, faults = _probe("retain", FIXED_THRESHOLD)
    assert applied
    assert faults < default_faults / 20


@glibc
def test_environment_switch_keeps_allocator_defaults():
    env = {**FIXED_THRESHOLD, "MCSTN_RETAIN_FREED_MEMORY": "0"}
    applied, faults = _probe("retain", env)
    assert not applied
    assert faults > 5000


def test_returns_a_bool_and_is_idempotent():
    first = retain_freed_memory()
    assert isinstance(first, bool)
    assert retain_freed_memory() == first
