"""Small building blocks shared by the models: 2D/3D conv blocks, voxel-set helpers."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..ops.scatter import scatter_max, scatter_mean


def channels_last_3d(x: torch.Tensor) -> torch.Tensor:
    """x [N, C, D, H, W] in channels_last_3d memory order (a view when C == 1)."""
    if x.shape[1] == 1 and x.is_contiguous():
        # C == 1 strides are ambiguous and torch keeps them NCDHW; these say NDHWC to oneDNN
        N, C, D, H, W = x.shape
        return x.as_strided(x.shape, (D * H * W, 1, H * W, W, 1))
    return x.contiguous(memory_format=torch.channels_last_3d)


def ncdhw(x: torch.Tensor) -> torch.Tensor:
    """Contiguous (NCDHW) copy of a channels_last_3d x [N, C, D, H, W]: one 2D transpose per
    sample, ~5x faster than the 5D permuted copy of .contiguous() on the CPU."""
    N, C = x.shape[:2]
    rows = x.permute(0, 2, 3, 4, 1).reshape(N, -1, C)  # a view
    out = torch.empty(x.shape, dtype=x.dtype, device=x.device)
    for n in range(N):
        out[n].view(C, -1).copy_(rows[n].t())
    return out


def is_channels_last_3d(x: torch.Tensor) -> bool:
    return x.dim() == 5 and x.stride(1) == 1 and x.is_contiguous(memory_format=torch.channels_last_3d)


def onednn_ok(x: torch.Tensor) -> bool:
    return (x.device.type == "cpu" and x.dtype == torch.float32 and x.dim() == 5
            and torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled)


def fold_bn(weight: torch.Tensor, bias: torch.Tensor | None, bn: nn.modules.batchnorm._BatchNorm):
    """(weight, bias) of conv -> eval-mode bn as one conv (running statistics)."""
    invstd = 1 / torch.sqrt(bn.running_var + bn.eps)  # as BatchNorm computes it
    alpha = bn.weight * invstd if bn.affine else invstd
    shift = (bn.bias if bn.affine else 0.0) - bn.running_mean * alpha
    w = weight * alpha.view(-1, *([1] * (weight.dim() - 1)))
    return w, shift if bias is None else torch.addcmul(shift, bias, alpha)


class _OneDNNSameConv3d(torch.autograd.Function):
    """Stride-1, 'same'-padded 3D conv whose forward and backward all run on oneDNN.

    Why: autograd's convolution_backward re-selects a backend with the forward's heuristic and,
    for thin maps, lands on slow_conv3d / slow_conv_dilated3d: 10 to 20x the forward time (an
    8 -> 8 channel 3^3 conv on 16 x 128 x 128 at batch 1: forward 35 ms, backward 690 ms).
    Both gradients are themselves stride-1 convolutions:
      grad_input  = conv(grad_out, W transposed (in <-> out) and flipped, same padding),
      grad_weight = conv(input with batch <-> channel swapped, kernel = grad_out likewise,
                         padding p, stride = dilation), transposed back;
    about 5x faster at batch 1, 1.3x at batch 2 (tested against autograd's gradients)."""

    @staticmethod
    def forward(ctx, x, weight, bias, padding, dilation):
        ctx.save_for_backward(x, weight)
        ctx.padding, ctx.dilation, ctx.has_bias = padding, dilation, bias is not None
        return torch.mkldnn_convolution(x, weight, bias, padding, (1, 1, 1), dilation, 1)

    @staticmethod
    def backward(ctx, go):
        x, weight = ctx.saved_tensors
        p, d = ctx.padding, ctx.dilation
        go = go.contiguous()
        gx = gw = gb = None
        if ctx.needs_input_grad[0]:
            wt = weight.transpose(0, 1).flip(2, 3, 4).contiguous()
            gx = torch.mkldnn_convolution(go, wt, None, p, (1, 1, 1), d, 1)
        if ctx.needs_input_grad[1]:
            gw = torch.mkldnn_convolution(x.transpose(0, 1).contiguous(), go.transpose(0, 1).contiguous(),
                                          None, p, d, (1, 1, 1), 1).transpose(0, 1)
        if ctx.has_bias and ctx.needs_input_grad[2]:
            gb = go.sum(dim=(0, 2, 3, 4))
        return gx, gw, gb, None, None


class Conv3d(nn.Conv3d):
    """nn.Conv3d whose k > 1 convs go straight to oneDNN on the CPU.

    Why: at batch 1 PyTorch's backend heuristic sends maps with few channels (N*C*D*H <= 20480)
    to its native slow_conv3d, 4 to 7x slower than oneDNN (the SCONet head's 8-channel 3^3 conv
    on 16x128x128: 230 ms -> 35 ms; Geo block_1: 9 -> 2 ms). 1x1x1 convs stay native (faster
    there), as do all Conv2d (measured: no gain). Stride-1 'same' convs also take their
    gradients from oneDNN (_OneDNNSameConv3d); others keep autograd's backward. Same
    parameters and state_dict as nn.Conv3d; results equal up to float summation order.
    A channels_last_3d input gives a channels_last_3d output (oneDNN's brgemm kernels: 1.6x
    faster for 8 channels, 2.7x for 8 -> 20, and no reorder of the output)."""

    def _conv_forward(self, x, weight, bias):
        if (self.padding_mode == "zeros" and not isinstance(self.padding, str)
                and max(self.kernel_size) > 1 and onednn_ok(x)):
            if weight.shape[1] == 1 and is_channels_last_3d(x):
                weight = channels_last_3d(weight)  # a 1-channel input alone reads as NCDHW to oneDNN
            same = (self.groups == 1 and all(s == 1 for s in self.stride) and all(
                2 * p == d * (k - 1) for p, d, k in zip(self.padding, self.dilation, self.kernel_size)))
            if same and torch.is_grad_enabled() and (x.requires_grad or weight.requires_grad):
                return _OneDNNSameConv3d.apply(x, weight, bias, self.padding, self.dilation)
            return torch.mkldnn_convolution(x, weight, bias, self.padding, self.stride, self.dilation, self.groups)
        return super()._conv_forward(x, weight, bias)


class Pointwise2d(nn.Conv2d):
    """1x1 nn.Conv2d computed as one (batched) matrix product.

    Why: PyTorch's CPU 1x1 conv path is ~2x slower than the GEMM it amounts to (the nav head,
    8 -> 320 channels on 128 x 128: 14 ms -> 7 ms with 2 threads). Same parameters and
    state_dict as nn.Conv2d(cin, cout, 1)."""

    def __init__(self, cin: int, cout: int, bias: bool = True):
        super().__init__(cin, cout, 1, bias=bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        w = self.weight.view(self.out_channels, C)
        if _channels_last_2d(x):
            # channels-last maps: [B*H*W, C] rows, the output stays channels-last
            y = F.linear(x.permute(0, 2, 3, 1), w, self.bias)
            return y.permute(0, 3, 1, 2)
        return self.forward_nchw(x)

    def forward_nchw(self, x: torch.Tensor) -> torch.Tensor:
        """The same map, always returned contiguous NCHW. A channels-last x is read as the
        GEMM's transposed operand: no NCHW copy of it (bit-identical products, ~30 % faster
        for the OccRWKV heads)."""
        B, C, H, W = x.shape
        w = self.weight.view(self.out_channels, C)
        if _channels_last_2d(x):
            src = x.permute(0, 2, 3, 1).reshape(B, H * W, C).transpose(1, 2)  # a view
        else:
            src = x.reshape(B, C, H * W)
        if self.bias is None:
            y = torch.matmul(w, src)
        else:
            y = torch.baddbmm(self.bias.view(1, -1, 1), w.expand(B, -1, -1), src)
        return y.view(B, self.out_channels, H, W)


def _channels_last_2d(x: torch.Tensor) -> bool:
    return not x.is_contiguous() and x.is_contiguous(memory_format=torch.channels_last)


def double_conv(cin: int, cout: int) -> nn.Sequential:
    """(Conv2d 3x3 + BN + LeakyReLU) x 2, the SSC-RS/OccRWKV U-Net unit (biases kept, as coded)."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.LeakyReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.LeakyReLU(inplace=True),
    )


class ResBlock3d(nn.Module):
    """Completion-branch residual block, no BN: relu(a + conv(relu(a))) with a = conv(x)."""

    def __init__(self, cin: int, cout: int, dilation: int = 1):
        super().__init__()
        self.conv1 = Conv3d(cin, cout, 3, padding=dilation, dilation=dilation)
        self.conv2 = Conv3d(cout, cout, 3, padding=dilation, dilation=dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.conv1(x)
        return torch.relu(a + self.conv2(torch.relu(a)))


def voxel_keys(coords: torch.Tensor, shape: tuple[int, int, int]) -> torch.Tensor:
    """Linear key of (b, x, y, z) coords in a grid of `shape` (x, y, z)."""
    X, Y, Z = shape
    c = coords.long()
    return ((c[:, 0] * X + c[:, 1]) * Y + c[:, 2]) * Z + c[:, 3]


def unique_coords(coords: torch.Tensor, shape: tuple[int, int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Unique (b, x, y, z) rows (sorted by key) and the inverse index of every input row."""
    keys = voxel_keys(coords, shape)
    uk, inv = torch.unique(keys, sorted=True, return_inverse=True)
    X, Y, Z = shape
    out = torch.stack([uk // (X * Y * Z), (uk // (Y * Z)) % X, (uk // Z) % Y, uk % Z], dim=1)
    return out, inv


def seg_max(src: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    """Max of rows of `src` [N, C] per segment `index` [N] -> [n, C]; empty segments give 0."""
    return scatter_max(src, index, n)


def seg_mean(src: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    return scatter_mean(src, index, n)


def bev_max(feats: torch.Tensor, coords: torch.Tensor, batch_size: int, hw: tuple[int, int]) -> torch.Tensor:
    """Max over z of voxel features -> dense BEV map [B, C, H=Y, W=X] (0 where no voxel)."""
    H, W = hw
    c = coords.long()
    idx = (c[:, 0] * H + c[:, 2]) * W + c[:, 1]
    dense = seg_max(feats, idx, batch_size * H * W)
    return dense.view(batch_size, H, W, -1).permute(0, 3, 1, 2).contiguous()


def majority_label(labels: torch.Tensor, index: torch.Tensor, n: int, num_classes: int = 20) -> torch.Tensor:
    """Most frequent label per segment (ties -> lowest id)."""
    counts = torch.zeros(n * num_classes, dtype=torch.long, device=labels.device)
    counts.index_add_(0, index * num_classes + labels.long().clamp(0, num_classes - 1),
                      torch.ones_like(index))
    return counts.view(n, num_classes).argmax(dim=1)


def count_params(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
