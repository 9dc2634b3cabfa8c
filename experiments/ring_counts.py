"""Counts of the obstacle voxels a checkpoint adds at its gate, right and wrong, by distance ring to
the nearest column its input saw an obstacle in (`occrwkv.fusion.threshold_table`'s rings and
counts), on validation frames: what `trial.prediction_near_seen_voxels` keeps and drops (rule 16).
`--by-class` splits them by the class the gate gives each voxel and prints, per class, the distance
out to which its rings meet the gate's criterion (`occrwkv.fusion.class_ring_limits`): the values
of `trial.prediction_near_seen_class_voxels` (rule 18).

    .venv/bin/python experiments/ring_counts.py --data data/synth3 --max-frames 168 [--by-class]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def format_counts(rows: list[dict]) -> str:
    """The table of right (tp) and wrong (fp) added voxels per ring, from one threshold's
    `threshold_table` rows, with each ring's share of all right and all wrong ones."""
    from occrwkv.fusion import ring_label

    rings = sorted((r for r in rows if r["ring"] is not None), key=lambda r: r["ring"])
    (total,) = [r for r in rows if r["ring"] is None]
    lines = ["ring    right    wrong  precision  share of right  share of wrong"]
    for r in rings:
        lines.append(f"{ring_label(r['ring']):6} {r['tp']:8d} {r['fp']:8d}  {r['precision']:9.4f}"
                     f"  {r['tp'] / max(total['tp'], 1):14.3f}  {r['fp'] / max(total['fp'], 1):14.3f}")
    lines.append(f"all    {total['tp']:8d} {total['fp']:8d}  {total['precision']:9.4f}")
    return "\n".join(lines) + "\n"


def format_class_counts(rows: list[dict], limits: dict[int, float]) -> str:
    """`class_ring_table`'s rows as one line per class (added voxels / precision per ring) with
    the class's limit from `class_ring_limits`."""
    from occrwkv.data.labels import CLASS_NAMES
    from occrwkv.fusion import RINGS, ring_label

    by = {(r["class"], r["ring"]): r for r in rows}
    lines = ["class         " + "".join(f"{ring_label(k):>17}" for k in range(len(RINGS))) + "   limit (voxels)"]
    for c in sorted(limits):
        cells = []
        for k in range(len(RINGS)):
            r = by.get((c, k))
            cells.append(f"{r['tp'] + r['fp']:8d} / {r['precision']:.3f}" if r else f"{'-':>17}")
        lines.append(f"{CLASS_NAMES[c]:13s} " + "".join(f"{x:>17}" for x in cells) + f"   {limits[c]:g}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=Path("occrwkv/weights/occrwkv_nav.pt"))
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=168)
    ap.add_argument("--threshold", type=float, default=None, help="default: the checkpoint's recorded gate")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--by-class", action="store_true", help="split by the gate's class; print each class's limit")
    ap.add_argument("--min-voxels", type=int, default=100, help="a smaller (class, ring) cell is too small to judge")
    args = ap.parse_args()

    import torch

    import occrwkv
    from occnav.mapping import GROUND_CLASSES
    from occnav.perception import checkpoint_input_mode, fusion_threshold
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.fusion import class_ring_limits, class_ring_table, threshold_table

    gate = args.threshold if args.threshold is not None else fusion_threshold(args.checkpoint)
    if gate is None:
        print(f"{args.checkpoint}: no recorded gate; give --threshold", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    model = occrwkv.load_checkpoint(args.checkpoint)
    # the input the checkpoint was trained on, as `occnav eval --input-mode auto` gives it
    mode = checkpoint_input_mode(getattr(model, "checkpoint_meta", None), str(args.checkpoint))
    ds = SSCDataset(args.data, args.split, model.cfg, max_frames=args.max_frames, input_mode=mode)
    print(f"{args.checkpoint} on {args.split} of {args.data}, {len(ds)} frames, {ds.input_mode} input, gate {gate:g}")
    if args.by_class:
        rows = class_ring_table(model, ds, GROUND_CLASSES, gate)
        print(f"added voxels / precision by class and ring; limit: the rings out to which precision >= 0.5 "
              f"with >= {args.min_voxels} voxels")
        print(format_class_counts(rows, class_ring_limits(rows, min_voxels=args.min_voxels)), end="")
        return 0
    rows = threshold_table(model, ds, GROUND_CLASSES, thresholds=(gate,))
    print(format_counts(rows), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
