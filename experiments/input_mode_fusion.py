"""Hidden obstacles a checkpoint finds from a single scan and from the accumulated input.

    .venv/bin/python experiments/input_mode_fusion.py CKPT [CKPT ...] --data data/synth2 [--frames 64]

For validation frames spread over the split (skipping each route's first frame, where both
inputs hold one scan), each checkpoint completes the frame twice: from the scan's occupancy and
from the accumulated occupancy of its route so far (`occrwkv.data.accumulate`, what a trial
gives with `map.input_mode: accumulated`). Both are scored on the same voxels: labelled, above
the ground layer, and seen by neither input, i.e. what a planner's map would still have to
guess; an obstacle there is a voxel of a class that is neither empty nor drivable ground.
Prints precision and recall of p(obstacle) >= t for each threshold.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

import occrwkv
from occrwkv.data.accumulate import Accumulator
from occrwkv.data.dataset import SSCDataset
from occrwkv.data.labels import DRIVABLE_CLASSES
from occrwkv.fusion import obstacle_probability

THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95)
MODES = ("scan", "accumulated")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--frames", type=int, default=64, help="frames spread over the split (route starts skipped)")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    free = np.asarray(sorted(DRIVABLE_CLASSES))
    th = np.asarray(THRESHOLDS)
    for ck in a.checkpoints:
        model = occrwkv.load_checkpoint(ck)
        model.eval()
        ds = {m: SSCDataset(a.data, a.split, model.cfg, input_mode=m) for m in MODES}
        n = len(ds["scan"])
        pick = np.unique(np.linspace(0, n - 1, a.frames).round().astype(int))
        chains: dict[str, dict] = {}
        for seq, _ in ds["scan"].frames:
            if seq not in chains:
                chains[seq] = Accumulator(a.data, seq, ds["scan"].grid).chains
        pick = [i for i in pick if len(chains[ds["scan"].frames[i][0]][ds["scan"].frames[i][1]]) > 1]
        tp = {m: np.zeros(len(th)) for m in MODES}
        fp = {m: np.zeros(len(th)) for m in MODES}
        total = 0
        with torch.no_grad():
            for i in pick:
                items = {m: ds[m].load(i) for m in MODES}
                gt = items["scan"]["label"]
                unseen = ~items["scan"]["occupancy"] & ~items["accumulated"]["occupancy"] & (gt != 255)
                unseen[:, :, 0] = False
                truth = (gt > 0) & ~np.isin(gt, free) & unseen
                total += int(truth.sum())
                for m in MODES:
                    _, probs = model.predict(items[m]["points"], items[m]["occupancy"], with_probs=True)
                    p = obstacle_probability(probs, free)
                    for k, t in enumerate(th):
                        pred = (p >= t) & unseen
                        tp[m][k] += np.count_nonzero(pred & truth)
                        fp[m][k] += np.count_nonzero(pred & ~truth)
        trained = getattr(model, "checkpoint_meta", {}).get("input_mode", "scan")
        print(f"{ck} (trained on {trained} input): {len(pick)} {a.split} frames of {a.data}, "
              f"{total} hidden obstacle voxels")
        print("input        " + "".join(f"  p>={t:<4} P / R    " for t in th))
        for m in MODES:
            cells = [f"  {tp[m][k] / max(tp[m][k] + fp[m][k], 1):.3f} / {tp[m][k] / max(total, 1):.4f}"
                     for k in range(len(th))]
            print(f"{m:12s} " + "".join(cells))


if __name__ == "__main__":
    main()
