"""Layer table of a model: parameters (and FLOPs of one forward) per module."""

from __future__ import annotations

from torch import nn

from mcstn.model.flops import count_flops


def parameter_breakdown(model: nn.Module, depth: int = 2) -> list[tuple[str, str, int]]:
    """(dotted name, class name, parameter count) of every module down to ``depth`` levels."""
    rows = []
    for name, mod in model.named_modules():
        level = 0 if not name else name.count(".") + 1
        if level == 0 or level > depth:
            continue
        rows.append((name, type(mod).__name__, sum(p.numel() for p in mod.parameters())))
    return rows


def summary(model: nn.Module, depth: int = 3, flops: bool = True, batch_size: int = 1) -> str:
    """Printable table: module, type, parameters, FLOPs (one eval forward, B = batch_size)."""
    total_flops, per_mod = count_flops(model, batch_size=batch_size) if flops else (0, {})
    rows = parameter_breakdown(model, depth)
    w = max([len(r[0]) + 2 * r[0].count(".") for r in rows] + [6])
    lines = [f"{'module':<{w}}  {'type':<20} {'params':>12} {'GFLOPs':>10}"]
    lines.append("-" * len(lines[0]))
    for name, kind, n in rows:
        indent = "  " * name.count(".")
        f = per_mod.get(name)
        if f is None:  # containers (ModuleList): sum of direct children
            kids = [v for k, v in per_mod.items() if k.rsplit(".", 1)[0] == name]
            f = sum(kids) if kids else None
        fl = f"{f / 1e9:10.4f}" if flops and f is not None else f"{'':>10}"
        lines.append(f"{indent + name:<{w}}  {kind:<20} {n:>12,} {fl}")
    lines.append("-" * len(lines[0]))
    n_total = sum(p.numel() for p in model.parameters())
    n_train = sum(p.numel() for p in model.parameters() if p.requires_grad)
    lines.append(f"total parameters: {n_total:,} ({n_total / 1e6:.3f} M), trainable {n_train:,}")
    if flops:
        cfg = getattr(model, "cfg", None)
        pts = f", {cfg.template_points}/{cfg.search_points} template/search points" if cfg else ""
        lines.append(
            f"FLOPs of one forward (eval, B={batch_size}{pts}): {total_flops / 1e9:.3f} G "
            f"({total_flops / 2e9:.3f} G multiply-adds)"
        )
    return "\n".join(lines)
