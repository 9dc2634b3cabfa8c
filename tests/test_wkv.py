"""bi_wkv against the O(T^2) formula evaluated directly in float64."""

import math

import pytest
import torch

import occrwkv.ops.wkv as wkv
from occrwkv.ops.wkv import (BLOCKED_MIN_NUMEL, DIRECT_LIMIT, bi_wkv, bi_wkv_blocked, bi_wkv_direct,
                             bi_wkv_logspace, position_factors)


def reference(w, u, k, v, rows=None):
    """wkv_t = (sum_{i!=t} e^{-(|t-i|-1)w + k_i} v_i + e^{u+k_t} v_t) / (same without v), float64,
    row block by row block (rows = tokens t per block) to bound memory."""
    w, u, k, v = (x.double() for x in (w, u, k, v))
    B, T, C = k.shape
    rows = rows or T
    i = torch.arange(T, dtype=torch.float64)
    out = torch.empty(B, T, C, dtype=torch.float64)
    for t0 in range(0, T, rows):
        t = i[t0:t0 + rows]
        d = (t[:, None] - i[None, :]).abs()                                  # [r, T]
        ex = -(d - 1)[None, :, :, None] * w + k[:, None, :, :]               # [B, r, T, C]
        own = (t[:, None] == i[None, :])[None, :, :, None]
        ex = torch.where(own, (u + k)[:, None, :, :].expand_as(ex), ex)
        p = torch.exp(ex - ex.amax(dim=2, keepdim=True))
        out[:, t0:t0 + rows] = (p * v[:, None]).sum(2) / p.sum(2)
    return out


