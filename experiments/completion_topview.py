#!/usr/bin/env python
"""What a completion network adds where the scan saw nothing, seen from above.

    .venv/bin/python experiments/completion_topview.py --data data/synth2 --split val \\
        --frames 0 30 60 100 150 --out docs/results/completion_topview.png [--model occrwkv]

One row per frame of the split (`occrwkv.data.dataset.SSCDataset`), three panels over the
robot-height band (voxel layers 1-8, 0.1-1.7 m above the ground; the planner's obstacles):
the scan's obstacle columns (the network's input), the true obstacle columns, and the network's
largest p(obstacle) over the band (`occrwkv.fusion.obstacle_probability`: softmax summed over
the classes that are neither empty nor drivable ground) with the fusion threshold recorded for
the shipped checkpoint drawn as a contour. The robot stands at the left edge, middle row,
looking right (the grid's +x). Reading it: obstacles far from anything the scan saw are where
completion could save a detour; a network that only blurs what it saw cannot.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BAND = slice(1, 9)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--frames", type=int, nargs="+", default=[0, 30, 60, 100, 150])
    ap.add_argument("--model", default="occrwkv", choices=("occrwkv", "sconet"))
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "completion_topview.png")
    args = ap.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    import occrwkv
    from occnav.mapping import GROUND_CLASSES
    from occnav.perception import REGISTRY, fusion_threshold
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.fusion import obstacle_probability

    torch.set_num_threads(1)
    ckpt = args.checkpoint or REGISTRY[args.model].checkpoint
    model = occrwkv.load_checkpoint(ckpt, expect_model=args.model).eval()
    threshold = fusion_threshold(Path(ckpt))
    ds = SSCDataset(args.data, args.split, model.cfg)
    free = np.asarray(GROUND_CLASSES)
    fig, axs = plt.subplots(len(args.frames), 3, figsize=(9, 3 * len(args.frames)), squeeze=False)
    for row, i in enumerate(args.frames):
        item = ds.load(i)
        label, occ = item["label"], item["occupancy"]
        _, probs = model.predict(item["points"], occ, with_probs=True)
        p_obs = obstacle_probability(probs, free)[:, :, BAND].max(axis=2)
        truth = ((label > 0) & (label != 255) & ~np.isin(label, free))[:, :, BAND].any(axis=2)
        seq, frame = ds.frames[i] if hasattr(ds, "frames") else ("?", str(i))
        panels = [(occ[:, :, BAND].any(axis=2), f"seq {seq} frame {frame}: scan"), (truth, "truth"),
                  (p_obs, f"{args.model}: max p(obstacle)")]
        for ax, (img, title) in zip(axs[row], panels):
            im = ax.imshow(img.T.astype(float), origin="lower", vmin=0, vmax=1, cmap="viridis")
            ax.set_title(title, fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
        if threshold is not None:
            axs[row, 2].contour(p_obs.T, levels=[threshold], colors="red", linewidths=0.6)
    fig.colorbar(im, ax=axs[:, 2].tolist(), shrink=0.6, label="p(obstacle)")
    fig.suptitle(f"{args.split} of {args.data.name}; red: the fusion threshold {threshold}", fontsize=9)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
