"""Vision-RWKV blocks: Q-Shift directions, parameter counts, init, token order, the /T scaling."""

import math

import pytest
import torch

from occrwkv.models.vrwkv import BEVRWKV, ChannelMix, SpatialMix, VRWKVBlock, q_shift


def test_q_shift_moves_each_quarter_its_way():
    B, H, W, C = 2, 3, 4, 8                       # quarters of 2 channels
    x = torch.randn(B, H * W, C)
    out = q_shift(x, (H, W)).view(B, H, W, C)
    xs = x.view(B, H, W, C)
    zero = torch.zeros(B, 2)
    for h in range(H):
        for w in range(W):
            left = xs[:, h, w - 1, 0:2] if w >= 1 else zero
            right = xs[:, h, w + 1, 2:4] if w + 1 < W else zero
            above = xs[:, h - 1, w, 4:6] if h >= 1 else zero
            below = xs[:, h + 1, w, 6:8] if h + 1 < H else zero
            assert torch.equal(out[:, h, w, 0:2], left)
            assert torch.equal(out[:, h, w, 2:4], right)
            assert torch.equal(out[:, h, w, 4:6], above)
            assert torch.equal(out[:, h, w, 6:8], below)


def test_q_shift_leaves_extra_channels_and_checks_hw():
    x = torch.randn(1, 6, 10)                     # int(10/4) = 2 per quarter, channels 8, 9 unshifted
    out = q_shift(x, (2, 3))
    assert torch.equal(out[..., 8:], x[..., 8:])
    with pytest.raises(ValueError):
        q_shift(x, (2, 2))


@pytest.mark.parametrize("C,expected", [(64, 54_080), (128, 214_656), (256, 855_296), (512, 3_414_528)])
def test_block_parameter_count(C, expected):
    n = sum(p.numel() for p in VRWKVBlock(C).parameters())
    assert n == expected == 13 * C * C + 13 * C
    assert sum(p.numel() for p in VRWKVBlock(C, use_ln0=False).parameters()) == expected - 2 * C


def test_fancy_init_layer0():
    C = 16
    att, ffn = SpatialMix(C), ChannelMix(C)
    h = torch.arange(C, dtype=torch.float64)
    assert torch.allclose(att.spatial_decay.double(), -5 + 8 * (h / (C - 1)) ** 0.7, atol=1e-6)
    assert att.spatial_decay[0].item() == pytest.approx(-5) and att.spatial_decay[-1].item() == pytest.approx(3)
    zig = torch.tensor([0.0, 0.5, -0.5] * 6)[:C]
    assert torch.allclose(att.spatial_first, math.log(0.3) + zig, atol=1e-6)
    assert torch.allclose(att.spatial_mix_k.flatten().double(), h / C, atol=1e-7)
    assert torch.allclose(att.spatial_mix_v.flatten().double(), h / C, atol=1e-7)
    assert torch.allclose(att.spatial_mix_r.flatten().double(), (h / C).sqrt(), atol=1e-7)
    assert torch.allclose(ffn.spatial_mix_k.flatten().double(), h / C, atol=1e-7)
    deep = SpatialMix(C, layer_id=17, n_layer=18)     # r01 = 1: exponent 2.0, mu_v offset 0.3
    assert torch.allclose(deep.spatial_decay.double(), -5 + 8 * (h / (C - 1)) ** 2.0, atol=1e-6)
    assert torch.allclose(deep.spatial_mix_v.flatten().double(), (h / C) ** (1 / 18) + 0.3, atol=1e-6)


def _wkv_reference(w, u, k, v):
    T = k.shape[1]
    i = torch.arange(T, dtype=torch.float64)
    d = (i[:, None] - i[None, :]).abs()
    ex = -(d - 1)[None, :, :, None] * w + k[:, None]
    ex = torch.where(torch.eye(T, dtype=torch.bool)[None, :, :, None], (u + k)[:, None].expand_as(ex), ex)
    p = torch.exp(ex - ex.amax(2, keepdim=True))
    return (p * v[:, None]).sum(2) / p.sum(2)


def test_spatial_mix_divides_decay_by_T():
    torch.manual_seed(0)
    C, H, W = 8, 3, 5
    att = SpatialMix(C).double()
    x = torch.randn(2, H * W, C, dtype=torch.float64)
    xx = q_shift(x, (H, W))
    mk, mv, mr = att.spatial_mix_k, att.spatial_mix_v, att.spatial_mix_r
    k = att.key(x * mk + xx * (1 - mk))
    v = att.value(x * mv + xx * (1 - mv))
    r = torch.sigmoid(att.receptance(x * mr + xx * (1 - mr)))
    T = H * W
    expected = att.output(r * _wkv_reference(att.spatial_decay / T, att.spatial_first / T, k, v))
    assert torch.allclose(att(x, (H, W)), expected, atol=1e-10)


def test_block_ln0_quirk_and_shapes():
    torch.manual_seed(0)
    blk = VRWKVBlock(16)
    x = torch.randn(2, 12, 16) * 100 + 50
    y = blk(x, (3, 4))
    assert y.shape == x.shape and torch.isfinite(y).all()
    # with ln0 the output does not depend on the input's scale/offset per token
    assert torch.allclose(blk(x * 3 + 1, (3, 4)), y, atol=1e-3)
    plain = VRWKVBlock(16, use_ln0=False)
    assert not torch.allclose(plain(x * 3 + 1, (3, 4)), plain(x, (3, 4)), atol=1e-1)


def test_bev_rwkv_token_order_and_grad():
    torch.manual_seed(0)
    m = BEVRWKV(8)
    x = torch.randn(2, 8, 3, 5, requires_grad=True)
    y = m(x)
    assert y.shape == x.shape
    tokens = x.permute(0, 2, 3, 1).reshape(2, 15, 8)          # token = h * W + w
    manual = m.block(tokens, (3, 5)).reshape(2, 3, 5, 8).permute(0, 3, 1, 2)
    assert torch.allclose(y, manual, atol=1e-6)
    y.square().sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0
    assert all(p.grad is not None for p in m.parameters())


def test_cached_positional_tables_follow_the_decay_and_skip_training():
    torch.manual_seed(0)
    mix = SpatialMix(8)
    x = torch.randn(2, 12, 8)
    with torch.no_grad():
        first = mix(x, (3, 4))
        assert mix._factors is not None
        mix.spatial_decay.add_(0.7)               # an optimiser step: version bump
        changed = mix(x, (3, 4))
    mix._factors_key = mix._factors = None
    with torch.no_grad():
        fresh = mix(x, (3, 4))
    assert not torch.allclose(first, changed) and torch.allclose(changed, fresh, atol=1e-6)
    mix._factors_key = mix._factors = None
    y = mix(x, (3, 4))                            # grad mode: no cache, decay gets a gradient
    y.sum().backward()
    assert mix._factors is None and mix.spatial_decay.grad is not None
