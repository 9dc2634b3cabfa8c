"""Map update cost: CPU milliseconds per `VoxelMap.update` of the benchmark's mapping scans.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/map_update.py [--worlds wall-pillars:100 forest:100]
        [--scans 40] [--repeats 3]

The mapping LiDAR of `experiments/table3.yaml` scans from `--scans` poses 0.3 m apart along the
start-goal line of each world (scans taken first, then inserted); the figure is the median CPU
time (time.process_time) of one insertion over `--repeats` fresh maps.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="+", default=["wall-pillars:100", "urban:100", "forest:100", "corridor:100"])
    ap.add_argument("--scans", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    import pybullet as p

    from occnav.bench import load_experiment
    from occnav.lidar import Lidar
    from occnav.mapping import VoxelMap
    from occnav.world.build import build_world
    from occnav.world.resolve import resolve_world

    cfg = load_experiment(ROOT / "experiments" / "table3.yaml").trial
    print(f"{'world':18s} {'rays/scan':>9s} {'map voxels':>10s} {'ms/update':>9s}")
    for world in args.worlds:
        spec = resolve_world(world)
        client = p.connect(p.DIRECT)
        try:
            built = build_world(spec, client)
            lidar = Lidar(cfg.lidar_config())
            rng = np.random.default_rng(0)
            (sx, sy), (gx, gy) = spec.start, spec.goal
            yaw = math.atan2(gy - sy, gx - sx)
            scans = [lidar.scan(client, lidar.config.sensor_pose(sx + 0.3 * k * math.cos(yaw), sy + 0.3 * k * math.sin(yaw),
                                                                  0.0, yaw), rng, built.body_class)
                     for k in range(args.scans)]
        finally:
            p.disconnect(client)
        times = []
        for _ in range(args.repeats):
            vmap = VoxelMap(spec.bounds, cfg.map)
            for scan in scans:
                t0 = time.process_time()
                vmap.update(scan)
                times.append(time.process_time() - t0)
        print(f"{world:18s} {lidar.config.n_rays:9d} {vmap.log_odds.size:10d} {1e3 * statistics.median(times):9.2f}")


if __name__ == "__main__":
    main()
