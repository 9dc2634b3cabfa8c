"""`occnav dataset`: generate a synthetic SSC dataset (SemanticKITTI layout) from the worlds."""
from __future__ import annotations

from occnav.errors import ConfigError


def _families(text: str) -> tuple[str, ...]:
    return tuple(f.strip() for f in text.split(",") if f.strip())


# DatasetConfig fields set by a flag of another spelling: its errors name the flag
_FLAGS = {"families": "--families", "worlds": "--worlds", "frames_per_world": "--frames-per-world",
          "seed": "--seed", "val_worlds": "--val-worlds", "test_worlds": "--test-worlds",
          "test_family": "--test-family", "lidar": "--lidar", "azimuth_steps": "--azimuth-steps",
          "fly_fraction": "--fly-fraction", "goal_facing_fraction": "--goal-facing-fraction",
          "route_scan_spacing_m": "--route-scan-spacing", "route_scan_h_res": "--route-scan-h-res"}


def register(subparsers) -> None:
    from occnav.dataset import DEFAULT_TEST_FAMILY, LIDAR_PRESETS

    p = subparsers.add_parser(
        "dataset", help="generate a synthetic scene-completion dataset",
        description="Generate worlds, scan them along feasible routes (driving and flying) and write "
                    "SemanticKITTI-layout sequences (one per world) with splits.yaml and dataset.yaml.",
    )
    p.add_argument("--families", type=_families, required=True,
                   help="comma-separated world families (the test family is withheld from train/val)")
    p.add_argument("--goal-facing-fraction", type=float, default=0.25,
                   help="start -> goal route frames heading at the goal, as a robot bound for it (default 0.25)")
    p.add_argument("--worlds", type=int, required=True, help="training worlds (one sequence each)")
    p.add_argument("--frames-per-world", type=int, required=True)
    p.add_argument("--seed", type=int, default=0, help="world seeds derive from it (default 0)")
    p.add_argument("--out", required=True, help="dataset directory")
    p.add_argument("--workers", type=int, default=1, help="processes, one world per task (default 1)")
    p.add_argument("--val-worlds", type=int, default=None, help="default: max(1, worlds // 8)")
    p.add_argument("--test-worlds", type=int, default=None, help="default: as many as val worlds")
    p.add_argument("--test-family", default=DEFAULT_TEST_FAMILY,
                   help="family withheld from training for the zero-shot test split (default "
                        f"{DEFAULT_TEST_FAMILY}; 'none': no test split)")
    p.add_argument("--lidar", choices=LIDAR_PRESETS, default="vlp16", help="occnav.lidar preset (default vlp16)")
    p.add_argument("--azimuth-steps", type=int, default=None,
                   help="rays per beam per revolution (default: the preset's, as trials use: 1800 for vlp16)")
    p.add_argument("--full-scan", action="store_true",
                   help="cast all 360 deg (default: only the half revolution facing the grid)")
    p.add_argument("--fly-fraction", type=float, default=0.25,
                   help="fraction of frames flown where driving would be possible (default 0.25)")
    p.add_argument("--route-scan-spacing", type=float, default=None, metavar="M",
                   help="also scan every M metres along each route with the trial's mapping LiDAR and write the "
                        "voxels they hit (route_cells.npz), so that the accumulated input of a frame is as dense "
                        "as a trial's map (default: none)")
    p.add_argument("--route-scan-h-res", type=int, default=600,
                   help="azimuth steps of the route scans (default 600, the benchmark's mapping LiDAR)")
    p.add_argument("--resume", action="store_true",
                   help="keep sequences that an interrupted run with the same parameters finished")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from occnav.dataset import DatasetConfig, generate_dataset, validate

    from occnav.bench import check_out_dir

    if args.workers < 1:
        raise ConfigError(None, "--workers", "must be at least 1")
    check_out_dir(args.out)   # before hours of generation, not after
    config = DatasetConfig(
        families=args.families, worlds=args.worlds, frames_per_world=args.frames_per_world,
        seed=args.seed, val_worlds=args.val_worlds, test_worlds=args.test_worlds,
        test_family=args.test_family, lidar=args.lidar, azimuth_steps=args.azimuth_steps,
        fly_fraction=args.fly_fraction, full_scan=args.full_scan,
        goal_facing_fraction=args.goal_facing_fraction,
        route_scan_spacing_m=args.route_scan_spacing, route_scan_h_res=args.route_scan_h_res,
    )
    try:  # here, to name the flags: generate_dataset checks the same config again
        validate(config)
    except ConfigError as err:
        flag = _FLAGS.get(err.field or "")
        if not flag:
            raise
        raise ConfigError(err.file, flag, err.message) from None
    summary = generate_dataset(config, args.out, workers=args.workers, progress=not args.no_progress,
                               resume=args.resume)
    counts = {s: sum(1 for t in summary.sequences if t.split == s) for s in ("train", "val", "test")}
    print(f"wrote {summary.frames} frames in {len(summary.sequences)} sequences "
          f"(train {counts['train']}, val {counts['val']}, test {counts['test']}) to {summary.out} "
          f"in {summary.wall_s:.1f} s ({summary.frames_per_s:.2f} frames/s)")
    print("supervised fraction by distance from the sensor: " + ", ".join(
        f"{a:.0f}-{b:.0f} m {100 * f:.1f} %" for a, b, f in summary.supervised_fraction()))
    return 0
