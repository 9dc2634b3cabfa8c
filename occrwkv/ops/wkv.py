"""Bidirectional WKV (Vision-RWKV's "Bi-WKV") in pure PyTorch, O(T) time and memory.

Formula (per batch b and channel c; w, u one value per channel, shared over the batch;
tokens t, i = 0..T-1)::

    wkv_t = ( sum_{i != t} exp(-(|t-i| - 1) * w + k_i) * v_i  +  exp(u + k_t) * v_t )
          / ( sum_{i != t} exp(-(|t-i| - 1) * w + k_i)        +  exp(u + k_t)       )

``w`` and ``u`` are used exactly as given: Vision-RWKV / OccRWKV pass ``spatial_decay / T``
and ``spatial_first / T``.  ``w`` is neither exponentiated nor sign-constrained (a negative w
makes far tokens weigh *more*).

Design
------
Fast path (the notes' section 2.6 recipe), used while ``max|w| * (T-1)`` stays within
``DIRECT_LIMIT[dtype]``:

* shift by the per-(b, c) maximum of k (``e_i = exp(k_i - m)`` <= 1; the formula is invariant to
  the shift, so m is detached and the gradients stay exact);
* with centred positions ``p_i = i - (T-1)/2`` and ``f_i = exp(p_i w)``, ``g_i = 1/f_i``::

      past_t   = sum_{i<t} exp(-(t-1-i) w) x_i = exp(w) * g_t * ExclusiveCumsum(f * x)_t
      future_t = sum_{i>t} exp(-(i-t-1) w) x_i = exp(w) * f_t * ExclusiveRevCumsum(g * x)_t

  for x = e*v (numerator) and x = e (denominator).  Centring halves the exponent range, so
  every factor lies in [exp(-|Tw|/2), exp(|Tw|/2)].  Exclusive sums are made by shifting the
  input (no ``cumsum - x`` difference, which would cancel catastrophically).  The positional
  factors are computed in float64 and cast, so they carry one rounding each rather than an
  error proportional to |t w|.
* The dominant terms of each (positive) cumulative sum are exactly the dominant contributions
  to the output, so there is no cancellation in the denominators; the token holding max k keeps
  every denominator >= exp(-|Tw| - |u|) in shifted units (float32 safe for |Tw| <= ~40, any k
  range: tokens underflowing exp(k - m) are then negligible by > e^-40).
* Blocked (:func:`bi_wkv_blocked`, what :func:`bi_wkv` runs on CPU for all but small inputs):
  the same sums, m, f and g, taken BLOCK_T tokens at a time so that a block's
  [2, B, C, BLOCK_T] intermediates stay in cache (the unblocked path's [2, B, C, T] ones fall
  out of it at long T: t(64k)/t(4k) ~ 32-36 at C = 64, against ~16 blocked).  A first pass
  over the blocks, last to first, sums g * x over each; the main pass runs first to last
  carrying sum_{i<t0} f x into each block and taking sum_{i>=t1} g x from the first pass.
  Within a block the running sums are strictly triangular 0/1 matmuls over 32-token chunks
  plus cumsums of the chunk totals.  Every carry is a sum of the same positive (denominator)
  terms, so the guarantees above hold unchanged; only the order of the additions differs
  (float32 results agree with the unblocked path to ~1e-7).

Robust path, used beyond that limit (e.g. a learnt spatial_decay drifting far past the init
range [-5, 3]): the same sums in log space with ``torch.logcumsumexp``, numerators split into
the positive and negative parts of v.  Exact for any w and k, about 3-5x slower.

EPS: the CUDA kernel adds 1e-6 to its (max-shifted) denominator.  We add nothing: the
denominator is provably positive (see above) and the tests compare against the exact formula.
The kernel's own deviation from the formula (an extra exp(-w) at its 32-token chunk
boundaries, notes 2.1) is O(|w|) = O(|decay|/T), negligible for T >= 1024.

Inputs of half/bfloat16 are computed in float32 (as the CUDA kernel does) and cast back.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["bi_wkv", "bi_wkv_blocked", "bi_wkv_direct", "bi_wkv_logspace", "position_factors", "DIRECT_LIMIT",
           "BLOCK_T", "BLOCKED_MIN_NUMEL"]

# Largest max|w|*(T-1) for which the direct (cumsum) path is used, per compute dtype.
DIRECT_LIMIT = {torch.float32: 40.0, torch.float64: 600.0}
_NEG = -1.0e4


# Cumulative sums run along the last (contiguous) dim: torch's CPU cumsum is ~8x slower along
# a strided dim, so the work is done in [B, C, T] layout.
def _excl_cumsum(x: torch.Tensor) -> torch.Tensor:
    """sum_{i<t} x_i along the last dim (exact shift, no subtraction)."""
    return F.pad(torch.cumsum(x[..., :-1], dim=-1), (1, 0))


def _excl_rev_cumsum(x: torch.Tensor) -> torch.Tensor:
    """sum_{i>t} x_i along the last dim."""
    return F.pad(torch.flip(torch.cumsum(torch.flip(x[..., 1:], (-1,)), dim=-1), (-1,)), (0, 1))


def _check(w, u, k, v):
    if k.dim() != 3 or k.shape != v.shape:
        raise ValueError(f"k and v must be [B,T,C] of equal shape, got {tuple(k.shape)} and {tuple(v.shape)}")
    c = k.shape[2]
    if w.shape != (c,) or u.shape != (c,):
        raise ValueError(f"w and u must be [C={c}], got {tuple(w.shape)} and {tuple(u.shape)}")


_BLOCK = 256


def _position_factors(w: torch.Tensor, T: int) -> tuple[torch.Tensor, torch.Tensor]:
    """f[c, i] = exp(w_c * (i - (T-1)/2)) and g = 1/f, [C, T] in w's dtype.

    Split i = BLOCK*a + b so that f = exp(w (BLOCK a - centre)) * exp(w b): both small tables are
    evaluated in float64 and rounded once, so f carries ~2 roundings instead of the
    |w (i - centre)| * eps error of exponentiating a rounded float32 argument, at the cost of
    two tiny exp tables and one broadcast product instead of a [C, T] float64 exp.
    """
    n_a = -(-T // _BLOCK)
    bsz = min(_BLOCK, T)
    a = torch.arange(n_a, device=w.device, dtype=torch.float64) * bsz - (T - 1) / 2.0
    b = torch.arange(bsz, device=w.device, dtype=torch.float64)
    wa = w.to(torch.float64)[:, None] * a[None, :]          # [C, n_a]
    wb = w.to(torch.float64)[:, None] * b[None, :]          # [C, bsz]
    dt = w.dtype
    f = (torch.exp(wa).to(dt)[:, :, None] * torch.exp(wb).to(dt)[:, None, :]).reshape(w.shape[0], -1)[:, :T]
    g = (torch.exp(-wa).to(dt)[:, :, None] * torch.exp(-wb).to(dt)[:, None, :]).reshape(w.shape[0], -1)[:, :T]
    return f, g


def bi_wkv_direct(w: torch.Tensor, u: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                  factors: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """The cumsum recipe (module docstring); callers normally use :func:`bi_wkv`.
    `factors`: precomputed ``position_factors(w, T)``."""
    _check(w, u, k, v)
    T = k.shape[1]
    kt = k.transpose(1, 2).contiguous()                                        # [B,C,T]
    vt = v.transpose(1, 2).contiguous()
    m = kt.detach().amax(dim=2, keepdim=True)
    e = torch.exp(kt - m)                                         # <= 1
    f, g = factors if factors is not None else _position_factors(w, T)   # [C,T]
    # numerator (e*v) and denominator (e) sums stacked: every op below runs once for both
    x = torch.stack([e * vt, e])                                  # [2,B,C,T]
    past = _excl_cumsum(x * f)
    fut = _excl_rev_cumsum(x * g)
    self_w = torch.exp(u)[:, None] * e
    nd = torch.exp(w)[:, None] * (g * past + f * fut)
    num = nd[0] + self_w * vt
    den = nd[1] + self_w
    return (num / den).transpose(1, 2)


# Token block of the blocked path: small enough that a block's [2, B, C, BLOCK_T] intermediates
# (2 MiB each at B=1, C=64) stay in L2/L3, large enough that its ~15 parallel torch calls per
# block stay few (each is a thread synchronisation).  2048..8192 measured within ~10% of each
# other at C=64 (1 and 2 threads); 4096 was the best or tied.
BLOCK_T = 4096
# From this many elements of k on, bi_wkv takes the blocked path on CPU: below it the unblocked
# one's fewer torch calls (and its output left as a transposed view) win or tie, forward and
# backward (measured at C = 8..64, B = 1, 2; 2**16 was a tie).  Other devices keep the unblocked
# path: the blocked one was measured on CPU caches only.
BLOCKED_MIN_NUMEL = 2**17
# Within a block the running sums are taken over chunks of _CHUNK tokens by one matmul with a
# strictly triangular 0/1 matrix (vectorised, unlike torch's sequential CPU cumsum, and no flips
# for the reverse direction), then the chunk totals are scanned with cumsum.
_CHUNK = 32


def _past_scan(a: torch.Tensor, carry: torch.Tensor, upper: torch.Tensor):
    """(carry + sum_{i<t} a_i, carry + sum_i a_i) along the last dim; carry [..., 1]."""
    s, n = upper.shape[0], a.shape[-1]
    if n % s:
        c = torch.cumsum(torch.cat([carry, a], -1), -1)
        return c[..., :-1], c[..., -1:]
    ac = a.unflatten(-1, (n // s, s))
    y = ac @ upper                     # sum over earlier tokens of the chunk: a shift, no subtraction
    c = torch.cumsum(torch.cat([carry, y[..., -1] + ac[..., -1]], -1), -1)
    return (y + c[..., :-1, None]).flatten(-2), c[..., -1:]


def _future_scan(b: torch.Tensor, carry: torch.Tensor, lower: torch.Tensor) -> torch.Tensor:
    """carry + sum_{i>t} b_i along the last dim."""
    s, n = lower.shape[0], b.shape[-1]
    if n % s:
        return torch.flip(torch.cumsum(torch.flip(torch.cat([b[..., 1:], carry], -1), (-1,)), -1), (-1,))
    bc = b.unflatten(-1, (n // s, s))
    y = bc @ lower                     # sum over later tokens of the chunk
    c = torch.flip(torch.cumsum(torch.cat([carry, torch.flip(y[..., 0] + bc[..., 0], (-1,))], -1), -1), (-1,))
    return (y + c[..., 1:, None]).flatten(-2)


def bi_wkv_blocked(w: torch.Tensor, u: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                   factors: tuple[torch.Tensor, torch.Tensor] | None = None,
                   block: int = BLOCK_T) -> torch.Tensor:
    """The direct path's sums taken block by block (module docstring); callers normally use
    :func:`bi_wkv`.  Same shift m and global factors f, g as :func:`bi_wkv_direct`; only the
    order of the (positive, for the denominator) additions differs."""
    _check(w, u, k, v)
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    B, T, C = k.shape
    m = k.detach().amax(dim=1, keepdim=True)                     # [B,1,C]
    f, g = factors if factors is not None else _position_factors(w, T)   # [C,T]
    # split, not sliced: each slice's backward would be a zero-filled [.., T] gradient (quadratic
    # in T over the blocks); split's backward is one concatenation
    ks, vs = k.split(block, dim=1), v.split(block, dim=1)
    fs, gs = f.split(block, dim=-1), g.split(block, dim=-1)
    upper = torch.ones(_CHUNK, _CHUNK, dtype=k.dtype, device=k.device).triu(1)
    zero = k.new_zeros(2, B, C, 1)
    n = len(ks)
    # first pass, last block to first: each block's numerator (e*v) and denominator (e) sources
    # [2,B,C,l], transposed to [B,C,l] here where the block is in cache (a whole-T transpose
    # took about twice as long per element), and the future sum entering each
    # block (sum_{i>=t1} g_i x_i), so that the main pass can run forwards carrying the past sums
    xs, fut_in = [None] * n, [zero] * n
    for j in range(n - 1, -1, -1):
        e = torch.exp(ks[j] - m)                                  # <= 1
        xs[j] = torch.stack([(e * vs[j]).mT, e.mT])
        if j:
            fut_in[j - 1] = fut_in[j] + (xs[j] * gs[j]).sum(-1, keepdim=True)
    # exp(w) scales both sums of the direct path but not the self term: divide it into the
    # self weight instead, one pass fewer over the block
    self_w = torch.exp(u - w)[:, None]
    past_in = zero
    out = []
    for xb, fb, gb, fut_b in zip(xs, fs, gs, fut_in):
        past, past_in = _past_scan(xb * fb, past_in, upper)
        fut = _future_scan(xb * gb, fut_b, upper.mT)
        nd = torch.addcmul(torch.addcmul(gb * past, fb, fut), self_w, xb)
        out.append((nd[0] / nd[1]).mT)
    # contiguous [B,T,C], transposed block by block while in cache
    return torch.cat(out, 1)


def _excl_logcumsumexp(x: torch.Tensor) -> torch.Tensor:
    out = torch.full_like(x, _NEG)
    if x.shape[-1] > 1:
        out[..., 1:] = torch.logcumsumexp(x[..., :-1], dim=-1)
    return out


def _excl_rev_logcumsumexp(x: torch.Tensor) -> torch.Tensor:
    out = torch.full_like(x, _NEG)
    if x.shape[-1] > 1:
        out[..., :-1] = torch.flip(torch.logcumsumexp(torch.flip(x[..., 1:], (-1,)), dim=-1), (-1,))
    return out


def bi_wkv_logspace(w: torch.Tensor, u: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Fully log-space Bi-WKV: exact and finite for any w, u, k (used by :func:`bi_wkv` when
    |Tw| exceeds the direct path's limit)."""
    _check(w, u, k, v)
    T = k.shape[1]
    kt = k.transpose(1, 2).contiguous()                                          # [B,C,T]
    vt = v.transpose(1, 2).contiguous()
    wc = w[:, None]
    t = torch.arange(T, device=k.device, dtype=k.dtype)[None, :]    # [1,T]
    a = t * wc + kt          # exponent of the past sums' i-dependent part
    b = -t * wc + kt         # future
    tiny = torch.finfo(k.dtype).tiny
    # log|v| on each sign's support, a finite "minus infinity" elsewhere: a true -inf makes
    # logcumsumexp's backward produce NaN (exp(-inf - -inf)); exp(-1e4) is 0 in any dtype.
    lvp = torch.where(vt > 0, torch.log(vt.clamp_min(tiny)), torch.full_like(vt, _NEG))
    lvn = torch.where(vt < 0, torch.log((-vt).clamp_min(tiny)), torch.full_like(vt, _NEG))
    shift_p = wc - t * wc    # exp(-(t-1-i)w) = exp(w - t w + i w)
    shift_f = wc + t * wc    # exp(-(i-t-1)w) = exp(w + t w - i w)
    lB = _excl_logcumsumexp(a) + shift_p
    lD = _excl_rev_logcumsumexp(b) + shift_f
    lAp = _excl_logcumsumexp(a + lvp) + shift_p
    lAn = _excl_logcumsumexp(a + lvn) + shift_p
    lCp = _excl_rev_logcumsumexp(b + lvp) + shift_f
    lCn = _excl_rev_logcumsumexp(b + lvn) + shift_f
    ls = u[:, None] + kt
    M = torch.maximum(torch.maximum(lB, lD), ls).detach()
    den = torch.exp(lB - M) + torch.exp(lD - M) + torch.exp(ls - M)
    num = (torch.exp(lAp - M) - torch.exp(lAn - M) + torch.exp(lCp - M) - torch.exp(lCn - M)
           + torch.exp(ls - M) * vt)
    return (num / den).transpose(1, 2)


