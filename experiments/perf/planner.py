"""Planner benchmark: success, median planning time, energy vs the long-run best.

For each world family (`occnav.world.generate`), seeds 0..N-1 give a ground-truth map
(0.2 m voxels) with its start and goal. Each planner plans each map `--runs` times with
different seeds at its default iteration count; the reference energy of a map is the best
of `--long-runs` long RRT* runs (`--long-iterations`) and the best short result. Prints
one row per (family, planner): success rate, median planning time (ms), median and
90th-percentile suboptimality (energy / reference).

    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/planner.py            # modest
    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/planner.py --maps 10 --runs 5 --long-runs 10

The default planner in `planners.core.DEFAULT_PLANNER` is the one with the best
success x suboptimality at a median planning time nearest the target in this table.
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from occnav.commands.plan import world_obstacles  # noqa: E402
from occnav.robot.config import load_robot_config  # noqa: E402
from occnav.world.generate import FAMILIES, generate  # noqa: E402
from planners import InflatedGrid, PlanRequest, plan  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="*", default=list(FAMILIES))
    ap.add_argument("--planners", nargs="*", default=["rrtstar", "informedrrtstar", "bitstar", "rrtconnect", "aorrtc"])
    ap.add_argument("--maps", type=int, default=2, help="maps per family")
    ap.add_argument("--runs", type=int, default=2, help="seeds per planner and map")
    ap.add_argument("--long-runs", type=int, default=2)
    ap.add_argument("--long-iterations", type=int, default=3000)
    args = ap.parse_args(argv)
    robot = load_robot_config()
    rows = {}
    jobs = [(f, m) for f in args.families for m in range(args.maps)]
    for family, m in tqdm(jobs, desc="maps", file=sys.stderr):
        spec = generate(family, m)
        grid, origin = world_obstacles(spec)
        base = dict(grid=grid, origin=origin, voxel_m=0.2, start=(*spec.start, 0.0), goal=(*spec.goal, 0.0),
                    costs=robot.planner_costs(), limits=robot.planner_limits(), robot_radius_m=robot.radius_m,
                    robot_height_m=robot.height_m)
        g = InflatedGrid.from_request(PlanRequest(**base))
        ref = [plan(PlanRequest(**base, planner="rrtstar", seed=100 + k, max_iterations=args.long_iterations,
                                time_budget_s=60.0), grid=g) for k in range(args.long_runs)]
        best = min([r.energy_j for r in ref if r.success], default=np.inf)
        results = {}
        for name in args.planners:
            results[name] = [plan(PlanRequest(**base, planner=name, seed=s, time_budget_s=10.0)) for s in range(args.runs)]
            best = min([best] + [r.energy_j for r in results[name] if r.success])
        for name, rs in results.items():
            row = rows.setdefault((family, name), {"ok": 0, "n": 0, "ms": [], "ratio": []})
            for r in rs:
                row["n"] += 1
                row["ok"] += r.success
                row["ms"].append(r.planning_time_s * 1000)
                if r.success and np.isfinite(best):
                    row["ratio"].append(r.energy_j / best)
    print(f"{'family':<13} {'planner':<16} {'success':>8} {'median ms':>10} {'E/best med':>11} {'E/best p90':>11}")
    for (family, name), row in rows.items():
        ratio = row["ratio"] or [np.nan]
        print(f"{family:<13} {name:<16} {row['ok'] / row['n']:>8.0%} {statistics.median(row['ms']):>10.0f} "
              f"{np.median(ratio):>11.3f} {np.percentile(ratio, 90):>11.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
