"""Voxelizer speed: NAV_GRID (128x128x16 at 0.2 m) in 200-object worlds, median of 20 runs.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/voxelize.py

Worlds: wall-pillars with 199 pillars (+ the wall), and a mixed 200-object world (forest seed 0
plus urban seed 0 plus forest seed 1 objects, the first 200). The grid is posed at the start, heading +x (yaw 0)
and turned (yaw 0.3 rad, the general case), so that it covers the whole world.
"""
from __future__ import annotations

import dataclasses
import statistics
import time

from occnav.grid import NAV_GRID
from occnav.world.generate import generate
from occnav.world.voxelize import voxelize


def median_ms(spec, pose, repeats: int = 20) -> float:
    voxelize(spec, NAV_GRID, pose)  # warm the per-spec cache, as in a trial
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        voxelize(spec, NAV_GRID, pose)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main() -> None:
    pillars = generate("wall-pillars", 0, n_pillars=199)
    forest, urban = generate("forest", 0), generate("urban", 0)
    forest1 = generate("forest", 1)
    mixed = dataclasses.replace(forest, name="mixed", objects=(forest.objects + urban.objects + forest1.objects)[:200])
    print(f"grid {NAV_GRID.dims} at {NAV_GRID.voxel_m} m, median of 20")
    for spec in (pillars, mixed):
        for yaw in (0.0, 0.3):
            pose = (spec.start[0] - 2.0, spec.start[1], 0.0, yaw)
            print(f"{spec.name:16s} {len(spec.objects):4d} objects  yaw {yaw:.1f}: {median_ms(spec, pose):6.2f} ms")


if __name__ == "__main__":
    main()
