"""The RWKV block placed on BEV maps [B, C, H=Y, W=X] (tokens row-major over (y, x))."""
from __future__ import annotations

from torch import nn

from .vrwkv import BEVRWKV


def make_bev_rwkv(c: int, use_ln0: bool = True) -> nn.Module:
    # quirk 1.12.1: the authors build every block with layer_id 0 (-> the input LayerNorm ln0)
    return BEVRWKV(c, layer_id=0, n_layer=18, use_ln0=use_ln0)
