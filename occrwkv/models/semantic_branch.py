"""Semantic branch of OccRWKV (Sem-RWKV, reference notes 1.3).

Three stages on sparse voxel sets (model grid, 1:2, 1:4): a submanifold residual block (SFE),
multi-scale pooling with attentive scale selection (SGFE), a 2x max-pool into the next coarser
voxel set, a max-over-z BEV projection and a VRWKV block whose output only feeds the fusion
U-Net (quirk 1.12.2: the 3D path continues from the pre-RWKV features).
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import ModelConfig
from ..ops.sparse import SparseTensor, SubMConv3d
from .common import bev_max, majority_label, seg_max, seg_mean, unique_coords, voxel_keys
from .preprocess import VoxelSet
from .rwkv_adapter import make_bev_rwkv


class SparseBasicBlock(nn.Module):
    """Submanifold residual block: 1x1x1 shortcut + (3^3, BN, LeakyReLU, 3^3, BN); no bias."""

    def __init__(self, c: int):
        super().__init__()
        self.short = SubMConv3d(c, c, 1, bias=False)
        self.bn0 = nn.BatchNorm1d(c)
        self.conv1 = SubMConv3d(c, c, 3, bias=False)
        self.bn1 = nn.BatchNorm1d(c)
        self.conv2 = SubMConv3d(c, c, 3, bias=False)
        self.bn2 = nn.BatchNorm1d(c)
        self.act = nn.LeakyReLU(0.1)

    def forward(self, st: SparseTensor) -> torch.Tensor:
        short = self.bn0(self.short(st).features)
        h = self.act(self.bn1(self.conv1(st).features))
        h = self.bn2(self.conv2(st.replace_feature(h)).features)  # shares st's rulebook
        return self.act(short + h)


# Largest dense per-cell table (cells x channels) SGFE pools into before it falls back to
# torch.unique over the occupied cells (the nav grid needs at most 0.3 M values).
DENSE_CELL_VALUES = 2**24


class SGFE(nn.Module):
    """Multi-scale mean pooling (cells of 2, 4, 6, 8 voxels) with sigmoid scale attention."""

    POOL = (2, 4, 6, 8)

    def __init__(self, cin: int, cout: int, r: int):
        super().__init__()
        h = r // 2
        self.reduce = nn.Linear(cin, r)
        self.pool_fc = nn.ModuleList([nn.Linear(r, h) for _ in self.POOL])
        self.fc = nn.Linear(h, h)
        self.att = nn.ModuleList([nn.Linear(h, h) for _ in self.POOL])
        self.proj = nn.Linear(h, r, bias=False)
        self.fuse = nn.Linear(2 * r, r, bias=False)
        self.out = nn.Linear(r, cout)
        # instantiated but unused by the authors (kept for the parameter count)
        self.scale_selection = nn.Linear(2 * r, r)

    def forward(self, feats: torch.Tensor, coords: torch.Tensor, shape: tuple[int, int, int]) -> torch.Tensor:
        x = torch.relu(self.reduce(feats))
        batches = int(coords[:, 0].max()) + 1 if coords.shape[0] else 1
        scale_feats = []
        for p, fc in zip(self.POOL, self.pool_fc):
            c = coords.clone()
            c[:, 1:] = torch.div(c[:, 1:], p, rounding_mode="floor")
            pshape = tuple(-(-s // p) for s in shape)
            n_cells = batches * pshape[0] * pshape[1] * pshape[2]
            if n_cells * x.shape[1] <= DENSE_CELL_VALUES:
                # the cell key itself indexes a dense table: no sort, no unique
                key = voxel_keys(c, pshape)
                pooled = torch.relu(fc(seg_mean(x, key, n_cells)[key]))
            else:
                cells, inv = unique_coords(c, pshape)
                pooled = torch.relu(fc(seg_mean(x, inv, cells.shape[0])))[inv]
            scale_feats.append(pooled)
        z = torch.relu(self.fc(torch.stack(scale_feats).sum(0)))
        att = torch.stack([torch.sigmoid(a(z)) for a in self.att])
        sel = self.proj((att * torch.stack(scale_feats)).sum(0))
        return self.out(torch.relu(self.fuse(torch.cat([x, sel], dim=1))))


class SemanticBranch(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        w = cfg.w
        self.cfg = cfg
        self.sfe = nn.ModuleList([SparseBasicBlock(c) for c in w.sem_in])
        self.sgfe = nn.ModuleList([SGFE(ci, co, ci) for ci, co in zip(w.sem_in, w.sem_out)])
        self.aux = nn.ModuleList([
            nn.Sequential(nn.Linear(co, w.sem_aux_hidden, bias=False), nn.BatchNorm1d(w.sem_aux_hidden),
                          nn.LeakyReLU(0.1), nn.Linear(w.sem_aux_hidden, cfg.num_classes - 1))
            for co in w.sem_out])
        self.rwkv = nn.ModuleList([make_bev_rwkv(co, cfg.use_ln0) for co in w.sem_out]) \
            if cfg.use_sem_rwkv else None

    def forward(self, vox: VoxelSet, batch_size: int, point_labels: torch.Tensor | None = None):
        """-> (BEV maps [B, C_s, Y/s, X/s] for s = 2, 4, 8; aux logits; aux targets or None)."""
        X, Y, Z = self.cfg.sizes
        feats, coords, shape = vox.feats, vox.coords, vox.shape
        p2v = vox.point_inv
        bevs, logits, targets = [], [], []
        for i in range(3):
            st = SparseTensor(feats, coords, shape, batch_size)
            f = self.sgfe[i](self.sfe[i](st), coords, shape)
            # 2x max-pool into the next coarser voxel set (= the authors' scatter-max of the
            # per-point broadcast, since every voxel holds at least one point)
            parent = coords.clone()
            parent[:, 1:] = torch.div(parent[:, 1:], 2, rounding_mode="floor")
            shape = tuple(s // 2 for s in shape)
            coords, inv = unique_coords(parent, shape)
            feats = seg_max(f, inv, coords.shape[0])
            p2v = inv[p2v]
            bev = bev_max(feats, coords, batch_size, (shape[1], shape[0]))
            bevs.append(self.rwkv[i](bev) if self.rwkv is not None else bev)
            if self.training or point_labels is not None:
                logits.append(self.aux[i](feats))
            if point_labels is not None:
                t = majority_label(point_labels, p2v, coords.shape[0], self.cfg.num_classes)
                targets.append(torch.where(t == 0, torch.full_like(t, 255), t - 1))
        return bevs, logits, (targets if point_labels is not None else None)
