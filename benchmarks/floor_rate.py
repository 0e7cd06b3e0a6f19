"""The floor rate (FLOP/s): the best float32 rate measured on this machine, over matrix
multiplies of several sizes and the model's own BEV convolution, and a quick probe of it.
"""

from __future__ import annotations

import torch
from timing import timed


def matmul_rate(
    device: torch.device, sizes=(256, 512, 1024, 2048), runs: int = 10, repeats: int = 3
) -> dict:
    """Best measured float32 matrix-multiply rate (FLOP/s) over several sizes: for each size the
    fastest of ``repeats`` blocks of ``runs`` calls (min per call), then the best size."""
    per_size = {}
    for size in sizes:
        a = torch.randn(size, size, device=device)
        b = torch.randn(size, size, device=device)
        out = torch.empty(size, size, device=device)
        best = min(
            min(timed(lambda a=a, b=b, out=out: torch.mm(a, b, out=out), runs, 2, device))
            for _ in range(repeats)
        )
        per_size[size] = 2 * size**3 / best
    size = max(per_size, key=per_size.get)
    return {"rate": per_size[size], "size": size, "per_size": per_size}


def conv_rate(device: torch.device, cfg, batches=(1, 32), runs: int = 10, repeats: int = 3):
    """Best measured rate (FLOP/s) of the model's dominant layer: Conv3x3 C→C on the G×G BEV
    canvas (128→128, 32×32 by default), channels-last and NCHW, for each batch size."""
    c, g = cfg.feature_dim, cfg.grid_size
    conv = torch.nn.Conv2d(c, c, 3, padding=1, bias=False).to(device).eval()
    result = {}
    with torch.inference_mode():
        for batch in batches:
            x = torch.randn(batch, c, g, g, device=device)
            flops = 2 * batch * c * c * 9 * g * g
            for layout, inp in (
                ("channels_last", x.contiguous(memory_format=torch.channels_last)),
                ("nchw", x),
            ):
                best = min(
                    min(timed(lambda inp=inp: conv(inp), runs, 2, device)) for _ in range(repeats)
                )
                result[f"b{batch}_{layout}"] = flops / best
    key = max(result, key=result.get)
    return {"rate": max(result.values()), "best": key, "per_case": result}


def measure_rates(cfg, device, results, quick: bool) -> float:
    """Fill the rate fields and return the floor rate (FLOP/s): the best achievable rate seen,
    over matmuls of several sizes and the model's own BEV convolution."""
    mm = matmul_rate(device, sizes=(256, 512, 1024) if quick else (256, 512, 1024, 2048))
    conv = conv_rate(device, cfg.model, batches=(1,) if quick else (1, 32))
    results["matmul_gflops"] = mm["rate"] / 1e9
    results["matmul_best_size"] = mm["size"]
    results["matmul_gflops_per_size"] = {str(k): v / 1e9 for k, v in mm["per_size"].items()}
    results["conv_gflops"] = conv["rate"] / 1e9
    results["conv_best_case"] = conv["best"]
    results["conv_gflops_per_case"] = {k: v / 1e9 for k, v in conv["per_case"].items()}
    rate = max(mm["rate"], conv["rate"])
    results["floor_rate_gflops"] = rate / 1e9
    results["floor_rate_source"] = "matmul" if mm["rate"] >= conv["rate"] else "conv3x3"
    return rate


def rate_probe(cfg, device, results, calls: int = 5):
    """A quick re-measurement of the floor rate (FLOP/s): the case that set it (matmul at its
    best size, or the BEV conv at its best batch and layout), fastest of ``calls`` calls."""
    if results["floor_rate_source"] == "matmul":
        size = results["matmul_best_size"]
        a, b = torch.randn(size, size, device=device), torch.randn(size, size, device=device)
        out = torch.empty(size, size, device=device)
        flops = 2 * size**3

        def call():
            torch.mm(a, b, out=out)

    else:
        c, g = cfg.model.feature_dim, cfg.model.grid_size
        batch, layout = results["conv_best_case"][1:].split("_", 1)
        conv = torch.nn.Conv2d(c, c, 3, padding=1, bias=False).to(device).eval()
        x = torch.randn(int(batch), c, g, g, device=device)
        if layout == "channels_last":
            x = x.contiguous(memory_format=torch.channels_last)
        flops = 2 * int(batch) * c * c * 9 * g * g

        def call():
            with torch.inference_mode():
                conv(x)

    return lambda: flops / min(timed(call, calls, 1, device))
