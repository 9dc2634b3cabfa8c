"""One prepared run for a machine with a GPU (issue 13, part 5), runnable on the CPU too.

Measures, on `--device` (auto: the GPU when torch sees one):
- the `paper` OccRWKV (SemanticKITTI grid 256x256x32) forward: FPS (median of `--runs` predicts,
  labels only, synchronised) and peak memory (CUDA: max allocated; CPU: peak RSS rise), against the
  paper's 22.2 FPS and 7.1 GB;
- one training step of it at batch 1 (forward + loss + backward + Adam);
- the `nav` OccRWKV and SCONet predict times;
- the sparse convolutions: OccRWKV's forward with spconv's kernels (the CUDA default when a CUDA
  build of spconv is installed) against the project's own on the same input: the largest
  probability difference, the fraction of equal labels and each one's predict time (skipped where
  spconv cannot run on the device; on the CPU its plain build runs forward).
`--config tiny` runs the same code on the tests' tiny grid, which the test suite does on the CPU so
that the script cannot rot between the sessions that have a GPU.

    .venv/bin/python experiments/perf/gpu_check.py --device auto --json docs/results/gpu_check.json
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from models import synthetic_scan  # noqa: E402  (the perf scripts' synthetic LiDAR-like scan)

PAPER = {"fps": 22.2, "memory_gb": 7.1}


def _sync(device: str) -> None:
    import torch

    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _peak_reset(device: str) -> float:
    import torch

    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
        return 0.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _peak_mb(device: str, base: float) -> float:
    import torch

    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - base


def _timed_predicts(model, pts, occ, device: str, runs: int, with_probs: bool):
    """(median seconds of `runs` synchronised predicts, the last probabilities); the caller warms up."""
    times, probs = [], None
    for _ in range(runs):
        _sync(device)
        t0 = time.perf_counter()
        _, probs = model.predict(pts, occ, with_probs=with_probs)
        _sync(device)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), probs


def predict_figures(name: str, config: str, device: str, runs: int, points: int) -> dict:
    import torch

    import occrwkv

    model = occrwkv.build(name, config).to(device).eval()
    pts, occ = synthetic_scan(model.cfg, np.random.default_rng(0), points)
    model.predict(pts, occ, with_probs=False)   # warm-up: kernels, allocator
    _sync(device)
    base = _peak_reset(device)
    predict_s, _ = _timed_predicts(model, pts, occ, device, runs, with_probs=False)
    out = {"model": name, "config": config, "device": device, "points": int(len(pts)),
           "predict_s": predict_s, "fps": 1.0 / predict_s, "peak_mb": _peak_mb(device, base)}
    del model
    if device.startswith("cuda"):
        torch.cuda.empty_cache()
    return out


def train_step_s(config: str, device: str, points: int) -> dict:
    import torch

    import occrwkv

    model = occrwkv.build("occrwkv", config).to(device).train()
    cfg = model.cfg
    rng = np.random.default_rng(0)
    pts, occ = synthetic_scan(cfg, rng, points)
    batch = model.make_batch(pts, occ)
    X, Y, Z = cfg.sizes
    batch["point_labels"] = torch.from_numpy(rng.integers(0, 20, len(pts)))
    batch["label"] = torch.from_numpy(rng.integers(0, 20, (1, X, Y, Z)))
    for s in (2, 4, 8):
        batch[f"label_1_{s}"] = torch.from_numpy(rng.integers(0, 20, (1, X // s, Y // s, Z // s)))
    batch = {k: (v.to(device) if torch.is_tensor(v) else v) for k, v in batch.items()}
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    times = []
    base = _peak_reset(device)
    for _ in range(2):
        t0 = time.perf_counter()
        total, _ = model.loss(model(batch), batch)
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        _sync(device)
        times.append(time.perf_counter() - t0)
    return {"config": config, "device": device, "train_step_s": times[-1], "train_peak_mb": _peak_mb(device, base),
            "loss_finite": bool(torch.isfinite(total).item())}


def sparse_backends(config: str, device: str, runs: int, points: int) -> dict:
    import occrwkv
    from occrwkv.ops.sparse import sparse_backend, spconv_available

    if not spconv_available(cuda=device.startswith("cuda")):
        return {"spconv": False}
    model = occrwkv.build("occrwkv", config).to(device).eval()
    pts, occ = synthetic_scan(model.cfg, np.random.default_rng(1), points)
    out, probs = {"spconv": True}, {}
    for name in ("torch", "spconv"):
        with sparse_backend(name):
            model.predict(pts, occ, with_probs=False)   # warm-up, and spconv's first import
            out[f"{name}_predict_s"], probs[name] = _timed_predicts(model, pts, occ, device, runs, with_probs=True)
    out["max_abs_prob_diff"] = float(np.abs(probs["torch"] - probs["spconv"]).max())
    out["labels_equal_fraction"] = float((probs["torch"].argmax(0) == probs["spconv"].argmax(0)).mean())
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="auto", help="cpu, cuda[:N] or auto")
    ap.add_argument("--config", default="paper", help="paper (the default), or tiny (the test suite's check)")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    import torch

    from occrwkv.device import resolve_device

    device = resolve_device(args.device)
    card = torch.cuda.get_device_name(device) if device.startswith("cuda") else "cpu"
    big = args.config != "tiny"
    nav = "nav" if big else "tiny"
    res = {"device": device, "card": card, "torch": torch.__version__,
           "paper": predict_figures("occrwkv", args.config, device, args.runs, 60000 if big else 2000),
           "train": train_step_s(args.config, device, 60000 if big else 2000),
           "nav": [predict_figures(m, nav, device, args.runs, 12000 if big else 2000) for m in ("occrwkv", "sconet")],
           "sparse": sparse_backends(args.config, device, max(2, args.runs // 2), 60000 if big else 2000)}
    p = res["paper"]
    print(f"{card} ({device}), torch {torch.__version__}")
    print(f"occrwkv {args.config}: {p['fps']:.1f} FPS ({p['predict_s'] * 1e3:.0f} ms), peak {p['peak_mb'] / 1024:.2f} GB"
          + (f"  [paper: {PAPER['fps']} FPS, {PAPER['memory_gb']} GB]" if args.config == "paper" else ""))
    print(f"training step ({args.config}, batch 1): {res['train']['train_step_s']:.2f} s, "
          f"peak {res['train']['train_peak_mb'] / 1024:.2f} GB, loss finite: {res['train']['loss_finite']}")
    for n in res["nav"]:
        print(f"{n['model']} {n['config']}: {n['fps']:.1f} FPS ({n['predict_s'] * 1e3:.1f} ms)")
    sp = res["sparse"]
    if sp["spconv"]:
        print(f"sparse conv ({args.config}), spconv against the project's kernels: max |dp| {sp['max_abs_prob_diff']:.2e}, "
              f"labels equal {100 * sp['labels_equal_fraction']:.3f} %, predict {sp['spconv_predict_s'] * 1e3:.1f} ms "
              f"against {sp['torch_predict_s'] * 1e3:.1f} ms")
    else:
        print(f"sparse conv: spconv cannot run on {device} here (not installed, or a CPU-only build): the project's kernels")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
