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


@glibc
def test_freed_tensor_memory_is_reused_without_page_faults():
    applied, faults = _probe("retain")
    assert applied
    # by default the canvases and conv outputs freed after a forward go back to the kernel
    # and are faulted in again, 4 KiB at a time, by the next one: 1,300-7,100 faults per
    # forward seen here, 0.6-180 retained (the heap's layout differs from run to run)
    _, default_faults = _probe("default")
    assert default_faults > 500
    assert faults < default_faults / 4


@glibc
def test_environment_switch_keeps_allocator_defaults():
    applied, faults = _probe("retain", {"MCSTN_RETAIN_FREED_MEMORY": "0"})
    assert not applied
    assert faults > 500


def test_returns_a_bool_and_is_idempotent():
    first = retain_freed_memory()
    assert isinstance(first, bool)
    assert retain_freed_memory() == first
