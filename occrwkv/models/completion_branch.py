"""Completion (geometry) branch of OccRWKV (Geo-RWKV, reference notes 1.4).

Dense 3D CNN on the input occupancy [B, 1, Z, Y, X]: a 7^3 stride-2 conv, three residual stages
at 1:2, 1:4, 1:8, each flattened over (C, Z) into a BEV map [B, C, Y/s, X/s] and passed through a
VRWKV block (its output only feeds the fusion U-Net); 2-class aux heads per stage.
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from .common import Conv3d, ResBlock3d, channels_last_3d, ncdhw, onednn_ok
from .rwkv_adapter import make_bev_rwkv


class CompletionBranch(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        w = cfg.w
        Z = cfg.sizes[2]
        c1, c2, c3 = w.com
        s1, s2, s3 = w.sem_out
        self.in_layer = nn.Sequential(Conv3d(1, c1, 7, stride=2, padding=3), nn.ReLU(inplace=True))
        self.block_1 = ResBlock3d(c1, c1)
        self.block_2 = nn.Sequential(nn.MaxPool3d(2), ResBlock3d(c1, c2))
        self.block_3 = nn.Sequential(nn.MaxPool3d(2), ResBlock3d(c2, c3, dilation=2))
        f1, f2, f3 = c1 * Z // 2, c2 * Z // 4, c3 * Z // 8
        self.bev_1 = nn.Sequential(nn.Conv2d(f1, 2 * s1, 1), nn.ReLU(inplace=True),
                                   nn.Conv2d(2 * s1, s1, 1), nn.ReLU(inplace=True))
        self.bev_2 = nn.Sequential(nn.Conv2d(f2, s2, 1), nn.ReLU(inplace=True))
        # the authors use res3 as is (64 x 4 = 256 channels); other grids need an adapter
        self.bev_3 = nn.Identity() if f3 == s3 else nn.Sequential(nn.Conv2d(f3, s3, 1), nn.ReLU(inplace=True))
        self.aux = nn.ModuleList([
            nn.Sequential(Conv3d(c, c, 1), nn.ReLU(inplace=True), Conv3d(c, 2, 1)) for c in w.com])
        self.rwkv = nn.ModuleList([make_bev_rwkv(c, cfg.use_ln0) for c in w.sem_out]) \
            if cfg.use_geo_rwkv else None

    def forward(self, occupancy: torch.Tensor, want_aux: bool):
        """occupancy [B, X, Y, Z] -> (BEV maps [B, C_s, Y/s, X/s], aux logits [B, 2, X/s, Y/s, Z/s])."""
        x = occupancy.float().permute(0, 3, 2, 1).unsqueeze(1)  # [B, 1, Z, Y, X]
        # inference only: the oneDNN backward (common._OneDNNSameConv3d) is written for NCDHW
        cl = onednn_ok(x) and not torch.is_grad_enabled()
        if cl:  # oneDNN's 3D convs run ~2x faster on NDHWC than on NCDHW (common.Conv3d)
            x = channels_last_3d(x.contiguous())
        r1 = self.block_1(self.in_layer(x))
        r2 = self.block_2(r1)
        r3 = self.block_3(r2)
        bevs = []
        for r, head in zip((r1, r2, r3), (self.bev_1, self.bev_2, self.bev_3)):
            B, C, D, H, W = r.shape
            bevs.append(head((ncdhw(r) if cl else r).reshape(B, C * D, H, W)))  # channels (c, z)
        if self.rwkv is not None:
            bevs = [blk(b) for blk, b in zip(self.rwkv, bevs)]
        aux = [a(r).permute(0, 1, 4, 3, 2) for a, r in zip(self.aux, (r1, r2, r3))] if want_aux else []
        return bevs, aux
