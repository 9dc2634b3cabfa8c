"""LiDAR throughput: rays per second of a 16 x 1800 scan in each world family, 1 and 2 threads.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/lidar.py [--scans 7] [--seed 0]

The sensor stands at each world's start, facing the goal; each figure is the median over
`--scans` scans of (rays per scan / wall time of `Lidar.scan`), parsing and labelling included.
`wall-pillars-200` is wall-pillars with 200 pillars (the issue's 200-object target world).
`noclip` rows switch off the scene-AABB ray clipping to show what it saves.
`2 thr map` casts as a trial's 10 Hz mapping scans do (`intensity=False`: no hit normals, no
intensity model; the returns are the same). `1 thr cpu` is rays per CPU second of the process (time.process_time) with 1 thread: on a
shared, busy machine it is far less disturbed by other processes than the wall-clock figures.

`--builds` picks the pybullet layouts compared (occnav.world.build.build_world options):
  merged   merge=True, mesh_round=True, plane ground (the default build)
  mergedR  merge=True, mesh_round=False: boxes merged, exact cylinders/spheres, plane ground
  merged-boxground  as merged but with the 100 m thin-box ground
  perobj   merge=False, ground="box": one exact primitive body per object (the old build)
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pybullet as p

from occnav.lidar import VLP16, Lidar
from occnav.world.build import build_world
from occnav.world.generate import FAMILIES, generate


BUILDS = {
    "merged": dict(merge=True, mesh_round=True, ground="plane"),
    "mergedR": dict(merge=True, mesh_round=False, ground="plane"),
    "merged-boxground": dict(merge=True, mesh_round=True, ground="box"),
    "perobj": dict(merge=False, ground="box"),
}


def worlds(seed: int):
    for family in FAMILIES:
        yield family, generate(family, seed)
    yield "wall-pillars-200", generate("wall-pillars", seed, n_pillars=200)


def rays_per_s(cid: int, built, lidar: Lidar, pose: np.ndarray, scans: int, clock=time.perf_counter,
               intensity: bool = True) -> float:
    rng = np.random.default_rng(0)
    times = []
    for _ in range(scans):
        t0 = clock()
        lidar.scan(cid, pose, rng, built.body_class, intensity=intensity)
        times.append(clock() - t0)
    return lidar.config.n_rays / max(float(np.median(times)), 1e-9)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--builds", default="merged", help=f"comma-separated, of {','.join(BUILDS)}")
    ap.add_argument("--families", default="", help="comma-separated subset of the world names (default all)")
    args = ap.parse_args(argv)
    builds = args.builds.split(",")
    only = set(filter(None, args.families.split(",")))
    print(f"{'world':18s} {'build':16s} {'objects':>7s} {'bodies':>6s} {'shapes':24s} {'1 thr':>10s} {'2 thr':>10s}"
          f" {'2 thr noclip':>13s} {'2 thr map':>10s} {'1 thr cpu':>10s}")
    for (name, spec), build in ((w, b) for w in worlds(args.seed) for b in builds):
        if only and name not in only:
            continue
        cid = p.connect(p.DIRECT)
        try:
            built = build_world(spec, cid, **BUILDS[build])
            (sx, sy), (gx, gy) = spec.start, spec.goal
            pose = VLP16.sensor_pose(sx, sy, 0.0, math.atan2(gy - sy, gx - sx))
            row = [rays_per_s(cid, built, Lidar(VLP16.with_(num_threads=t)), pose, args.scans) for t in (1, 2)]
            row.append(rays_per_s(cid, built, Lidar(VLP16.with_(num_threads=2, clip_to_scene=False)), pose, args.scans))
            row.append(rays_per_s(cid, built, Lidar(VLP16.with_(num_threads=2)), pose, args.scans, intensity=False))
            row.append(rays_per_s(cid, built, Lidar(VLP16.with_(num_threads=1)), pose, args.scans, time.process_time))
        finally:
            p.disconnect(cid)
        shapes = ",".join(f"{s}:{sum(o.shape == s for o in spec.objects)}" for s in ("box", "cylinder", "sphere"))
        print(f"{name:18s} {build:16s} {len(spec.objects):7d} {len(built.body_class):6d} {shapes:24s} "
              + " ".join(f"{r / 1e6:9.3f}M" for r in row[:2]) + f" {row[2] / 1e6:12.3f}M {row[3] / 1e6:9.3f}M"
              f" {row[4] / 1e6:9.3f}M")


if __name__ == "__main__":
    main()
