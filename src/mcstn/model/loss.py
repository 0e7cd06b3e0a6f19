"""Loss of design §4: CornerNet focal + λ1·L1(offset, yaw) + λ2·L1(z), deep supervision α."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig


def focal_loss(logits: Tensor, target: Tensor, alpha: float = 2.0, beta: float = 4.0) -> Tensor:
    """CornerNet focal loss on (B,1,G,G) logits; positives = target == 1; normalised by their count.

    pos: −(1−p)^α log p; neg: −(1−y)^β p^α log(1−p); log p via logsigmoid (no clamp).
    """
    logits = logits.float()
    pos = target.eq(1).float()
    neg = 1.0 - pos
    p = torch.sigmoid(logits)
    pos_term = F.logsigmoid(logits) * (1 - p).pow(alpha) * pos
    neg_term = F.logsigmoid(-logits) * p.pow(alpha) * (1 - target).pow(beta) * neg
    num_pos = pos.sum()
    return -(pos_term.sum() + neg_term.sum()) / num_pos.clamp_min(1.0)


def masked_l1(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean |pred − target| over the masked cells and all channels (CenterNet RegL1Loss).

    pred, target (B, K, G, G); mask (B, 1, G, G) bool.
    """
    m = mask.to(pred.dtype).expand_as(pred)
    return ((pred.float() - target) * m).abs().sum() / m.sum().clamp_min(1.0)


class MCSTNLoss(nn.Module):
    """total = L_last + α·Σ_{i<last} L_i; L = focal + λ1·L1(offset, yaw) + λ2·L1(z)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.lc = cfg.loss

    def stage_loss(self, pred: dict[str, Tensor], t: dict[str, Tensor]) -> dict[str, Tensor]:
        lc = self.lc
        focal = focal_loss(pred["heatmap"], t["heatmap"], lc.focal_alpha, lc.focal_beta)
        offset = masked_l1(pred["offset"], t["offset"], t["offset_mask"])
        z = masked_l1(pred["z"], t["z"], t["z_mask"])
        total = focal + lc.offset_weight * offset + lc.z_weight * z
        return {"loss": total, "focal": focal, "offset": offset, "z": z}

    def forward(
        self, preds: list[dict[str, Tensor]], targets: dict[str, Tensor]
    ) -> tuple[Tensor, dict[str, float]]:
        """preds: per-stage predictions, last stage last → (scalar loss, logging floats)."""
        per_stage = [self.stage_loss(p, targets) for p in preds]
        last = per_stage[-1]
        total = last["loss"]
        alpha = self.lc.deep_supervision_weight
        if alpha > 0:
            for s in per_stage[:-1]:
                total = total + alpha * s["loss"]
        names = ["loss", "focal", "offset", "z"]
        names += [f"stage{i}/{k}" for i in range(len(per_stage)) for k in per_stage[i]]
        vals = [total, last["focal"], last["offset"], last["z"]]
        vals += [v for s in per_stage for v in s.values()]
        parts = dict(zip(names, torch.stack(vals).detach().cpu().tolist()))  # one sync
        return total, parts
