"""SCONet (AGRNav, reference notes 3.1) and LMSCNet (reference notes 5): occupancy-only 2D
U-Nets over BEV with the Z height slices as channels, and a small 3D segmentation head.

They share LMSCNet's multiscale decoder. SCONet swaps the encoder's convs for depthwise-
separable ones, adds criss-cross attention at 1:8 and two "MobileViTv2Attention" blocks after
the 1:4 and 1:2 deconvolutions. As the authors coded those blocks, each channel's flattened map
is one token and the softmax runs over a size-1 axis, so a block reduces to
out = W_o(W_v x * W_k x) with Linear layers sized by H*W (the grid, not the width, sets SCONet's
parameter count). Points are ignored. Maps here are [B, C, H=X, W=Y].
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from ..losses import class_weights
from .base import SSCModel
from .common import Conv3d, channels_last_3d, fold_bn, ncdhw, onednn_ok


def _dw_sep(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cin, 3, padding=1, groups=cin, bias=False),
                         nn.Conv2d(cin, cout, 1, bias=False))


def _enc_block(cin: int, cout: int, separable: bool, pool: bool) -> nn.Sequential:
    conv = _dw_sep if separable else (lambda i, o: nn.Conv2d(i, o, 3, padding=1))
    layers = [nn.MaxPool2d(2)] if pool else []
    layers += [conv(cin, cout), nn.ReLU(inplace=True), conv(cout, cout), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class CrissCrossAttention(nn.Module):
    """CCNet attention: each pixel attends over its row and column; gamma starts at 0."""

    def __init__(self, c: int):
        super().__init__()
        self.q = nn.Conv2d(c, max(1, c // 8), 1)
        self.k = nn.Conv2d(c, max(1, c // 8), 1)
        self.v = nn.Conv2d(c, c, 1)
        self.gamma = nn.Parameter(torch.zeros(1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        q, k, v = self.q(x), self.k(x), self.v(x)
        e_h = torch.einsum("bchw,bcgw->bhwg", q, k)  # column: pixel (h, w) vs (g, w)
        eye = torch.eye(H, dtype=torch.bool, device=x.device)[:, None, :]
        e_h = e_h.masked_fill(eye, float("-inf"))  # the centre pixel is counted once (in the row)
        e_w = torch.einsum("bchw,bchg->bhwg", q, k)  # row: pixel (h, w) vs (h, g)
        att = torch.softmax(torch.cat([e_h, e_w], dim=-1), dim=-1)
        a_h, a_w = att[..., :H], att[..., H:]
        out = torch.einsum("bhwg,bcgw->bchw", a_h, v) + torch.einsum("bhwg,bchg->bchw", a_w, v)
        return self.gamma * out + x


class ChannelTokenAttention(nn.Module):
    """'MobileViTv2Attention' as SCONet codes it (see the module docstring)."""

    def __init__(self, hw: int, d: int):
        super().__init__()
        self.fc_i = nn.Linear(hw, 1)  # softmax over a size-1 axis: constant 1, never affects the output
        self.fc_k = nn.Linear(hw, d)
        self.fc_v = nn.Linear(hw, d)
        self.fc_o = nn.Linear(d, hw)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        t = x.reshape(B, C, H * W)
        return self.fc_o(self.fc_v(t) * self.fc_k(t)).reshape(B, C, H, W)


# oneDNN's fused conv(+add)(+relu) kernels, as torch's own inductor calls them: not public API,
# so a torch without them takes the unfused path (same results up to rounding)
_FUSED_CONV = (hasattr(torch.ops.mkldnn, "_convolution_pointwise")
               and hasattr(torch.ops.mkldnn._convolution_pointwise_, "binary"))


class SegmentationHead(nn.Module):
    """LMSCNet's 3D head: Conv3d 1 -> 8, three dilated residual branches (1, 2, 3), Conv3d 8 -> K."""

    def __init__(self, planes: int, num_classes: int, dilations=(1, 2, 3)):
        super().__init__()
        self.conv0 = Conv3d(1, planes, 3, padding=1)
        self.branches = nn.ModuleList([nn.Sequential(
            Conv3d(planes, planes, 3, padding=d, dilation=d), nn.BatchNorm3d(planes), nn.ReLU(inplace=True),
            Conv3d(planes, planes, 3, padding=d, dilation=d), nn.BatchNorm3d(planes)) for d in dilations])
        self.conv_classes = Conv3d(planes, num_classes, 3, padding=1)

    def forward(self, x2d: torch.Tensor) -> torch.Tensor:
        """[B, Z, H, W] -> [B, K, Z, H, W] (contiguous)."""
        x = x2d.unsqueeze(1)
        # inference only: the oneDNN backward (common._OneDNNSameConv3d) is written for NCDHW
        cl = onednn_ok(x) and not torch.is_grad_enabled()
        if cl:  # oneDNN's 3D convs on 8 channels are 1.6 to 2.7x faster on NDHWC (common.Conv3d)
            x = channels_last_3d(x.contiguous())
            if not self.training and _FUSED_CONV:
                return ncdhw(self._fused_eval(x))
        x = torch.relu_(self.conv0(x))
        y = self.branches[0](x)
        for b in self.branches[1:]:  # = sum(...) without its leading 0 + and its copies
            y = y.add_(b(x))
        out = self.conv_classes(torch.relu_(y.add_(x)))
        # back to NCDHW: the post-processing reduces over the outer (class) axis
        return ncdhw(out) if cl else out

    def _fused_eval(self, x: torch.Tensor) -> torch.Tensor:
        """forward's head in eval mode on oneDNN: BatchNorms folded into the convs, ReLUs and
        the branch sum fused into them (each fused op is exact; the folding rounds the weights
        once more). Why: the 3^3 convs are at the kernel's speed, so what is left to cut is the
        separate BN / ReLU / add passes and their fresh 8 MB outputs (page faults)."""
        pw, acc = torch.ops.mkldnn._convolution_pointwise, torch.ops.mkldnn._convolution_pointwise_.binary

        def conv(c, inp, bn=None, relu=False, into=None):
            w, b = (c.weight, c.bias) if bn is None else fold_bn(c.weight, c.bias, bn)
            if w.shape[1] == 1:
                w = channels_last_3d(w)  # a 1-channel input alone reads as NCDHW to oneDNN
            args = (inp, w, b, list(c.padding), list(c.stride), list(c.dilation), c.groups)
            if into is not None:
                return acc(into, *args, "add", 1.0, "relu" if relu else None, [], "")
            return pw(*args, "relu" if relu else "none", [], "")

        x = conv(self.conv0, x, relu=True)
        y = None
        for c1, bn1, _, c2, bn2 in self.branches:
            h = conv(c1, x, bn1, relu=True)
            y = conv(c2, h, bn2) if y is None else conv(c2, h, bn2, into=y)
        return conv(self.conv_classes, torch.relu_(y.add_(x)))


