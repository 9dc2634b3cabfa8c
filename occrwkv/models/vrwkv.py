"""Vision-RWKV (v1) blocks as OccRWKV uses them: Q-Shift, spatial mix, channel mix, block.

Faithful to the authors' code (reference notes sections 2.2 to 2.4):

* Q-Shift: tokens seen as a row-major [H, W] map; channel quarter 0 takes its value from the
  left neighbour (x-1), quarter 1 from the right (x+1), quarter 2 from the row above (h-1),
  quarter 3 from the row below (h+1); zero fill at the borders; channels beyond 4*gamma*C
  unshifted.
* Spatial mix: token-shift interpolation with mu_k, mu_v, mu_r, bias-free C->C key/value/
  receptance, ``sigmoid(r) * BiWKV(spatial_decay / T, spatial_first / T, k, v)``, output C->C.
  ``key_norm`` (a LayerNorm on the WKV output) exists but is off, as in OccRWKV.
* Channel mix: hidden 4C, squared ReLU, ``sigmoid(W_r x_r) * W_v relu(W_k x_k)^2``.
* Block: pre-norm, no layer scale, no drop path (OccRWKV's settings).  ``use_ln0`` reproduces
  the quirk that every OccRWKV block is built with layer_id 0 and therefore normalises its
  *input* with an extra LayerNorm before the residual stream (notes 1.12.1): the block returns
  LN0(x) + att(...) + ffn(...).  Default True (faithful); False gives the plain residual block.
* "fancy" initialisation of the decay, first-token bonus and mix coefficients (notes 2.4);
  Linear and LayerNorm weights keep PyTorch's defaults, as in OccRWKV.

Parameters of one block with ln0: 13 C^2 + 13 C (4C^2 + 5C spatial, 9C^2 + 2C channel, 3 LN).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from occrwkv.ops.wkv import bi_wkv, position_factors

__all__ = ["q_shift", "QShift", "SpatialMix", "ChannelMix", "VRWKVBlock", "BEVRWKV"]


def q_shift(x: torch.Tensor, hw: tuple[int, int], shift: int = 1, gamma: float = 0.25) -> torch.Tensor:
    """Quad-directional token shift of x [B, T, C] seen as a row-major [H, W] map (T = H*W)."""
    if gamma > 0.25:
        raise ValueError(f"gamma must be <= 1/4, got {gamma}")
    B, T, C = x.shape
    H, W = hw
    if H * W != T:
        raise ValueError(f"hw={hw} does not match T={T}")
    g, s = int(C * gamma), shift
    xs = x.reshape(B, H, W, C)
    # one zero-padded copy and one concatenation of its shifted windows (2 ops rather than
    # a zero fill and five slice copies: the blocks are op-overhead bound on the CPU)
    pad = F.pad(xs, (0, 0, s, s, s, s))                            # [B, H+2s, W+2s, C]
    out = torch.cat([
        pad[:, s:s + H, 0:W, 0:g],                  # from the left (x - s)
        pad[:, s:s + H, 2 * s:2 * s + W, g:2 * g],  # from the right (x + s)
        pad[:, 0:H, s:s + W, 2 * g:3 * g],          # from above (h - s)
        pad[:, 2 * s:2 * s + H, s:s + W, 3 * g:4 * g],  # from below (h + s)
        xs[..., 4 * g:],
    ], dim=-1)
    return out.view(B, T, C)


class QShift(nn.Module):
    """Module form of :func:`q_shift` (gamma 1/4, shift 1 by default)."""

    def __init__(self, shift: int = 1, gamma: float = 0.25):
        super().__init__()
        self.shift = shift
        self.gamma = gamma

    def forward(self, x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
        return q_shift(x, hw, self.shift, self.gamma)


def _inplace_ok(*ts: torch.Tensor) -> bool:
    """Whether fresh intermediates may be overwritten: no autograd graph records them."""
    return not torch.is_grad_enabled() or not any(t.requires_grad for t in ts)


def _ratios(layer_id: int, n_layer: int) -> tuple[float, float]:
    r01 = layer_id / (n_layer - 1) if n_layer > 1 else 0.0
    r10 = 1.0 - layer_id / n_layer
    return r01, r10


class SpatialMix(nn.Module):
    """Vision-RWKV spatial mix (token mixing through Bi-WKV)."""

    def __init__(self, n_embd: int, layer_id: int = 0, n_layer: int = 18,
                 shift: int = 1, gamma: float = 0.25, key_norm: bool = False):
        super().__init__()
        C = n_embd
        r01, r10 = _ratios(layer_id, n_layer)
        h = torch.arange(C, dtype=torch.float64)
        frac = (h / C)[None, None, :]
        self.spatial_decay = nn.Parameter(
            (-5.0 + 8.0 * (h / max(C - 1, 1)) ** (0.7 + 1.3 * r01)).float())
        zigzag = 0.5 * (((h + 1) % 3) - 1)
        self.spatial_first = nn.Parameter((math.log(0.3) + zigzag).float())
        self.spatial_mix_k = nn.Parameter((frac ** r10).float())
        self.spatial_mix_v = nn.Parameter((frac ** r10 + 0.3 * r01).float())
        self.spatial_mix_r = nn.Parameter((frac ** (0.5 * r10)).float())
        self.shift = QShift(shift, gamma)
        self.key = nn.Linear(C, C, bias=False)
        self.value = nn.Linear(C, C, bias=False)
        self.receptance = nn.Linear(C, C, bias=False)
        self.key_norm = nn.LayerNorm(C) if key_norm else None
        self.output = nn.Linear(C, C, bias=False)
        self._factors_key: tuple | None = None
        self._factors: tuple[torch.Tensor, torch.Tensor] | None = None

    def _cached_factors(self, T: int) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Bi-WKV's positional tables of spatial_decay / T, reused while the decay is unchanged
        (its in-place version counter) and no gradient is wanted: ~0.2 ms of a 3 ms block."""
        d = self.spatial_decay
        if torch.is_grad_enabled() and d.requires_grad:
            return None
        key = (T, d._version, d.data_ptr(), d.dtype, d.device)
        if key != self._factors_key:
            self._factors = position_factors(d.detach() / T, T)
            self._factors_key = key
        return self._factors

    def forward(self, x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
        T = x.shape[1]
        xx = self.shift(x, hw)
        # x * mu + xx * (1 - mu) as one fused op per coefficient: xx + (x - xx) * mu
        dx = x - xx
        xk = torch.addcmul(xx, dx, self.spatial_mix_k)
        xv = torch.addcmul(xx, dx, self.spatial_mix_v)
        xr = torch.addcmul(xx, dx, self.spatial_mix_r)
        k = self.key(xk)
        v = self.value(xv)
        y = bi_wkv(self.spatial_decay / T, self.spatial_first / T, k, v, factors=self._cached_factors(T))
        if self.key_norm is not None:
            y = self.key_norm(y)
        r = self.receptance(xr)
        if _inplace_ok(r, y):  # same values without two fresh [B, T, C] outputs
            return self.output(torch.sigmoid_(r).mul_(y))
        return self.output(torch.sigmoid(r) * y)


class ChannelMix(nn.Module):
    """Vision-RWKV channel mix (squared-ReLU FFN with receptance gate)."""

    def __init__(self, n_embd: int, layer_id: int = 0, n_layer: int = 18, hidden_rate: int = 4,
                 shift: int = 1, gamma: float = 0.25, key_norm: bool = False):
        super().__init__()
        C = n_embd
        hidden = hidden_rate * C
        _, r10 = _ratios(layer_id, n_layer)
        frac = (torch.arange(C, dtype=torch.float64) / C)[None, None, :]
        self.spatial_mix_k = nn.Parameter((frac ** r10).float())
        self.spatial_mix_r = nn.Parameter((frac ** r10).float())
        self.shift = QShift(shift, gamma)
        self.key = nn.Linear(C, hidden, bias=False)
        self.key_norm = nn.LayerNorm(hidden) if key_norm else None
        self.receptance = nn.Linear(C, C, bias=False)
        self.value = nn.Linear(hidden, C, bias=False)

    def forward(self, x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
        xx = self.shift(x, hw)
        dx = x - xx
        xk = torch.addcmul(xx, dx, self.spatial_mix_k)
        xr = torch.addcmul(xx, dx, self.spatial_mix_r)
        k = self.key(xk)
        inplace = _inplace_ok(k)
        # relu then square in place: the [B, T, 4C] hidden map is the block's largest tensor
        k = torch.relu_(k).mul_(k) if inplace else torch.square(torch.relu(k))
        if self.key_norm is not None:
            k = self.key_norm(k)
        if inplace:
            return torch.sigmoid_(self.receptance(xr)).mul_(self.value(k))
        return torch.sigmoid(self.receptance(xr)) * self.value(k)


class VRWKVBlock(nn.Module):
    """Pre-norm Vision-RWKV block: [B, T, C] tokens of a row-major (H, W) map -> [B, T, C]."""

    def __init__(self, n_embd: int, layer_id: int = 0, n_layer: int = 18, use_ln0: bool = True,
                 hidden_rate: int = 4, key_norm: bool = False):
        super().__init__()
        self.ln0 = nn.LayerNorm(n_embd) if use_ln0 else None
        self.ln1 = nn.LayerNorm(n_embd)
        self.ln2 = nn.LayerNorm(n_embd)
        self.att = SpatialMix(n_embd, layer_id, n_layer, key_norm=key_norm)
        self.ffn = ChannelMix(n_embd, layer_id, n_layer, hidden_rate, key_norm=key_norm)

    def forward(self, x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
        if self.ln0 is not None:
            x = self.ln0(x)
        a = self.att(self.ln1(x), hw)
        x = a.add_(x) if _inplace_ok(a) else x + a  # a + x == x + a, into a's buffer
        f = self.ffn(self.ln2(x), hw)
        return f.add_(x) if _inplace_ok(f) else x + f


class BEVRWKV(nn.Module):
    """A :class:`VRWKVBlock` on a [B, C, H, W] map: tokens row-major over (H, W) (dims 2, 3),
    i.e. token index = h * W + w, then reshaped back to [B, C, H, W]."""

    def __init__(self, channels: int, layer_id: int = 0, n_layer: int = 18, use_ln0: bool = True):
        super().__init__()
        self.block = VRWKVBlock(channels, layer_id, n_layer, use_ln0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        # a view for channels-last maps, one copy otherwise; the output is channels-last
        tokens = x.permute(0, 2, 3, 1).reshape(B, H * W, C)   # [B, H*W, C]
        y = self.block(tokens, (H, W))
        return y.view(B, H, W, C).permute(0, 3, 1, 2)
