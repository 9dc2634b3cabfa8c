"""Point voxelization of OccRWKV (SSC-RS `PcPreprocessor`, reference notes 1.2).

Per point a 10-d feature: raw (x, y, z, intensity), offset to the mean of the points in its
voxel, offset to its voxel centre; computed on a 2x finer grid and on the model grid, lifted by
two `VFELayerMinus` layers, fused, and max-pooled into the occupied voxels of the model grid.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ..config import ModelConfig
from .common import seg_max, seg_mean, unique_coords


@dataclass
class VoxelSet:
    feats: torch.Tensor    # [N, C]
    coords: torch.Tensor   # [N, 4] long (b, x, y, z)
    shape: tuple[int, int, int]
    point_inv: torch.Tensor  # [P] voxel row of every kept point


class VFELayerMinus(nn.Module):
    """Linear(10 -> c) gated by Linear(6 -> c) of the offsets, concat with the per-voxel max."""

    def __init__(self, cin: int, c: int):
        super().__init__()
        self.lin = nn.Linear(cin, c)
        self.gate = nn.Linear(6, c)

    def forward(self, feat: torch.Tensor, offsets: torch.Tensor, inv: torch.Tensor, n: int) -> torch.Tensor:
        x = self.lin(feat) * self.gate(offsets)
        return torch.cat([x, seg_max(x, inv, n)[inv]], dim=1)


class PcPreprocessor(nn.Module):
    SCALES = (0.5, 1.0)

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        c, out = cfg.w.vfe_hidden, cfg.w.sem_in[0]
        self.vfe = nn.ModuleList([VFELayerMinus(10, c) for _ in self.SCALES])
        self.fuse = nn.Linear(2 * len(self.SCALES) * c, out)
        self.gate = nn.Linear(6, out)
        self.out = nn.Linear(out, out)
        self.register_buffer("lo", torch.tensor([l for l, _ in cfg.lims], dtype=torch.float32), persistent=False)
        self.register_buffer("hi", torch.tensor([h for _, h in cfg.lims], dtype=torch.float32), persistent=False)

    def crop(self, points: torch.Tensor) -> torch.Tensor:
        """Points strictly inside the grid (1e-4 m margin, as the authors' loader)."""
        xyz = points[:, 1:4]
        keep = ((xyz > self.lo + 1e-4) & (xyz < self.hi - 1e-4)).all(dim=1)
        return keep

    def _scale(self, pts: torch.Tensor, scale: float):
        cfg = self.cfg
        sizes = tuple(int(s / scale) for s in cfg.sizes)
        pitch = cfg.voxel_m * scale
        xyz = pts[:, 1:4]
        idx = torch.floor((xyz - self.lo) / pitch).long()
        idx = torch.minimum(idx.clamp_min(0), torch.tensor(sizes, device=idx.device) - 1)
        coords, inv = unique_coords(torch.cat([pts[:, :1].long(), idx], dim=1), sizes)
        n = coords.shape[0]
        mean = seg_mean(xyz, inv, n)[inv]
        # quirk 1.12.4: the authors used the model pitch for the fine grid's centres
        centre_pitch = pitch if cfg.fine_offset_fix else cfg.voxel_m
        centre = (idx.to(xyz.dtype) + 0.5) * centre_pitch + self.lo
        offsets = torch.cat([xyz - mean, xyz - centre], dim=1)
        return coords, inv, offsets, sizes

    def forward(self, points: torch.Tensor) -> VoxelSet:
        """points [P, 5] (b, x, y, z, intensity) already cropped to the grid."""
        feats, offsets1 = [], None
        for layer, s in zip(self.vfe, self.SCALES):
            coords, inv, offsets, sizes = self._scale(points, s)
            feat10 = torch.cat([points[:, 1:5], offsets], dim=1)
            feats.append(layer(feat10, offsets, inv, coords.shape[0]))
            if s == 1.0:
                coords1, inv1, offsets1, sizes1 = coords, inv, offsets, sizes
        x = torch.relu(self.fuse(torch.cat(feats, dim=1))) * torch.relu(self.gate(offsets1))
        x = self.out(x)
        return VoxelSet(seg_max(x, inv1, coords1.shape[0]), coords1, sizes1, inv1)