class _BEVNet(SSCModel):
    separable = False
    attention = False
    heads_all_scales = True

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        X, Y, Z = cfg.sizes
        f, K = Z, cfg.num_classes
        f15, f2, f25, f8, f4, f2_ = int(f * 1.5), 2 * f, int(f * 2.5), f // 8, f // 4, f // 2
        s = self.separable
        self.enc1 = _enc_block(f, f, s, False)
        self.enc2 = _enc_block(f, f15, s, True)
        self.enc3 = _enc_block(f15, f2, s, True)
        self.enc4 = _enc_block(f2, f25, s, True)
        self.cca = CrissCrossAttention(f25) if self.attention else None
        self.conv_out_1_8 = nn.Conv2d(f25, f8, 3, padding=1)
        self.deconv_1_8__1_2 = nn.ConvTranspose2d(f8, f8, 4, stride=4)
        self.deconv_1_8__1_1 = nn.ConvTranspose2d(f8, f8, 8, stride=8)
        self.deconv1_8 = nn.ConvTranspose2d(f8, f8, 6, stride=2, padding=2)
        self.conv1_4 = nn.Conv2d(f2 + f8, f2, 3, padding=1)
        self.conv_out_1_4 = nn.Conv2d(f2, f4, 3, padding=1)
        self.deconv_1_4__1_1 = nn.ConvTranspose2d(f4, f4, 4, stride=4)
        self.deconv1_4 = nn.ConvTranspose2d(f4, f4, 6, stride=2, padding=2)
        self.conv1_2 = nn.Conv2d(f15 + f4 + f8, f15, 3, padding=1)
        self.conv_out_1_2 = nn.Conv2d(f15, f2_, 3, padding=1)
        self.deconv1_2 = nn.ConvTranspose2d(f2_, f2_, 6, stride=2, padding=2)
        self.conv1_1 = nn.Conv2d(f8 + f4 + f2_ + f, f, 3, padding=1)
        if self.attention:
            self.att_1_4 = ChannelTokenAttention((X // 4) * (Y // 4), f8)
            self.att_1_2 = ChannelTokenAttention((X // 2) * (Y // 2), f4)
        self.head_1_1 = SegmentationHead(8, K)
        if self.heads_all_scales:
            self.head_1_2 = SegmentationHead(8, K)
            self.head_1_4 = SegmentationHead(8, K)
            self.head_1_8 = SegmentationHead(8, K)
        self.register_buffer("sc_weight", class_weights(cfg.sc_class_freq, K, cfg.class_weighting), persistent=False)

    def unused_parameter_names(self) -> set[str]:
        return {n for n, _ in self.named_parameters() if ".fc_i." in n}

    def aux_prefixes(self) -> tuple[str, ...]:
        return ("head_1_2.", "head_1_4.", "head_1_8.")

    @staticmethod
    def _to_xyz(x: torch.Tensor) -> torch.Tensor:
        return x.permute(0, 1, 3, 4, 2)  # [B, K, Z, X, Y] -> [B, K, X, Y, Z]

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, object]:
        x = batch["occupancy"].float().permute(0, 3, 1, 2)  # [B, Z, X, Y]
        e1 = self.enc1(x)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        e4 = self.enc4(e3)
        if self.cca is not None:
            e4 = self.cca(e4)
        o8 = self.conv_out_1_8(e4)
        d = self.deconv1_8(o8)
        if self.attention:
            d = self.att_1_4(d)
        o4 = self.conv_out_1_4(self.conv1_4(torch.cat([d, e3], 1)))
        d = self.deconv1_4(o4)
        if self.attention:
            d = self.att_1_2(d)
        o2 = self.conv_out_1_2(self.conv1_2(torch.cat([d, e2, self.deconv_1_8__1_2(o8)], 1)))
        o1 = self.conv1_1(torch.cat([self.deconv1_2(o2), e1, self.deconv_1_4__1_1(o4),
                                     self.deconv_1_8__1_1(o8)], 1))
        out = {"logits": self._to_xyz(self.head_1_1(o1))}
        if self.heads_all_scales and self.training:
            out["logits_1_2"] = self._to_xyz(self.head_1_2(o2))
            out["logits_1_4"] = self._to_xyz(self.head_1_4(o4))
            out["logits_1_8"] = self._to_xyz(self.head_1_8(o8))
        return out

    def loss(self, outputs: dict, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Class-weighted CE (1/ln f), ignore 255; LMSCNet averages it over its four scales."""
        parts = {"ce_1_1": F.cross_entropy(outputs["logits"], batch["label"].long(), weight=self.sc_weight,
                                           ignore_index=255)}
        for s in ("1_2", "1_4", "1_8"):
            if f"logits_{s}" in outputs and f"label_{s}" in batch:
                parts[f"ce_{s}"] = F.cross_entropy(outputs[f"logits_{s}"], batch[f"label_{s}"].long(),
                                                   weight=self.sc_weight, ignore_index=255)
        total = sum(parts.values()) / len(parts)
        return total, {k: float(v.detach()) for k, v in parts.items()} | {"total": float(total.detach())}


class SCONet(_BEVNet):
    model_name = "sconet"
    separable = True
    attention = True
    heads_all_scales = False


class LMSCNet(_BEVNet):
    model_name = "lmscnet"
