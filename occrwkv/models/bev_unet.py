"""BEV fusion U-Net of OccRWKV (BEV-RWKV + ARF, reference notes 1.5; SSC-RS `BEVUNetv1`)."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from .common import Pointwise2d, double_conv
from .rwkv_adapter import make_bev_rwkv


class ARF(nn.Module):
    """Adaptive representation fusion (SSC-RS `BEVFusionv1`): lift the branch maps C/2 -> C,
    weight each of the three maps by its own channel attention, sum."""

    def __init__(self, c: int, c_sem: int, c_com: int):
        super().__init__()
        self.adapt_sem = Pointwise2d(c_sem, c)
        self.adapt_com = Pointwise2d(c_com, c)
        self.att = nn.ModuleList([nn.Conv2d(c, c, 1) for _ in range(3)])

    def forward(self, x: torch.Tensor, sem: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
        maps = (x, self.adapt_sem(sem), self.adapt_com(com))
        return sum(m * torch.sigmoid(a(F.adaptive_avg_pool2d(m, 1))) for m, a in zip(maps, self.att))


class Up(nn.Module):
    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.conv = double_conv(cin, cout)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=True)
        return self.conv(torch.cat([skip, x], dim=1))


class BEVUNet(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        w = cfg.w
        Z, K = cfg.sizes[2], cfg.num_classes
        u, s = w.unet, w.sem_out
        cin = Z + w.sem_in[0]
        self.Z, self.K = Z, K
        self.inc = nn.Sequential(nn.BatchNorm2d(cin), double_conv(cin, u[0]))
        self.down = nn.ModuleList([double_conv(u[i], u[i + 1]) for i in range(4)])
        self.fuse = nn.ModuleList([ARF(u[i + 1], s[i], s[i]) for i in range(3)])
        self.rwkv = nn.ModuleList([make_bev_rwkv(c, cfg.use_ln0) for c in u[1:]]) if cfg.use_bev_rwkv else None
        # quirk 1.12.3: four decoder RWKV blocks the authors build but never call
        self.unused_up_rwkv = nn.ModuleList([make_bev_rwkv(c, cfg.use_ln0) for c in w.up]) \
            if (cfg.build_unused_up_rwkv and cfg.use_bev_rwkv) else None
        skips = (u[3], u[2], u[1], u[0])
        prev = (u[4],) + tuple(w.up[:3])
        self.up = nn.ModuleList([Up(p + k, o) for p, k, o in zip(prev, skips, w.up)])
        self.dropout = nn.Dropout(cfg.dropout)
        self.outc = Pointwise2d(w.up[3], K * Z)

    def forward(self, x: torch.Tensor, sem: list[torch.Tensor], com: list[torch.Tensor]) -> torch.Tensor:
        """x [B, Z + C, H=Y, W=X] -> logits [B, K, X, Y, Z]."""
        # channels-last throughout: oneDNN's convs run ~30 % faster on it and the RWKV blocks'
        # token views are free (their outputs are channels-last anyway)
        feats = [self.inc(x.contiguous(memory_format=torch.channels_last))]
        h = feats[0]
        for i in range(4):
            h = self.down[i](F.max_pool2d(h, 2))
            if self.rwkv is not None:
                h = self.rwkv[i](h)
            if i < 3:
                h = self.fuse[i](h, sem[i], com[i])
            feats.append(h)
        for i, up in enumerate(self.up):
            h = up(h, feats[3 - i])
        out = self.outc.forward_nchw(self.dropout(h))  # NCHW: logits in (class, z, y, x) order
        B, _, H, W = out.shape
        return out.view(B, self.K, self.Z, H, W).permute(0, 1, 4, 3, 2)
