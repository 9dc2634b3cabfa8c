#!/usr/bin/env python
"""How much of what a scan hides could a single-scan completion hope to find?

    .venv/bin/python experiments/hidden_obstacles.py --data data/synth2 --split val \\
        [--max-frames 448] [--out docs/results/hidden_obstacles.txt]

No network involved: over a split's labelled frames, the obstacle voxels the scan did not see
(true class neither empty nor drivable ground, outside the input occupancy, above the ground
layer the map drops: what `occrwkv.fusion.threshold_table` scores) split by distance to the
nearest column in which the scan saw an obstacle (`occrwkv.fusion.RINGS`, voxels of 0.2 m),
per world family and over all. The first table splits them by object instead: the true obstacle columns form
objects (8-connected components from above); an object is seen when the scan saw an obstacle in
at least one of its columns. Hidden voxels of seen objects are their backs, sides and insides
(a building's interior lies far from its seen face, so distance alone does not tell them
apart); hidden voxels of unseen objects are objects the scan missed entirely. A completion that
extends what it saw (all that the trained networks do, by their ring tables) can reach the
first group only; the second needs a prior over where unseen objects stand. The robot-height
band (layers 1-8, 0.1-1.7 m) is what the planner's ground moves collide with.
"""
from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
BAND = slice(1, 9)


def family_of(root: Path, sequence: str) -> str:
    gen = root / "sequences" / sequence / "generation.yaml"
    if not gen.is_file():
        return "?"
    return str((yaml.safe_load(gen.read_text()) or {}).get("task", {}).get("family", "?"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--config", default="nav", help="the model config whose grid the frames use")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    from occrwkv.config import resolve_config
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.fusion import RINGS, ring_of, ring_label
    from occnav.mapping import GROUND_CLASSES
    from occnav.report import print_and_save

    if not (args.data / "splits.yaml").is_file():
        print(f"{args.data}: not a dataset (no splits.yaml); make one with `occnav dataset`", file=sys.stderr)
        return 2
    ds = SSCDataset(args.data, args.split, resolve_config(args.config), max_frames=args.max_frames)
    free = np.asarray(GROUND_CLASSES)
    from scipy.ndimage import label as components

    counts = defaultdict(lambda: np.zeros((2, len(RINGS))))   # family -> [all z / band, ring]
    by_object = defaultdict(lambda: np.zeros((2, 2)))         # family -> [all z / band, seen / unseen]
    objects = defaultdict(lambda: np.zeros(2))                 # family -> [seen, unseen] objects
    frames = defaultdict(int)
    for i in range(len(ds)):
        item = ds.load(i)
        if not item["has_label"]:
            continue
        fam = family_of(args.data, ds.frames[i][0])
        gt, occ = item["label"], item["occupancy"]
        hidden = ~occ & (gt != 255)
        hidden[:, :, 0] = False
        truth = hidden & (gt > 0) & ~np.isin(gt, free)
        ring = ring_of(occ)
        obj, n_obj = components(((gt > 0) & ~np.isin(gt, free) & (gt != 255))[:, :, 1:].any(axis=2),
                                structure=np.ones((3, 3), bool))
        seen_ids = np.unique(obj[occ[:, :, 1:].any(axis=2) & (obj > 0)])
        seen_col = np.isin(obj, seen_ids) & (obj > 0)
        objects[fam] += (len(seen_ids), n_obj - len(seen_ids))
        for band, zs in enumerate((slice(None), BAND)):
            per_col = truth[:, :, zs].sum(axis=2)
            for r in range(len(RINGS)):
                counts[fam][band, r] += per_col[ring == r].sum()
            by_object[fam][band] += (per_col[seen_col].sum(), per_col[~seen_col].sum())
        frames[fam] += 1
    fams = sorted(counts)
    total_ring, total_obj, total_n = sum(counts[f] for f in fams), sum(by_object[f] for f in fams), \
        sum(objects[f] for f in fams)
    lines = [f"{args.split} of {args.data}, {sum(frames.values())} frames: obstacle voxels the scan did not see",
             "", "by object (8-connected true obstacle columns; seen: the scan saw an obstacle in one of its columns)",
             f"{'family':14s} {'frames':>6s} {'objects seen/unseen':>20s} {'z':>5s} {'voxels':>9s} {'of seen':>8s} {'of unseen':>9s}"]
    for fam, c, n, o in [*((f, by_object[f], frames[f], objects[f]) for f in fams),
                         ("all", total_obj, sum(frames.values()), total_n)]:
        for band, name in enumerate(("all", "1-8")):
            row = c[band]
            share = row / row.sum() if row.sum() else row
            lines.append(f"{fam:14s} {n:6d} {f'{int(o[0])}/{int(o[1])}':>20s} {name:>5s} {int(row.sum()):9d} "
                         f"{share[0]:8.1%} {share[1]:9.1%}")
    lines += ["", "by distance (voxels of 0.2 m) to the nearest column the scan saw an obstacle in; share of each row",
              f"{'family':14s} {'frames':>6s} {'z':>5s} {'voxels':>9s} " + " ".join(f"{ring_label(r):>6s}" for r in range(len(RINGS)))]
    for fam, c, n in [*((f, counts[f], frames[f]) for f in fams), ("all", total_ring, sum(frames.values()))]:
        for band, name in enumerate(("all", "1-8")):
            row = c[band]
            share = row / row.sum() if row.sum() else row
            lines.append(f"{fam:14s} {n:6d} {name:>5s} {int(row.sum()):9d} " + " ".join(f"{s:6.1%}" for s in share))
    text = "\n".join(lines)
    print_and_save(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
