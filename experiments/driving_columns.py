"""What the gate's added voxels do to the planner's drive map, on validation frames: of the ground
columns they newly block (the planner's inflation of the robot's body, `planners.InflatedGrid`),
how many the truth blocks too, how many lie only a voxel beyond what the truth blocks (a margin),
and how many farther out (a false obstacle where the truth has none).

Why: the gate's voxel precision (0.5) counts a voxel one voxel off a trunk as wrong, but the
planner inflates every obstacle by the body's radius, so such a voxel widens a truly blocked area
by a voxel at most; a voxel far from any obstacle closes a passage that is open. The voxel count
alone cannot tell these apart.

    .venv/bin/python experiments/driving_columns.py --data data/synth3 --max-frames 168
    .venv/bin/python experiments/driving_columns.py --data data/synth3 --gates 0.6 0.7 0.8 --near 2 inf
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from network_frames import NetworkFrames, add_frame_args, gates_or_recorded  # noqa: E402

MARGIN_VOXELS = 1.0   # a newly blocked column this close to one the truth blocks is a margin


def drive_blocked(obstacles: np.ndarray, voxel_m: float, radius_m: float, height_m: float,
                  z0_m: float) -> np.ndarray:
    """bool [X, Y]: the ground columns where the planner's body cannot stand with these obstacle
    voxels (above the ground layer) in the map; the grid's lowest layer starts at z0_m."""
    from planners.grid import InflatedGrid

    blocked = np.asarray(obstacles, dtype=bool).copy()
    blocked[:, :, 0] = False          # the trial's map drops returns in the ground layer
    g = InflatedGrid.from_blocked(blocked, (0.0, 0.0, z0_m), voxel_m, radius_m, height_m, ground_z=0.0)
    return ~g.ground_ok


def column_counts(added: np.ndarray, seen: np.ndarray, truth: np.ndarray, voxel_m: float,
                  radius_m: float, height_m: float, z0_m: float) -> np.ndarray:
    """[5] counts of ground columns: blocked newly by the added voxels (not by the seen ones) and
    by the truth too; newly and within MARGIN_VOXELS of a truly blocked column; newly and farther;
    blocked by the truth and not by the seen voxels (what a perfect completion would add); of those,
    blocked by the added voxels."""
    from scipy.ndimage import distance_transform_edt

    s = drive_blocked(seen, voxel_m, radius_m, height_m, z0_m)
    t = drive_blocked(truth, voxel_m, radius_m, height_m, z0_m)
    new = drive_blocked(seen | added, voxel_m, radius_m, height_m, z0_m) & ~s
    far = distance_transform_edt(~t) > MARGIN_VOXELS if t.any() else np.ones_like(t)
    return np.array([np.count_nonzero(new & t), np.count_nonzero(new & ~t & ~far),
                     np.count_nonzero(new & far), np.count_nonzero(t & ~s), np.count_nonzero(new & t & ~s)])


def format_rows(results: dict) -> str:
    """One line per (gate, near) from {(gate, near): [voxel tp, voxel fp, *column_counts]}."""
    lines = ["gate   near  voxel precision  new columns  truly blocked  margin  false  recall of truly blocked"]
    for (gate, near), c in sorted(results.items()):
        tp, fp, good, margin, false, want, got = (float(v) for v in c)
        n = good + margin + false
        lines.append(f"{gate:4.2f}  {near:5g}  {tp / max(tp + fp, 1):15.3f}  {n:11.0f}  {good / max(n, 1):13.3f}"
                     f"  {margin / max(n, 1):6.3f}  {false / max(n, 1):5.3f}  {got / max(want, 1):23.3f}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_frame_args(ap)
    ap.add_argument("--near", type=float, nargs="+", default=None,
                    help="near-seen limits in voxels (inf: none); default: the checkpoint's recorded one")
    args = ap.parse_args()

    from occnav.perception import fusion_near_seen
    from occnav.robot.config import load_robot_config
    from occrwkv.fusion import seen_distance

    gates = gates_or_recorded(args.checkpoint, args.gates)
    if gates is None:
        return 2
    recorded_near = fusion_near_seen(args.checkpoint)
    nears = args.near or [math.inf if recorded_near is None else recorded_near]
    robot = load_robot_config()
    net = NetworkFrames(args.checkpoint, args.data, args.split, args.max_frames, args.threads)
    ds = net.dataset
    print(f"{args.checkpoint} on {args.split} of {args.data}, {len(ds)} frames, {ds.input_mode} input; "
          f"body radius {robot.radius_m} m, height {robot.height_m} m")
    results = {}
    for f in net.frames():
        label = f.item["label"]
        truth = (label > 0) & (label != 255) & ~np.isin(label, net.free)
        seen = np.asarray(f.item["occupancy"], dtype=bool)
        dist = seen_distance(seen)[:, :, None]
        for gate in gates:
            for near in nears:
                added = (f.p_obstacle >= gate) & f.hidden & (dist < near)
                c = results.setdefault((gate, near), np.zeros(7))
                c[0] += np.count_nonzero(added & f.right)
                c[1] += np.count_nonzero(added & ~f.right)
                c[2:] += column_counts(added, seen, truth, net.voxel_m, robot.radius_m, robot.height_m, net.z0_m)
    print("ground columns the added voxels newly block for driving (shares of them), and the share of the "
          "truly blocked columns the seen voxels miss that they block:")
    print(format_rows(results), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
