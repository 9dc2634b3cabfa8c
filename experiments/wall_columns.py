"""How much of a wall the planner's drive map blocks, on validation frames of one family: of the
ground columns a class of the truth stands in at the body's height (by default the wall-pillars
wall, `building`), the share the input alone blocks, and the share the input plus a network's added
voxels at each gate block, with the share of frames in which all of them are blocked.

Why: in wall-pillars the oracle halves the time because it knows the wall has no end to drive
round; a completion that extends the wall but leaves a hole anywhere sends the planner to the hole,
as the input alone does. Voxel precision and recall (`occrwkv.fusion`) count a hole as a few missed
voxels; the planner pays for it with the whole detour. This counts what the planner sees.

    .venv/bin/python experiments/wall_columns.py --checkpoint occrwkv/weights/occrwkv_nav.pt --data data/synth3
    .venv/bin/python experiments/wall_columns.py --checkpoint CKPT --data data/synth3 --gates 0.5 0.75
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

MIN_COLUMNS = 20   # a frame whose grid holds fewer of the wall's columns than this does not count


def wall_columns(label: np.ndarray, class_id: int, body: dict) -> np.ndarray:
    """bool [X, Y]: the columns where the truth holds `class_id` at a height the drive map checks."""
    from driving_columns import drive_blocked

    mine = label == class_id
    return mine[:, :, 1:].any(axis=2) & drive_blocked(mine, **body)


def coverage(wall: np.ndarray, obstacles: np.ndarray, body: dict) -> float:
    """The share of the `wall` columns that `obstacles` block for driving (1.0: the wall is sealed)."""
    from driving_columns import drive_blocked

    return float(np.count_nonzero(wall & drive_blocked(obstacles, **body)) / max(np.count_nonzero(wall), 1))


def format_rows(shares: dict) -> str:
    """One line per source ("input", or a gate) from {source: [per-frame coverage]}."""
    lines = ["added at   wall columns blocked: mean  median  frames >= 0.95  frames sealed"]
    for key, c in shares.items():
        c = np.asarray(c, dtype=np.float64)
        name = "input" if key is None else f"{key:.2f}"
        lines.append(f"{name:>8}   {c.mean():26.3f}  {np.median(c):6.3f}  {np.mean(c >= 0.95):14.2f}"
                     f"  {np.mean(c >= 1.0 - 1e-9):13.2f}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=Path("occrwkv/weights/occrwkv_nav.pt"))
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--family", default="wall-pillars")
    ap.add_argument("--wall-class", default="building")
    ap.add_argument("--gates", type=float, nargs="+", default=None, help="default: the checkpoint's recorded gate")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()

    import torch
    import yaml
    from tqdm import tqdm

    import occrwkv
    from occnav.mapping import GROUND_CLASSES
    from occnav.perception import checkpoint_input_mode, fusion_threshold
    from occnav.robot.config import load_robot_config
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.data.labels import CLASS_ID
    from occrwkv.fusion import _hidden_obstacles, obstacle_probability

    gates = args.gates or [fusion_threshold(args.checkpoint)]
    if gates[0] is None:
        print(f"{args.checkpoint}: no recorded gate; give --gates", file=sys.stderr)
        return 2
    if args.wall_class not in CLASS_ID:
        print(f"--wall-class: unknown class {args.wall_class!r}", file=sys.stderr)
        return 2
    meta_path = args.data / "dataset.yaml"
    family = {s["name"]: s.get("family") for s in yaml.safe_load(meta_path.read_text()).get("sequences", [])}
    torch.set_num_threads(args.threads)
    model = occrwkv.load_checkpoint(args.checkpoint)
    mode = checkpoint_input_mode(getattr(model, "checkpoint_meta", None), str(args.checkpoint))
    ds = SSCDataset(args.data, args.split, model.cfg, input_mode=mode)
    robot = load_robot_config()
    body = dict(voxel_m=model.cfg.voxel_m, radius_m=robot.radius_m, height_m=robot.height_m,
                z0_m=model.cfg.lims[2][0])
    free = np.asarray(sorted(GROUND_CLASSES), dtype=np.int64)
    frames = [i for i, (seq, _) in enumerate(ds.frames) if family.get(seq) == args.family]
    if not frames:
        print(f"{meta_path}: no {args.split} sequence of family {args.family!r}", file=sys.stderr)
        return 2
    shares = {None: [], **{g: [] for g in gates}}
    with torch.no_grad():
        for i in tqdm(frames, desc="frames", leave=False):
            item = ds.load(i)
            if not item["has_label"]:
                continue
            wall = wall_columns(item["label"], CLASS_ID[args.wall_class], body)
            if np.count_nonzero(wall) < MIN_COLUMNS:
                continue
            seen = np.asarray(item["occupancy"], dtype=bool)
            _, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
            hidden, _ = _hidden_obstacles(item, free)
            p = obstacle_probability(probs, free)
            shares[None].append(coverage(wall, seen, body))
            for g in gates:
                shares[g].append(coverage(wall, seen | ((p >= g) & hidden), body))
    print(f"{args.checkpoint} on {args.split} of {args.data}: {len(shares[None])} {args.family} frames whose grid "
          f"holds >= {MIN_COLUMNS} columns of the {args.wall_class} class; the drive map's share of them blocked")
    print(format_rows(shares), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
