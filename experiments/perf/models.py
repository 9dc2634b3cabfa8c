"""Model benchmarks: parameters, FLOPs, peak memory, CPU latency and training-step time.

    OMP_NUM_THREADS=2 .venv/bin/python experiments/perf/models.py [--configs nav paper]
        [--models occrwkv sconet lmscnet] [--threads 2] [--runs 10] [--no-wkv]

Each (model, config) runs in its own subprocess so that the peak-RSS figure (ru_maxrss minus
the RSS before the first forward) is that model's alone. Input: a synthetic LiDAR-like scan
(ground rings thinning with range, faces of boxes towards the sensor), 12k points in the grid
for `nav`, 60k for `paper`. Latency = median of `--runs` `model.predict` calls (batch 1, the
post-processing to labels + probabilities included), `--paper-runs` for the paper grid;
`lbl s` / `lbl FPS` / `lbl cpu` = the same for `predict(..., with_probs=False)` (labels only);
`cpu s` = median CPU time per predict() summed over threads (robust on a shared machine: with
1 thread, 1 / cpu s is the frame rate the model would reach on an idle core).
Training step = forward + loss + backward + Adam step at batch 1 (median of 3, 1 for paper).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def synthetic_scan(cfg, rng: np.random.Generator, n_points: int):
    """Points [N, 4] (grid frame) and their occupancy: ground with 1/r density, box faces."""
    lo = np.array([l for l, _ in cfg.lims])
    hi = np.array([h for _, h in cfg.lims])
    n_ground = n_points * 2 // 3
    r = rng.uniform(1.0, hi[0], n_ground)
    a = rng.uniform(-np.pi / 2, np.pi / 2, n_ground)
    g = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n_ground)], 1)
    faces = []
    n_box = (n_points - n_ground) // 8
    for _ in range(8):
        cx, cy = rng.uniform(lo[0] + 3, hi[0] - 2), rng.uniform(lo[1] + 2, hi[1] - 2)
        w, h = rng.uniform(0.5, 3.0), rng.uniform(0.5, min(3.0, hi[2] - 0.2))
        faces.append(np.stack([np.full(n_box, cx) + rng.normal(0, 0.02, n_box),
                               cy + rng.uniform(-w / 2, w / 2, n_box), rng.uniform(0, h, n_box)], 1))
    xyz = np.concatenate([g] + faces)
    pts = np.concatenate([xyz, rng.uniform(0, 1, (len(xyz), 1))], 1).astype(np.float32)
    idx = np.floor((xyz - lo) / cfg.voxel_m).astype(np.int64)
    inside = np.all((idx >= 0) & (idx < np.array(cfg.sizes)), 1)
    occ = np.zeros(cfg.sizes, bool)
    occ[tuple(idx[inside].T)] = True
    return pts[inside], occ


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def measure(name: str, config: str, threads: int, runs: int, train_runs: int, seed: int = 0) -> dict:
    """All figures of one model and config (run in a fresh process for the memory figure)."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    import occrwkv

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = occrwkv.build(name, config).eval()
    cfg = model.cfg
    pts, occ = synthetic_scan(cfg, rng, 12000 if config != "paper" else 60000)
    res = {"model": name, "config": config, "grid": list(cfg.sizes), "points": int(len(pts)),
           "params": model.num_params(), "params_used": model.num_params(used_only=True),
           "params_inference": model.num_params(inference=True), "threads": threads}
    rss0 = _rss_mb()
    t0 = time.perf_counter()
    model.predict(pts, occ)  # warm-up (also builds nothing persistent: rulebooks are per call)
    res["first_s"] = time.perf_counter() - t0
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - rss0
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        model.predict(pts, occ)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    # CPU seconds per frame (all threads): unlike wall time, barely affected by other load
    res["cpu_s"] = statistics.median(cpu)
    res["latency_s"] = statistics.median(times)
    res["latency_min_s"] = min(times)
    res["fps"] = 1.0 / res["latency_s"]
    # labels only (predict(..., with_probs=False)): what a caller that skips the softmax gets
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        model.predict(pts, occ, with_probs=False)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    res["labels_cpu_s"] = statistics.median(cpu)
    res["labels_latency_s"] = statistics.median(times)
    res["labels_fps"] = 1.0 / res["labels_latency_s"]
    batch = model.make_batch(pts, occ)
    # oneDNN off while counting: FlopCounterMode has no formula for aten::mkldnn_convolution,
    # which the models' Conv3d calls directly on the CPU (occrwkv.models.common.Conv3d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch's oneDNN-TF32 notice on toggling the flag
        with torch.no_grad(), torch.backends.mkldnn.flags(enabled=False), FlopCounterMode(display=False) as fc:
            model(batch)
    res["gflops"] = fc.get_total_flops() / 1e9
    # training step at batch 1 with synthetic labels
    X, Y, Z = cfg.sizes
    model.train()
    batch["point_labels"] = torch.from_numpy(rng.integers(0, 20, len(pts)))
    batch["label"] = torch.from_numpy(rng.integers(0, 20, (1, X, Y, Z)))
    for s in (2, 4, 8):
        batch[f"label_1_{s}"] = torch.from_numpy(rng.integers(0, 20, (1, X // s, Y // s, Z // s)))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    ttimes = []
    for _ in range(train_runs):
        t0 = time.perf_counter()
        loss, _ = model.loss(model(batch), batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        ttimes.append(time.perf_counter() - t0)
    res["train_step_s"] = statistics.median(ttimes)
    res["peak_rss_train_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - rss0
    return res


def format_rows(rows: list[dict]) -> str:
    head = (f"{'model':8} {'config':6} {'params M':>9} {'used M':>7} {'GFLOPs':>8} {'s/frame':>8} "
            f"{'FPS':>6} {'cpu s':>6} {'lbl s':>6} {'lbl FPS':>7} {'lbl cpu':>7} {'peak MB':>8} {'train s':>8} {'train MB':>9}")
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['model']:8} {r['config']:6} error: {r['error']}")
            continue
        lines.append(f"{r['model']:8} {r['config']:6} {r['params'] / 1e6:9.3f} {r['params_used'] / 1e6:7.3f} "
                     f"{r['gflops']:8.2f} {r['latency_s']:8.3f} {r['fps']:6.1f} {r['cpu_s']:6.3f} "
                     f"{r['labels_latency_s']:6.3f} {r['labels_fps']:7.1f} {r['labels_cpu_s']:7.3f} {r['peak_rss_mb']:8.0f} "
                     f"{r['train_step_s']:8.2f} {r['peak_rss_train_mb']:9.0f}")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["occrwkv", "sconet", "lmscnet"])
    ap.add_argument("--configs", nargs="+", default=["nav", "paper"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--paper-runs", type=int, default=2)
    ap.add_argument("--no-wkv", action="store_true", help="skip the Bi-WKV scaling table")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    a = ap.parse_args(argv)
    if a.child:
        name, config = a.child
        paper = config == "paper"
        print(json.dumps(measure(name, config, a.threads, a.paper_runs if paper else a.runs, 1 if paper else 3)))
        return
    from tqdm import tqdm

    rows = []
    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads), PYTHONPATH=str(ROOT))
    jobs = [(c, m) for c in a.configs for m in a.models]
    for config, name in tqdm(jobs, desc="models", file=sys.stderr):
        p = subprocess.run([sys.executable, __file__, "--child", name, config, "--threads", str(a.threads),
                            "--runs", str(a.runs), "--paper-runs", str(a.paper_runs)],
                           capture_output=True, text=True, env=env)
        if p.returncode != 0:
            rows.append({"model": name, "config": config, "error": (p.stderr.strip().splitlines() or ["?"])[-1]})
        else:
            rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
    print(f"Models (batch 1, {a.threads} threads, synthetic scan; s/frame = median of predict(); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
    print(format_rows(rows))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    if not a.no_wkv:
        sys.path.insert(0, str(Path(__file__).parent))
        from wkv_scaling import format_table, wkv_scaling

        print(f"\nBi-WKV forward vs softmax attention (B=1, C=64, {a.threads} threads)")
        print(format_table(wkv_scaling(threads=a.threads)))


if __name__ == "__main__":
    main()
