"""OccRWKV (reference notes 1): points + occupancy -> 20-class logits [B, 20, X, Y, Z].

Axis conventions: occupancy and labels [B, X, Y, Z]; every BEV map [B, C, H=Y, W=X] (tokens of
the RWKV blocks row-major over (y, x)); the head's 20 x Z channels are (class, z).
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from ..losses import ce_lovasz, class_weights, occupancy_target
from .base import SSCModel
from .bev_unet import BEVUNet
from .common import bev_max
from .completion_branch import CompletionBranch
from .preprocess import PcPreprocessor
from .semantic_branch import SemanticBranch


class OccRWKV(SSCModel):
    model_name = "occrwkv"

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        self.preprocess = PcPreprocessor(cfg)
        self.sem = SemanticBranch(cfg)
        self.com = CompletionBranch(cfg)
        self.bev = BEVUNet(cfg)
        self.register_buffer("sc_weight", class_weights(cfg.sc_class_freq, cfg.num_classes, cfg.class_weighting), persistent=False)
        self.register_buffer("ss_weight", class_weights(cfg.ss_class_freq, cfg.num_classes - 1, cfg.class_weighting), persistent=False)

    def unused_parameter_names(self) -> set[str]:
        return {n for n, _ in self.named_parameters()
                if n.startswith("bev.unused_up_rwkv.") or ".scale_selection." in n}

    def aux_prefixes(self) -> tuple[str, ...]:
        return ("sem.aux.", "com.aux.")

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, object]:
        occ = batch["occupancy"]
        B = occ.shape[0]
        X, Y, Z = self.cfg.sizes
        pts = batch["points"]
        keep = self.preprocess.crop(pts)
        pts = pts[keep]
        plabels = batch.get("point_labels")
        if plabels is not None:
            plabels = plabels[keep]
        want_aux = self.training or plabels is not None
        if pts.shape[0] > 0:
            vox = self.preprocess(pts)
            bev_pts = bev_max(vox.feats, vox.coords, B, (Y, X))
            sem_bevs, sem_logits, sem_targets = self.sem(vox, B, plabels)
        else:  # no point in the grid: the semantic maps are empty, as a zero-voxel sparse tensor
            w = self.cfg.w
            bev_pts = occ.new_zeros((B, w.sem_in[0], Y, X))
            sem_bevs = [occ.new_zeros((B, c, Y // s, X // s)) for c, s in zip(w.sem_out, (2, 4, 8))]
            if self.sem.rwkv is not None:
                sem_bevs = [blk(b) for blk, b in zip(self.sem.rwkv, sem_bevs)]
            sem_logits, sem_targets = [], None
        com_bevs, com_logits = self.com(occ, want_aux)
        x = torch.cat([occ.float().permute(0, 3, 2, 1), bev_pts], dim=1)  # [B, Z + C, Y, X]
        logits = self.bev(x, sem_bevs, com_bevs)
        return {"logits": logits, "sem_logits": sem_logits, "sem_targets": sem_targets,
                "com_logits": com_logits}

    def loss(self, outputs: dict, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """L_total = 3 (wCE + Lovasz) on the output + per-scale semantic (wCE + Lovasz, 19
        classes) + per-scale occupancy (CE + Lovasz, 2 classes); ignore 255."""
        parts: dict[str, torch.Tensor] = {}
        ce, lz = ce_lovasz(outputs["logits"], batch["label"].long(), self.sc_weight)
        parts["main_ce"], parts["main_lovasz"] = 3.0 * ce, 3.0 * lz
        for i, (lg, t) in enumerate(zip(outputs["sem_logits"], outputs["sem_targets"] or [])):
            ce, lz = ce_lovasz(lg, t, self.ss_weight)
            parts[f"sem{i}_ce"], parts[f"sem{i}_lovasz"] = ce, lz
        for i, (lg, key) in enumerate(zip(outputs["com_logits"], ("label_1_2", "label_1_4", "label_1_8"))):
            if key in batch:
                ce, lz = ce_lovasz(lg, occupancy_target(batch[key].long(), self.cfg.num_classes))
                parts[f"occ{i}_ce"], parts[f"occ{i}_lovasz"] = ce, lz
        total = sum(parts.values())
        return total, {k: float(v.detach()) for k, v in parts.items()} | {"total": float(total.detach())}
