"""`occnav plan WORLD`: the planner alone on the world's ground-truth map, start to goal."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def planner_name(name: str) -> str:
    """argparse type: a name from planners.search.PLANNERS (checked lazily, so that building
    the CLI parser does not load OMPL for every command)."""
    from planners.search import PLANNERS

    if name not in PLANNERS:
        raise argparse.ArgumentTypeError(f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})")
    return name


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0 (nan, inf and 0 are no time limit)."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (leave it out for the planner's default), got {value}")
    return value


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="plan on a world's ground-truth map and write the result")
    p.add_argument("world", metavar="WORLD", help="world YAML file or FAMILY:SEED (generated)")
    p.add_argument("--planner", default=None, type=planner_name,
                   help="OMPL planner (default: the measured default; see planners.search.PLANNERS)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", metavar="FILE.json", help="write the result as JSON")
    p.add_argument("--plot", metavar="PNG", help="write a top view with driven and flown segments")
    p.add_argument("--time-budget", type=positive_seconds, default=5.0, metavar="S", help="planning time limit (s)")
    p.add_argument("--iterations", type=positive_int, default=None, help="OMPL iterations (default: planner's)")
    p.add_argument("--unknown", choices=("optimistic", "pessimistic"), default="optimistic")
    p.set_defaults(func=run)


def world_obstacles(spec, voxel_m: float = 0.2) -> tuple[np.ndarray, tuple[float, float, float]]:
    """int8 obstacle map (planners.OCCUPIED / FREE) of the world and its origin; the
    ground layer's ground and ground-like patches are not obstacles."""
    from occnav.world.voxelize import world_grid
    from planners import FREE, OCCUPIED

    labels, gspec = world_grid(spec, voxel_m=voxel_m)
    occ = labels > 0
    flat = {spec.ground_id} | {o.class_id for o in spec.objects if o.ground_like}
    occ[:, :, 0] &= ~np.isin(labels[:, :, 0], list(flat))
    grid = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    return grid, tuple(float(v) for v in gspec.origin)


def result_json(result, world: str) -> dict:
    segs = []
    w = result.waypoints
    for k, mode in enumerate(result.modes):
        if segs and segs[-1]["mode"] == mode:
            segs[-1]["waypoints"].append(w[k + 1].round(4).tolist())
            segs[-1]["times_s"].append(round(float(result.times_s[k + 1]), 4))
        else:
            segs.append({"mode": mode, "waypoints": [w[k].round(4).tolist(), w[k + 1].round(4).tolist()],
                         "times_s": [round(float(result.times_s[k]), 4), round(float(result.times_s[k + 1]), 4)]})
    return {"world": world, "success": result.success, "message": result.message, "planner": result.planner,
            "length_m": result.length_m, "time_s": result.time_s, "energy_j": result.energy_j,
            "planning_time_s": result.planning_time_s, "iterations": result.iterations, "segments": segs}


def plot_result(spec, grid: np.ndarray, origin, voxel_m: float, result, out: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7))
    height = np.where(grid > 0, np.arange(grid.shape[2])[None, None, :] + 1, 0).max(axis=2) * voxel_m
    ext = (origin[0], origin[0] + grid.shape[0] * voxel_m, origin[1], origin[1] + grid.shape[1] * voxel_m)
    im = ax.imshow(np.ma.masked_equal(height.T, 0), origin="lower", extent=ext, cmap="Greys", vmin=0)
    fig.colorbar(im, ax=ax, label="obstacle top (m)", shrink=0.7)
    w = result.waypoints
    for k, mode in enumerate(result.modes):
        ax.plot(w[k:k + 2, 0], w[k:k + 2, 1], color="tab:blue" if mode == "drive" else "tab:red", lw=2)
    ax.plot([], [], color="tab:blue", label="drive")
    ax.plot([], [], color="tab:red", label="take-off / fly / land")
    ax.plot(*spec.start, "go", label="start")
    ax.plot(*spec.goal, "k*", ms=12, label="goal")
    ax.set_title(f"{spec.name}: {result.energy_j:.0f} J, {result.time_s:.1f} s, {result.length_m:.1f} m")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from occnav.bench import check_out_file, check_seed
    from occnav.robot.config import load_robot_config
    from occnav.trial import resolve_world
    from planners import PlanRequest, plan

    check_seed(args.seed)
    for flag, path in (("--out", args.out), ("--plot", args.plot)):
        if path:
            check_out_file(path, flag)
    spec = resolve_world(args.world)
    robot = load_robot_config()
    grid, origin = world_obstacles(spec)
    req = PlanRequest(grid=grid, origin=origin, voxel_m=0.2, start=(*spec.start, 0.0), goal=(*spec.goal, 0.0),
                      costs=robot.planner_costs(), limits=robot.planner_limits(), robot_radius_m=robot.radius_m,
                      robot_height_m=robot.height_m, time_budget_s=args.time_budget, planner=args.planner,
                      seed=args.seed, unknown_policy=args.unknown, max_iterations=args.iterations)
    result = plan(req)
    doc = result_json(result, str(args.world))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=1))
    if args.plot and result.success:
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        plot_result(spec, grid, origin, 0.2, result, args.plot)
    modes = ", ".join(f"{s['mode']} {len(s['waypoints']) - 1}" for s in doc["segments"])
    if result.success:
        print(f"{spec.name}: {result.planner} {result.energy_j:.0f} J, {result.time_s:.1f} s, "
              f"{result.length_m:.1f} m, planned in {result.planning_time_s * 1000:.0f} ms [{modes}]")
        return 0
    print(f"{spec.name}: {result.planner} failed: {result.message}", file=sys.stderr)
    return 1
