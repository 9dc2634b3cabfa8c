"""Bi-WKV forward time against sequence length, next to softmax attention at the same T.

Run: ``OMP_NUM_THREADS=2 .venv/bin/python experiments/perf/wkv_scaling.py``.
Linear scaling means t(64k) / t(4k) ~ 16; the target is <= 24.
"""

from __future__ import annotations

import statistics
import time

import torch
import torch.nn.functional as F

from occrwkv.ops.wkv import bi_wkv

ATTN_BYTES_LIMIT = 4 * 2**30     # skip attention when the T x T float32 score matrix exceeds this


def _times_ms(fn, repeats: int) -> list[float]:
    fn()                                                   # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def _median_ms(fn, repeats: int) -> float:
    return statistics.median(_times_ms(fn, repeats))


def wkv_scaling(Ts=(1024, 2048, 4096, 8192, 16384, 32768, 65536), B: int = 1, C: int = 64,
                threads: int = 2, repeats: int = 10, seed: int = 0) -> list[tuple]:
    """Rows (T, bi_wkv ms, attention ms or 'OOM/skipped', bi_wkv min ms): medians of ``repeats``
    forward calls (no grad) with ``threads`` torch threads, plus bi_wkv's minimum (robust when
    the CPU is shared); attention is scaled_dot_product_attention with one head of width C over
    the same [B, T, C] tensors."""
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(seed)
    rows = []
    try:
        with torch.no_grad():
            for T in Ts:
                k = torch.randn(B, T, C, generator=g)
                v = torch.randn(B, T, C, generator=g)
                q = torch.randn(B, T, C, generator=g)
                w = torch.linspace(-5, 3, C) / T
                u = torch.full((C,), -1.2) / T
                tw = _times_ms(lambda: bi_wkv(w, u, k, v), repeats)
                t_wkv, t_min = statistics.median(tw), min(tw)
                if T * T * 4 * B > ATTN_BYTES_LIMIT:
                    t_att = "OOM/skipped"
                else:
                    qa, ka, va = (x[:, None] for x in (q, k, v))          # [B, 1 head, T, C]
                    t_att = _median_ms(lambda: F.scaled_dot_product_attention(qa, ka, va),
                                       repeats if T <= 8192 else 3)
                rows.append((T, t_wkv, t_att, t_min))
    finally:
        torch.set_num_threads(old)
    return rows


def format_table(rows) -> str:
    lines = [f"{'T':>7} {'bi_wkv ms':>10} {'attention ms':>13} {'bi_wkv min ms':>14}"]
    for T, tw, ta, tmin in rows:
        ta_s = f"{ta:13.1f}" if isinstance(ta, float) else f"{ta:>13}"
        lines.append(f"{T:>7} {tw:10.2f} {ta_s} {tmin:14.2f}")
    med = {r[0]: r[1] for r in rows}
    mins = {r[0]: r[3] for r in rows}
    if 65536 in med and 4096 in med:
        lines.append(f"t(64k)/t(4k) = {med[65536] / med[4096]:.1f} (medians), "
                     f"{mins[65536] / mins[4096]:.1f} (minima)  (linear ~16, target <= 24)")
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_table(wkv_scaling()))
