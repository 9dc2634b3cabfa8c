"""Bi-WKV forward time against sequence length, next to softmax attention at the same T.

Run: ``OMP_NUM_THREADS=2 .venv/bin/python experiments/perf/wkv_scaling.py [--compare]``.
Linear scaling means t(64k) / t(4k) ~ 16; the target is <= 20 (minima of 10 calls).
``--compare`` times the blocked and the unblocked direct path side by side instead of
:func:`bi_wkv`'s choice.  Calls go round all variants and lengths, one each per round, so that
on a shared machine every row samples the same load.
On a machine shared with other jobs, also run with ``OMP_WAIT_POLICY=passive``: with the default
policy, an OpenMP thread spins while its partner is descheduled, and a path made of many short
parallel calls (the blocked one) can then measure the scheduler rather than itself (seen up to
10x).  The header records the policy and the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch
import torch.nn.functional as F

from occrwkv.ops.wkv import bi_wkv, bi_wkv_blocked, bi_wkv_direct

ATTN_BYTES_LIMIT = 4 * 2**30     # skip attention when the T x T float32 score matrix exceeds this
VARIANTS = {"bi_wkv": bi_wkv, "blocked": bi_wkv_blocked, "unblocked": bi_wkv_direct}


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


def _interleaved(fns: dict, repeats: int) -> dict:
    """{key: (wall ms list, process-CPU ms list)}, one call of each fn per round."""
    for fn in fns.values():
        fn()                                               # warm-up
    res = {key: ([], []) for key in fns}
    for _ in range(repeats):
        for key, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            res[key][0].append((time.perf_counter() - t0) * 1e3)
            res[key][1].append((time.process_time() - c0) * 1e3)
    return res


def wkv_scaling(Ts=(4096, 8192, 16384, 32768, 65536), B: int = 1, C: int = 64,
                threads: int = 2, repeats: int = 10, seed: int = 0,
                variants=("bi_wkv",), attention: bool = True) -> list[dict]:
    """One row per T: ``{"T", name: {"min", "median", "cpu_min"} for each variant, "attention"}``
    in ms over ``repeats`` forward calls (no grad) with ``threads`` torch threads; cpu_min is
    the least process CPU time of a call (all threads).  Each round calls every variant at
    every T once, so that on a shared machine all lengths sample the same spell of load and
    the t(64k)/t(4k) ratios do not compare a quiet minute with a busy one.  Attention is
    scaled_dot_product_attention with one head of width C over the same [B, T, C] tensors
    (median, 'OOM/skipped' past ATTN_BYTES_LIMIT), or None when not asked for."""
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(seed)
    inputs = {}
    for T in Ts:
        k, v, q = (torch.randn(B, T, C, generator=g) for _ in range(3))
        inputs[T] = (torch.linspace(-5, 3, C) / T, torch.full((C,), -1.2) / T, k, v, q)
    try:
        with torch.no_grad():
            fns = {(T, n): (lambda fn, a: lambda: fn(*a[:4]))(VARIANTS[n], inputs[T])
                   for T in Ts for n in variants}
            times = _interleaved(fns, repeats)
            rows = []
            for T in Ts:
                row = {"T": T}
                for n in variants:
                    wall, cpu = times[(T, n)]
                    row[n] = {"min": min(wall), "median": statistics.median(wall), "cpu_min": min(cpu)}
                if not attention:
                    row["attention"] = None
                elif T * T * 4 * B > ATTN_BYTES_LIMIT:
                    row["attention"] = "OOM/skipped"
                else:
                    q, k, v = inputs[T][4], inputs[T][2], inputs[T][3]
                    qa, ka, va = (x[:, None] for x in (q, k, v))          # [B, 1 head, T, C]
                    row["attention"] = _median_ms(lambda: F.scaled_dot_product_attention(qa, ka, va),
                                                  repeats if T <= 8192 else 3)
                rows.append(row)
    finally:
        torch.set_num_threads(old)
    return rows


def format_table(rows) -> str:
    names = [n for n in rows[0] if n not in ("T", "attention")]
    head = f"{'T':>7}"
    for n in names:
        head += f" {n + ' min':>15} {'median':>8} {'cpu min':>8}"
    with_att = rows[0]["attention"] is not None
    if with_att:
        head += f" {'attention ms':>13}"
    lines = [head]
    for r in rows:
        line = f"{r['T']:>7}"
        for n in names:
            line += f" {r[n]['min']:15.2f} {r[n]['median']:8.2f} {r[n]['cpu_min']:8.2f}"
        if with_att:
            a = r["attention"]
            line += f" {a:13.1f}" if isinstance(a, float) else f" {a:>13}"
        lines.append(line)
    by_T = {r["T"]: r for r in rows}
    if 65536 in by_T and 4096 in by_T:
        hi, lo = by_T[65536], by_T[4096]
        for n in names:
            ratio = {s: hi[n][s] / lo[n][s] for s in ("min", "median", "cpu_min")}
            lines.append(f"{n}: t(64k)/t(4k) = {ratio['min']:.1f} (minima), {ratio['median']:.1f} "
                         f"(medians), {ratio['cpu_min']:.1f} (CPU-time minima)  (linear ~16, target <= 20)")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", action="store_true", help="time blocked and unblocked paths side by side")
    ap.add_argument("--no-attention", action="store_true", help="skip the attention column")
    ap.add_argument("--lengths", type=lambda s: tuple(int(x) for x in s.split(",")),
                    default=(4096, 8192, 16384, 32768, 65536))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=10)
    a = ap.parse_args(argv)
    variants = ("unblocked", "blocked") if a.compare else ("bi_wkv",)
    load0 = os.getloadavg()[0]
    rows = wkv_scaling(a.lengths, threads=a.threads, repeats=a.repeats, variants=variants,
                       attention=not a.no_attention)
    print(f"wkv_scaling.py {' '.join(sys.argv[1:] if argv is None else argv)}".rstrip())
    print(f"B=1 C=64 float32 forward, {a.threads} torch threads, ms per call over {a.repeats} calls; "
          f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(format_table(rows))


if __name__ == "__main__":
    main()
