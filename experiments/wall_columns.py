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

from network_frames import NetworkFrames, add_frame_args, gates_or_recorded  # noqa: E402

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
    add_frame_args(ap, max_frames=None)
    ap.add_argument("--family", default="wall-pillars")
    ap.add_argument("--wall-class", default="building")
    args = ap.parse_args()

    import yaml

    from occnav.robot.config import load_robot_config
    from occrwkv.data.labels import CLASS_ID

    gates = gates_or_recorded(args.checkpoint, args.gates)
    if gates is None:
        return 2
    if args.wall_class not in CLASS_ID:
        print(f"--wall-class: unknown class {args.wall_class!r}", file=sys.stderr)
        return 2
    meta_path = args.data / "dataset.yaml"
    family = {s["name"]: s.get("family") for s in yaml.safe_load(meta_path.read_text()).get("sequences", [])}
    net = NetworkFrames(args.checkpoint, args.data, args.split, threads=args.threads)
    robot = load_robot_config()
    body = dict(voxel_m=net.voxel_m, radius_m=robot.radius_m, height_m=robot.height_m, z0_m=net.z0_m)
    indices = [i for i, (seq, _) in enumerate(net.dataset.frames) if family.get(seq) == args.family]
    if not indices:
        print(f"{meta_path}: no {args.split} sequence of family {args.family!r}", file=sys.stderr)
        return 2
    wall_id = CLASS_ID[args.wall_class]
    shares = {None: [], **{g: [] for g in gates}}

    def big_enough(item) -> bool:   # before the network runs; the columns stay with the item
        item["wall"] = wall_columns(item["label"], wall_id, body)
        return np.count_nonzero(item["wall"]) >= MIN_COLUMNS

    for f in net.frames(indices, keep=big_enough):
        wall = f.item["wall"]
        seen = np.asarray(f.item["occupancy"], dtype=bool)
        shares[None].append(coverage(wall, seen, body))
        for g in gates:
            shares[g].append(coverage(wall, seen | ((f.p_obstacle >= g) & f.hidden), body))
    print(f"{args.checkpoint} on {args.split} of {args.data}: {len(shares[None])} {args.family} frames whose grid "
          f"holds >= {MIN_COLUMNS} columns of the {args.wall_class} class; the drive map's share of them blocked")
    print(format_rows(shares), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
