"""Counts of the obstacle voxels a checkpoint adds at its gate, right and wrong, by distance ring to
the nearest column its input saw an obstacle in (the rings of `occrwkv.fusion.ring_of`), on
validation frames: what `trial.prediction_near_seen_voxels` keeps and drops (rule 16).

    .venv/bin/python experiments/ring_counts.py --data data/synth3 --max-frames 168
"""
import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import occrwkv  # noqa: E402
from occnav.mapping import GROUND_CLASSES  # noqa: E402
from occnav.perception import checkpoint_input_mode, fusion_threshold  # noqa: E402
from occrwkv.data.dataset import SSCDataset  # noqa: E402
from occrwkv.fusion import RINGS, obstacle_probability, ring_label, ring_of  # noqa: E402


def count_by_ring(added: np.ndarray, truth: np.ndarray, ring: np.ndarray, n_rings: int = len(RINGS)):
    """(right, wrong) int [n_rings]: the added voxels that are obstacles and those that are not, by
    the ring of their column (`ring` int [X, Y])."""
    r = np.broadcast_to(ring[:, :, None], added.shape)
    right = np.bincount(r[added & truth], minlength=n_rings)[:n_rings]
    wrong = np.bincount(r[added & ~truth], minlength=n_rings)[:n_rings]
    return right.astype(np.int64), wrong.astype(np.int64)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=Path("occrwkv/weights/occrwkv_nav.pt"))
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=168)
    ap.add_argument("--threshold", type=float, default=None, help="default: the checkpoint's recorded gate")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    gate = args.threshold if args.threshold is not None else fusion_threshold(args.checkpoint)
    if gate is None:
        print(f"{args.checkpoint}: no recorded gate; give --threshold", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    model = occrwkv.load_checkpoint(args.checkpoint)
    # the input the checkpoint was trained on, as `occnav eval --input-mode auto` gives it
    mode = checkpoint_input_mode(getattr(model, "checkpoint_meta", None), str(args.checkpoint))
    ds = SSCDataset(args.data, args.split, model.cfg, max_frames=args.max_frames, input_mode=mode)
    free = np.asarray(sorted(GROUND_CLASSES))
    tp, fp = np.zeros(len(RINGS), np.int64), np.zeros(len(RINGS), np.int64)
    for i in range(len(ds)):
        item = ds.load(i)
        if not item["has_label"]:
            continue
        _, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
        gt = item["label"]
        hidden = ~item["occupancy"] & (gt != 255)
        hidden[:, :, 0] = False                   # the map drops predictions in the ground layer
        truth = (gt > 0) & ~np.isin(gt, free) & hidden
        added = (obstacle_probability(probs, free) >= gate) & hidden
        right, wrong = count_by_ring(added, truth, ring_of(item["occupancy"]))
        tp += right
        fp += wrong
    print(f"{args.checkpoint} on {args.split} of {args.data}, {len(ds)} frames, {ds.input_mode} input, gate {gate:g}")
    print("ring    right    wrong  precision  share of right  share of wrong")
    for r in range(len(RINGS)):
        print(f"{ring_label(r):6} {tp[r]:8d} {fp[r]:8d}  {tp[r] / max(tp[r] + fp[r], 1):9.4f}"
              f"  {tp[r] / max(tp.sum(), 1):14.3f}  {fp[r] / max(fp.sum(), 1):14.3f}")
    print(f"all    {tp.sum():8d} {fp.sum():8d}  {tp.sum() / max(tp.sum() + fp.sum(), 1):9.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