def position_factors(w: torch.Tensor, T: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The (f, g) tables [C, T] of the direct path for this w, in its compute dtype; pass them
    to :func:`bi_wkv` to reuse them across calls while w does not change (inference)."""
    cdt = torch.float64 if w.dtype == torch.float64 else torch.float32
    return _position_factors(w.to(cdt), T)


def bi_wkv(w: torch.Tensor, u: torch.Tensor, k: torch.Tensor, v: torch.Tensor, *,
           factors: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """Bidirectional WKV, exactly the formula of the module docstring.

    w, u: [C]; k, v: [B, T, C]  ->  [B, T, C] (dtype of k).  Differentiable by autograd.
    Chooses the fast cumsum path while max|w|*(T-1) <= DIRECT_LIMIT (one host sync to read
    it), the log-space path otherwise; on CPU the cumsum path is taken block by block
    (:func:`bi_wkv_blocked`) from BLOCKED_MIN_NUMEL elements of k on.
    """
    _check(w, u, k, v)
    out_dtype = k.dtype
    cdt = torch.float64 if k.dtype == torch.float64 else torch.float32
    w_, u_, k_, v_ = (x.to(cdt) for x in (w, u, k, v))
    T = k.shape[1]
    reach = float(w_.detach().abs().max()) * max(T - 1, 0) if w_.numel() else 0.0
    if reach <= DIRECT_LIMIT[cdt]:
        blocked = k_.device.type == "cpu" and k_.numel() >= BLOCKED_MIN_NUMEL
        out = (bi_wkv_blocked if blocked else bi_wkv_direct)(w_, u_, k_, v_, factors)
    else:
        out = bi_wkv_logspace(w_, u_, k_, v_)
    return out.to(out_dtype)
