"""The benchmark results as a table of text rows (the figures of ``latest.json`` and the
machine they were measured on, as ``make bench`` prints them).
"""

from __future__ import annotations

from pipeline_speed import pipeline_rows


def _spread(r: dict, key: str) -> str:
    """ "median of N runs: lo–hi; " for a key measured over several runs, else ""."""
    runs = r.get(key + "_runs", [])
    if len(runs) < 2:
        return ""
    return f"median of {len(runs)} runs: {min(runs):.1f}-{max(runs):.1f}; "


def _cpu_flags(m: dict) -> str:
    """ "avx2 fma | torch AVX2 | no native bf16" (older results lack the keys)."""
    if "cpu_flags" not in m:
        return "not recorded"
    bf16 = "native bf16" if m["native_bf16"] else "no native bf16 (no AMX-BF16 / AVX512-BF16)"
    return f"{' '.join(m['cpu_flags']) or '-'} | torch {m['torch_cpu_capability']} | {bf16}"


BF16_SKIPPED = "skipped, no native bf16; --bf16 measures them emulated"


def _bf16(r: dict) -> str:
    """bf16 end to end and batched, or why not measured."""
    if "end_to_end_bf16_fps" not in r:
        return f"bf16 rows: {BF16_SKIPPED}" if not r.get("bf16_native") else "not measured"
    return (
        f"{r['end_to_end_bf16_fps']:.1f} FPS end to end, "
        f"{r['batched_eval_bf16_fps']:.1f} frames/s batched "
        f"({_spread(r, 'batched_eval_bf16_fps')}"
        + (
            "native bf16: tracker.precision=bf16)"
            if r.get("bf16_native")
            else "emulated, no native bf16: tracker.precision=bf16 runs float32 here)"
        )
    )


def _training_bf16(r: dict) -> str:
    """fp32 against bf16 training steps (older results lack the keys)."""
    if "train_bf16_step_s" not in r:
        return BF16_SKIPPED if "bf16_native" in r and not r["bf16_native"] else "not measured"
    where = (
        "native bf16: train.precision=bf16 trains bf16 here"
        if r["train_bf16_native"]
        else "emulated, no native bf16: train.precision=bf16 trains float32 here"
    )
    runs = len(r.get("train_fp32_step_s_runs", []))
    return (
        f"{r['train_fp32_step_s']:.2f} s fp32 vs {r['train_bf16_step_s']:.2f} s bf16 per step "
        f"-> {r['train_bf16_speedup']:.2f}x (batch {r['train_step_batch_size']}, medians of "
        f"{runs} interleaved rounds, speed-up paired per round; {where})"
    )


def format_table(r: dict) -> str:
    m = r["machine"]
    rows = [
        ("machine", f"{m['cpu']} | {m['threads']} threads | torch {m['torch']} | {m['device']}"),
        ("CPU flags", _cpu_flags(m)),
        (
            "matmul rate",
            f"{r['matmul_gflops']:.1f} GFLOP/s (float32, best of sizes: {r['matmul_best_size']})",
        ),
        (
            "conv rate",
            f"{r['conv_gflops']:.1f} GFLOP/s (Conv3x3 128->128 @32x32, {r['conv_best_case']})",
        ),
        ("floor rate", f"{r['floor_rate_gflops']:.1f} GFLOP/s ({r['floor_rate_source']})"),
        ("forward FLOPs", f"{r['forward_flops'] / 1e9:.2f} GFLOP (B=1, eval)"),
        (
            "model latency",
            f"{r['model_latency_ms']:.1f} ms median, {r['model_latency_p90_ms']:.1f} ms p90",
        ),
        (
            "FLOP floor",
            f"{r['flop_floor_ms']:.1f} ms -> model at {r['model_vs_floor']:.2f}x the floor",
        ),
        (
            "tracking step",
            f"{r['tracking_forward_ms']:.1f} ms network ({r['tracking_forward_flops'] / 1e9:.2f}"
            f" GFLOP, real search region, peak-only head) -> {r['tracking_vs_floor']:.2f}x "
            f"its floor",
        ),
        (
            "end to end",
            f"{r['end_to_end_fps']:.1f} FPS ({r['scan_points']} points per scan; "
            f"{r['end_to_end_overhead_ms']:.1f} ms per frame outside the network)",
        ),
        (
            "onnxruntime",
            f"{r['onnx_latency_ms']:.1f} ms network, {r['onnx_fps']:.1f} FPS end to end "
            f"(max abs diff {r['onnx_max_abs_diff']:.1e})"
            if "onnx_fps" in r
            else r.get("onnx", "skipped"),
        ),
        (
            "batched eval",
            f"{r['batched_eval_fps']:.1f} frames/s ({r['batched_eval_tracklets']} tracklets, "
            f"batch {r['batched_eval_batch_size']}; {_spread(r, 'batched_eval_fps')}floor "
            f"{r['batched_floor_fps']:.0f})",
        ),
        ("bf16 (opt-in)", _bf16(r)),
        (
            "compiled (opt-in)",
            f"{r['end_to_end_compiled_fps']:.1f} FPS end to end, dense forward "
            f"{r['model_latency_compiled_ms']:.1f} ms = {r['model_compiled_vs_floor']:.2f}x the "
            f"floor (tracker.compile=true; first frame {r['compile_s']:.0f} s)"
            if "end_to_end_compiled_fps" in r
            else r.get("compiled", "not measured (--compile)"),
        ),
        (
            "training",
            f"{r['train_samples_per_s']:.1f} samples/s "
            f"(floor {r['train_floor_samples_per_s']:.1f}, "
            f"{100 * r['train_vs_floor']:.0f}%)",
        ),
        ("training bf16", _training_bf16(r)),
        *(pipeline_rows(r["pipeline"]) if "pipeline" in r else []),
        ("peak RSS", f"{r['peak_rss_mb']:.0f} MB"),
    ]
    if "bench_seconds" in r:
        parts = ", ".join(f"{k} {v:.0f}" for k, v in r["bench_seconds"].items() if k != "total")
        rows.append(("bench time", f"{r['bench_seconds'].get('total', 0):.0f} s ({parts})"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)
