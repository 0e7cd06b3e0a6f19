"""Success and Precision curves (design §7) of one or several evaluations (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mcstn.evaluation.metrics import precision_curve, success_curve  # noqa: E402


def plot_curves(results: dict, out_path: str | Path, category: str | None = None, mode=None):
    """Plot Success (IoU threshold) and Precision (distance threshold, m) curves of each
    ``{method name: EvaluationResult}``, pooled over ``category`` (None = all), to a PNG."""
    fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(10, 4))
    for name, result in results.items():
        ious, distances = result.ious(category, mode), result.distances(category)
        t, frac = success_curve(ious)
        ax_s.plot(t, frac, label=f"{name} [{result.success(category, mode):.1f}]")
        d, frac = precision_curve(distances)
        ax_p.plot(d, frac, label=f"{name} [{result.precision(category):.1f}]")
    where = category or "all categories"
    ax_s.set(xlabel="IoU threshold", ylabel="fraction of frames", title=f"Success ({where})")
    ax_p.set(xlabel="distance threshold (m)", ylabel="fraction of frames", title="Precision")
    for ax in (ax_s, ax_p):
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=100)
    plt.close(fig)
    return out_path