def make(T, C, wT, k_scale, seed, B=2, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    n = max(T, 1)
    w = (torch.rand(C, generator=g, dtype=torch.float64) * 2 - 1) * wT / n
    w[0], w[-1] = wT / n, -wT / n                   # the extremes, both signs
    u = torch.randn(C, generator=g, dtype=torch.float64) * 2
    k = (torch.rand(B, T, C, generator=g, dtype=torch.float64) * 2 - 1) * k_scale
    v = torch.randn(B, T, C, generator=g, dtype=torch.float64)
    return tuple(x.to(dtype) for x in (w, u, k, v))


@pytest.mark.parametrize("T", [1, 2, 3, 1000])
@pytest.mark.parametrize("wT", [1.0, 5.0, 30.0])
@pytest.mark.parametrize("k_scale", [1.0, 50.0])
def test_matches_reference_float64(T, wT, k_scale):
    w, u, k, v = make(T, 4, wT, k_scale, seed=T + int(wT) + int(k_scale), B=1 if T > 100 else 2)
    ref = reference(w, u, k, v, rows=250)
    out = bi_wkv(w, u, k, v)
    assert out.shape == k.shape and out.dtype == torch.float64
    assert torch.allclose(out, ref, atol=1e-10, rtol=0), (out - ref).abs().max()


@pytest.mark.parametrize("T", [1, 2, 3, 1000])
@pytest.mark.parametrize("wT", [5.0, 30.0])
def test_matches_reference_float32(T, wT):
    w, u, k, v = make(T, 4, wT, 50.0, seed=7 + T, B=1, dtype=torch.float32)
    ref = reference(w, u, k, v, rows=250)          # exact formula on the float32-rounded inputs
    out = bi_wkv(w, u, k, v)
    assert out.dtype == torch.float32 and torch.isfinite(out).all()
    assert (out.double() - ref).abs().max() < 2e-5


def test_self_term_and_t1():
    # T = 1: no other tokens, wkv = v regardless of w, u, k
    w, u, k, v = make(1, 3, 3.0, 50.0, seed=1)
    assert torch.allclose(bi_wkv(w, u, k, v), v, atol=1e-14)
    # T = 2 by hand: wkv_0 = (e^{k1} v1 + e^{u+k0} v0) / (e^{k1} + e^{u+k0}) (|t-i|-1 = 0)
    w, u, k, v = make(2, 3, 3.0, 2.0, seed=2)
    a, s = torch.exp(k[:, 1]), torch.exp(u + k[:, 0])
    assert torch.allclose(bi_wkv(w, u, k, v)[:, 0], (a * v[:, 1] + s * v[:, 0]) / (a + s), atol=1e-14)


def reference_rows(w, u, k, v, t):
    """The exact formula at the tokens t only (each needs all T tokens: O(len(t) T C))."""
    w, u, k, v = (x.double() for x in (w, u, k, v))
    i = torch.arange(k.shape[1], dtype=torch.float64)
    tt = t.double()
    ex = -((tt[:, None] - i[None, :]).abs() - 1)[None, :, :, None] * w + k[:, None]
    own = (tt[:, None] == i[None, :])[None, :, :, None]
    ex = torch.where(own, (u + k)[:, None].expand_as(ex), ex)
    p = torch.exp(ex - ex.amax(2, keepdim=True))
    return (p * v[:, None]).sum(2) / p.sum(2)


def test_long_sequence_float32():
    T, C = 16384, 4
    w, u, k, v = make(T, C, 30.0, 50.0, seed=3, B=1, dtype=torch.float32)
    out = bi_wkv(w, u, k, v)
    assert torch.isfinite(out).all()
    g = torch.Generator().manual_seed(0)
    t = torch.cat([torch.arange(64), torch.arange(T - 64, T), torch.randint(0, T, (128,), generator=g)])
    ref = reference_rows(w, u, k, v, t)
    assert (out[:, t].double() - ref).abs().max() < 2e-5


def test_log_space_path_beyond_direct_limit():
    # |T w| = 100 exceeds the float32 direct limit: bi_wkv must switch paths and stay exact
    T = 300
    w, u, k, v = make(T, 4, 100.0, 20.0, seed=4, B=1, dtype=torch.float32)
    assert float(w.abs().max()) * (T - 1) > DIRECT_LIMIT[torch.float32]
    ref = reference(w, u, k, v)
    out = bi_wkv(w, u, k, v)
    assert torch.isfinite(out).all()
    assert (out.double() - ref).abs().max() < 5e-5
    w, u, k, v = make(T, 4, 30.0, 20.0, seed=5, B=1)
    assert torch.allclose(bi_wkv_logspace(w, u, k, v), reference(w, u, k, v), atol=1e-10, rtol=0)


@pytest.mark.parametrize("fn", [bi_wkv, bi_wkv_direct, bi_wkv_logspace])
@pytest.mark.parametrize("T", [1, 2, 6])
def test_gradcheck(fn, T):
    w, u, k, v = make(T, 3, 4.0, 5.0, seed=10 + T)
    args = tuple(x.clone().requires_grad_() for x in (w, u, k, v))
    assert torch.autograd.gradcheck(fn, args, eps=1e-6, atol=1e-6)


def test_gradients_match_reference_autograd():
    w, u, k, v = make(50, 4, 30.0, 30.0, seed=11, B=1)
    gout = torch.randn(k.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    grads = []
    for fn in (bi_wkv, reference):
        args = [x.clone().requires_grad_() for x in (w, u, k, v)]
        (fn(*args) * gout).sum().backward()
        grads.append([a.grad for a in args])
    for a, b in zip(*grads):
        assert torch.allclose(a, b, atol=1e-9, rtol=1e-7)


def test_half_input_returns_half_and_bad_shapes_raise():
    w, u, k, v = make(16, 4, 3.0, 2.0, seed=12, dtype=torch.float32)
    out = bi_wkv(w, u, k.bfloat16(), v.bfloat16())
    assert out.dtype == torch.bfloat16
    with pytest.raises(ValueError):
        bi_wkv(w, u, k[:, :, :3], v)
    with pytest.raises(ValueError):
        bi_wkv(w[:3], u, k, v)


def test_cost_is_linear_in_T():
    # O(T) memory: a 65536-token sequence (T^2 would be 17 GB in float32) runs and is finite
    w, u, k, v = make(65536, 16, 5.0, 5.0, seed=13, B=1, dtype=torch.float32)
    out = bi_wkv(w, u, k, v)
    assert torch.isfinite(out).all() and not math.isnan(float(out.sum()))


# Blocked path: blocks of `block` tokens; blocks that are a multiple of the chunk take the matmul
# scan, the others (T < block, the last block when block does not divide T) the cumsum one.
@pytest.mark.parametrize("T,block,B", [
    (1, 64, 1), (1, 64, 3),      # one token
    (40, 64, 2),                 # T < block, not a chunk multiple
    (64, 64, 1),                 # exactly one block
    (100, 32, 3),                # T not a multiple of block, B > 1
    (257, 64, 2),                # ragged last block of 1 token
    (1000, 96, 1),               # blocks of 3 chunks, ragged last
    (1000, 40, 2),               # block not a chunk multiple: cumsum scan everywhere
])
def test_blocked_matches_unblocked_float32(T, block, B):
    w, u, k, v = make(T, 6, 30.0, 50.0, seed=20 + T + block, B=B, dtype=torch.float32)
    out = bi_wkv_blocked(w, u, k, v, block=block)
    ref = bi_wkv_direct(w, u, k, v)
    assert out.shape == k.shape and out.dtype == torch.float32
    assert (out - ref).abs().max() < 2e-6
    assert (out.double() - reference(w, u, k, v, rows=250)).abs().max() < 2e-5


@pytest.mark.parametrize("T,block", [(1, 8), (3, 8), (100, 32), (1000, 64), (1000, 128)])
@pytest.mark.parametrize("wT", [1.0, 30.0])
def test_blocked_matches_reference_float64(T, block, wT):
    w, u, k, v = make(T, 4, wT, 50.0, seed=30 + T, B=2)
    out = bi_wkv_blocked(w, u, k, v, block=block)
    assert torch.allclose(out, reference(w, u, k, v, rows=250), atol=1e-10, rtol=0)


def test_blocked_long_sequence_float32():
    T = 16384                                   # 8 default blocks
    w, u, k, v = make(T, 4, 30.0, 50.0, seed=3, B=1, dtype=torch.float32)
    out = bi_wkv_blocked(w, u, k, v)
    g = torch.Generator().manual_seed(0)
    t = torch.cat([torch.arange(64), torch.arange(T - 64, T), torch.randint(0, T, (128,), generator=g),
                   torch.arange(wkv.BLOCK_T - 2, wkv.BLOCK_T + 2)])      # across a block edge
    assert (out[:, t].double() - reference_rows(w, u, k, v, t)).abs().max() < 2e-5
    assert (out - bi_wkv_direct(w, u, k, v)).abs().max() < 2e-6
    assert torch.equal(out, bi_wkv_blocked(w, u, k, v, factors=position_factors(w, T)))


def test_bi_wkv_takes_blocked_path_on_large_inputs(monkeypatch):
    calls = []
    monkeypatch.setattr(wkv, "bi_wkv_blocked", lambda *a: calls.append("blocked") or bi_wkv_blocked(*a))
    monkeypatch.setattr(wkv, "bi_wkv_direct", lambda *a: calls.append("direct") or bi_wkv_direct(*a))
    for T in (BLOCKED_MIN_NUMEL // 4 - 1, BLOCKED_MIN_NUMEL // 4):
        w, u, k, v = make(T, 4, 5.0, 5.0, seed=14, B=1, dtype=torch.float32)
        wkv.bi_wkv(w, u, k, v)
    assert calls == ["direct", "blocked"]


@pytest.mark.parametrize("T,block,chunk", [(1, 4, 2), (6, 4, 2), (10, 8, 4), (12, 4, 4)])
def test_blocked_gradcheck(T, block, chunk, monkeypatch):
    monkeypatch.setattr(wkv, "_CHUNK", chunk)   # small chunks reach the matmul scan at tiny T
    w, u, k, v = make(T, 3, 4.0, 5.0, seed=40 + T)
    args = tuple(x.clone().requires_grad_() for x in (w, u, k, v))
    assert torch.autograd.gradcheck(lambda *a: bi_wkv_blocked(*a, block=block), args, eps=1e-6, atol=1e-6)


def test_blocked_gradients_match_reference_autograd(monkeypatch):
    monkeypatch.setattr(wkv, "_CHUNK", 8)
    w, u, k, v = make(50, 4, 30.0, 30.0, seed=11, B=2)
    gout = torch.randn(k.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    grads = []
    for fn in (lambda *a: bi_wkv_blocked(*a, block=16), reference):
        args = [x.clone().requires_grad_() for x in (w, u, k, v)]
        (fn(*args) * gout).sum().backward()
        grads.append([a.grad for a in args])
    for a, b in zip(*grads):
        assert torch.allclose(a, b, atol=1e-9, rtol=1e-7)


def test_blocked_gradients_float32_match_unblocked():
    w, u, k, v = make(5000, 8, 30.0, 20.0, seed=15, B=2, dtype=torch.float32)
    gout = torch.randn(k.shape, generator=torch.Generator().manual_seed(1))
    grads = []
    for fn in (bi_wkv_blocked, bi_wkv_direct):
        args = [x.clone().requires_grad_() for x in (w, u, k, v)]
        (fn(*args) * gout).sum().backward()
        grads.append([a.grad for a in args])
    for a, b in zip(*grads):
        assert (a - b).abs().max() <= 1e-4 * b.abs().max()


def test_blocked_bad_block_raises():
    w, u, k, v = make(8, 2, 1.0, 1.0, seed=16, dtype=torch.float32)
    with pytest.raises(ValueError):
        bi_wkv_blocked(w, u, k, v, block=0)
