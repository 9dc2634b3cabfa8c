#!/usr/bin/env python
"""Can a completion network say where the ground is clear to land, in columns its input never saw?

    .venv/bin/python experiments/clear_ground.py --data data/synth3 --split val --max-frames 168 \\
        [--checkpoint occrwkv/weights/occrwkv_nav.pt] [--out docs/results/clear_ground.txt]

Rules 11 and 12 found that the oracle's energy gain is short hops: it lands right behind what it
crossed because it knows the ground there is clear, while a hop a network's likely voxels decided
flies on over them. This measures the other side of the network's output: over a split's labelled
frames, the columns whose robot-height band (layers 1-8, 0.1-1.7 m) holds no voxel of the input and
is labelled, a column is predicted clear at q when p(obstacle) stays below q in every voxel of the
band. Per distance ring to the nearest column the input saw an obstacle in (`occrwkv.fusion.RINGS`;
a landing behind a wall lies in the near rings), per q: the share of truly clear columns (what an
optimistic landing gets), the precision of "clear" (what a landing on the network's word gets) and
its recall (how many landing places it leaves). The network reads the input its checkpoint was
trained on. No decision rests on it: validation frames only.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
BAND = slice(1, 9)
QS = (0.02, 0.05, 0.1, 0.2, 0.3)


def clear_counts(p_obstacle: np.ndarray, truth_obstacle: np.ndarray, occupancy: np.ndarray, labelled: np.ndarray,
                 ring: np.ndarray, n_rings: int, qs=QS) -> np.ndarray:
    """int [n_rings, 2 + 2 * len(qs)] for one frame: per ring the unseen labelled columns, the truly
    clear ones, then per q the columns predicted clear and those of them truly clear. Arrays are
    [X, Y, Z] (ring [X, Y]); a column counts when its band holds no input voxel and is all labelled."""
    band = (slice(None), slice(None), BAND)
    cols = ~occupancy[band].any(axis=2) & labelled[band].all(axis=2)
    clear = ~truth_obstacle[band].any(axis=2)
    worst = p_obstacle[band].max(axis=2)
    out = np.zeros((n_rings, 2 + 2 * len(qs)), dtype=np.int64)
    for r in range(n_rings):
        sel = cols & (ring == r)
        out[r, 0], out[r, 1] = sel.sum(), (sel & clear).sum()
        for k, q in enumerate(qs):
            pred = sel & (worst < q)
            out[r, 2 + 2 * k], out[r, 3 + 2 * k] = pred.sum(), (pred & clear).sum()
    return out


def table(counts: np.ndarray, labels, qs=QS) -> str:
    head = f"{'ring':6s} {'columns':>8s} {'clear':>7s} " + " ".join(f"{'q=' + format(q, 'g'):>21s}" for q in qs)
    lines = [head, f"{'':6s} {'':>8s} {'':>7s} " + " ".join(f"{'precision / recall':>21s}" for _ in qs)]
    for label, row in zip(labels, counts):
        n, c = row[0], row[1]
        cells = []
        for k in range(len(qs)):
            pred, good = row[2 + 2 * k], row[3 + 2 * k]
            cells.append(f"{(good / pred if pred else float('nan')):>10.4f} / {(good / c if c else 0.0):<8.3f}")
        lines.append(f"{label:6s} {n:8d} {(c / n if n else 0.0):7.4f} " + " ".join(f"{x:>21s}" for x in cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--checkpoint", type=Path, default=ROOT / "occrwkv/weights/occrwkv_nav.pt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if not (args.data / "splits.yaml").is_file():
        print(f"{args.data}: not a dataset (no splits.yaml); make one with `occnav dataset`", file=sys.stderr)
        return 2
    if not args.checkpoint.is_file():
        print(f"{args.checkpoint}: no such checkpoint", file=sys.stderr)
        return 2

    import torch
    from tqdm import tqdm

    import occrwkv
    from occnav.mapping import GROUND_CLASSES
    from occnav.report import print_and_save
    from occnav.perception import checkpoint_input_mode
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.fusion import RINGS, obstacle_probability, ring_label, ring_of

    torch.set_num_threads(args.threads)
    model = occrwkv.load_checkpoint(args.checkpoint)
    mode = checkpoint_input_mode(getattr(model, "checkpoint_meta", None), str(args.checkpoint))
    ds = SSCDataset(args.data, args.split, getattr(model, "cfg", None) or model.config, max_frames=args.max_frames,
                    input_mode=mode)
    free = np.asarray(GROUND_CLASSES)
    total = np.zeros((len(RINGS), 2 + 2 * len(QS)), dtype=np.int64)
    frames = 0
    for i in tqdm(range(len(ds)), desc="frames", leave=False):
        item = ds.load(i)
        if not item["has_label"]:
            continue
        _, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
        gt = item["label"]
        truth = (gt > 0) & ~np.isin(gt, free) & (gt != 255)
        total += clear_counts(obstacle_probability(probs, free), truth, item["occupancy"], gt != 255,
                              ring_of(item["occupancy"]), len(RINGS))
        frames += 1
    text = (f"{args.checkpoint.name} on {args.split} of {args.data}, {frames} frames, {ds.input_mode} input: columns "
            f"whose 0.1-1.7 m band the input never saw; clear = no true obstacle voxel in the band; predicted "
            f"clear at q = p(obstacle) < q in every voxel of the band\n"
            + table(total, [ring_label(r) for r in range(len(RINGS))]))
    print_and_save(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
