"""Planner benchmark: success, median planning time, energy vs the long-run best.

For each world family (`occnav.world.generate`), seeds 0..N-1 give a ground-truth map
(0.2 m voxels, start and goal 16-20 m apart) with its start and goal. Each planner plans
each map `--runs` times with different seeds at its default iteration count, on a
prebuilt `InflatedGrid` as the trials do (the inflation, ~20-60 ms per map, is printed
separately). The reference energy of a map is the best of `--long-runs` long runs,
alternating RRT* at `--long-iterations` and hybridconnect with `--long-restarts`
restarts, and of every short result. Prints one row per (family, planner): success
rate, median planning time (ms), median and 90th-percentile suboptimality (energy /
reference), then the same over all families.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/planner.py              # ~5-10 min, busy 2 cores
    OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/planner.py --maps 5 --runs 5 --long-runs 10
    ... planner.py --ompl-log out/planners.log && ompl_benchmark_statistics out/planners.log -d out/planners.db

`--ompl-log FILE` also writes every short run in OMPL's benchmark log format
(`planners.benchmark_log`): one experiment, each planner with its runs over all maps (run
properties: time, solved, solution length, solution segments, energy, movement time,
iterations, deadline hit, then family (enum), map, seed and energy over best). OMPL's
`ompl_benchmark_statistics` turns it into the SQLite database Planner Arena opens, next to
other OMPL planners' logs (`-a` appends to one database).

Planning times on a shared machine are noisy: compare planners within one run (ratios),
not across runs. `planners.core.DEFAULT_PLANNER` was set from this table.
"""
from __future__ import annotations

import argparse
import datetime
import platform
import socket
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from occnav.commands.plan import world_obstacles  # noqa: E402
from occnav.robot.config import load_robot_config  # noqa: E402
from occnav.world.generate import FAMILIES, generate  # noqa: E402
from planners import InflatedGrid, PlanRequest, plan  # noqa: E402
from planners import benchmark_log  # noqa: E402

SHORT_BUDGET_S = 10.0
RUN_EXTRA = (("family", "ENUM"), ("map", "INTEGER"), ("seed", "INTEGER"), ("energy over best", "REAL"))

PLANNERS = ["hybridconnect", "rrtconnect", "rrtstar", "informedrrtstar", "bitstar", "aorrtc"]


def _row(rows, key):
    return rows.setdefault(key, {"ok": 0, "n": 0, "ms": [], "ratio": []})


def _print(rows) -> None:
    print(f"{'family':<13} {'planner':<16} {'success':>8} {'median ms':>10} {'E/best med':>11} {'E/best p90':>11}")
    for (family, name), row in rows.items():
        ratio = row["ratio"] or [np.nan]
        print(f"{family:<13} {name:<16} {row['ok'] / row['n']:>8.0%} {statistics.median(row['ms']):>10.0f} "
              f"{np.median(ratio):>11.3f} {np.percentile(ratio, 90):>11.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="*", default=list(FAMILIES))
    ap.add_argument("--planners", nargs="*", default=PLANNERS)
    ap.add_argument("--maps", type=int, default=2, help="maps per family")
    ap.add_argument("--runs", type=int, default=3, help="seeds per planner and map")
    ap.add_argument("--long-runs", type=int, default=4, help="reference runs per map (the issue: 10)")
    ap.add_argument("--long-iterations", type=int, default=3000, help="RRT* iterations of a reference run")
    ap.add_argument("--long-restarts", type=int, default=12, help="hybridconnect restarts of a reference run")
    ap.add_argument("--ompl-log", type=Path, default=None, metavar="FILE",
                    help="also write the runs as an OMPL benchmark log (for ompl_benchmark_statistics / Planner Arena)")
    args = ap.parse_args(argv)
    if args.ompl_log is not None and args.ompl_log.is_dir():
        ap.error(f"--ompl-log {args.ompl_log}: is a directory, expected a file name")
    started = datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    records = []
    robot = load_robot_config()
    rows, inflate_ms = {}, []
    jobs = [(f, m) for f in args.families for m in range(args.maps)]
    t_start = time.perf_counter()
    for family, m in tqdm(jobs, desc="maps", file=sys.stderr):
        spec = generate(family, m)
        grid, origin = world_obstacles(spec)
        base = dict(grid=grid, origin=origin, voxel_m=0.2, start=(*spec.start, 0.0), goal=(*spec.goal, 0.0),
                    costs=robot.planner_costs(), limits=robot.planner_limits(), robot_radius_m=robot.radius_m,
                    robot_height_m=robot.height_m)
        t = time.perf_counter()
        g = InflatedGrid.from_request(PlanRequest(**base))
        inflate_ms.append((time.perf_counter() - t) * 1000)
        ref = []
        for k in range(args.long_runs):
            name = ("rrtstar", "hybridconnect")[k % 2]
            ref.append(plan(PlanRequest(**base, planner=name, seed=100 + k, time_budget_s=120.0,
                                        max_iterations=args.long_iterations if name == "rrtstar" else None,
                                        restarts=args.long_restarts), grid=g))
        best = min([r.energy_j for r in ref if r.success], default=np.inf)
        results = {}
        for name in args.planners:
            results[name] = [plan(PlanRequest(**base, planner=name, seed=s, time_budget_s=SHORT_BUDGET_S), grid=g)
                             for s in range(args.runs)]
            best = min([best] + [r.energy_j for r in results[name] if r.success])
        for name, rs in results.items():
            records += [{"family": family, "map": m, "seed": s, "planner": name, "result": r, "best": best}
                        for s, r in enumerate(rs)]
            for key in ((family, name), ("all", name)):
                row = _row(rows, key)
                for r in rs:
                    row["n"] += 1
                    row["ok"] += r.success
                    row["ms"].append(r.planning_time_s * 1000)
                    if r.success and np.isfinite(best):
                        row["ratio"].append(r.energy_j / best)
    rows = dict(sorted(rows.items(), key=lambda kv: (kv[0][0] == "all", list(FAMILIES).index(kv[0][0])
                                                     if kv[0][0] in FAMILIES else 0)))
    _print(rows)
    print(f"grid inflation per map: median {statistics.median(inflate_ms):.0f} ms; "
          f"benchmark wall time {time.perf_counter() - t_start:.0f} s")
    if args.ompl_log is not None:
        exp = ompl_experiment(records, args, time.perf_counter() - t_start, started)
        print(f"OMPL benchmark log: {benchmark_log.write_log(args.ompl_log, exp)}")
    return 0


def ompl_experiment(records: list[dict], args, wall_s: float, started: str) -> benchmark_log.Experiment:
    """The short runs as one OMPL benchmark experiment (`planners.benchmark_log`)."""
    families = list(dict.fromkeys(r["family"] for r in records)) or list(args.families)
    props = list(benchmark_log.PLAN_RUN_PROPERTIES) + list(RUN_EXTRA)
    planners = []
    for name in dict.fromkeys(r["planner"] for r in records):
        runs = []
        for r in (x for x in records if x["planner"] == name):
            res, best = r["result"], r["best"]
            ratio = res.energy_j / best if res.success and np.isfinite(best) and best > 0 else None
            runs.append(benchmark_log.plan_run_values(res) + [families.index(r["family"]), r["map"], r["seed"], ratio])
        planners.append(benchmark_log.PlannerData(
            f"occnav_{name}", props, runs,
            common={"planner": name, "time_budget_s": SHORT_BUDGET_S, "max_iterations": "planner default",
                    "grid": "InflatedGrid, 0.2 m voxels"}))
    setup = (f"occnav experiments/perf/planner.py: families {' '.join(families)}; {args.maps} maps per family "
             f"(world seeds 0..{args.maps - 1}), {args.runs} seeds per planner and map;\n"
             f"energy over best: energy / best of {args.long_runs} reference runs (RRT* {args.long_iterations} "
             f"iterations, hybridconnect {args.long_restarts} restarts) and every short run of the map")
    try:
        cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")),
                   platform.processor())
    except OSError:
        cpu = platform.processor()
    return benchmark_log.Experiment(
        name="occnav_planner_benchmark", planners=planners, host=socket.gethostname().split()[0] or "localhost",
        date=started, setup=setup, cpuinfo=f"{cpu}\n{platform.platform()}", seed=0, time_limit_s=SHORT_BUDGET_S,
        memory_limit_mb=0.0, total_time_s=wall_s,
        properties={"maps_per_family": ("INTEGER", args.maps), "runs_per_map": ("INTEGER", args.runs),
                    "long_runs": ("INTEGER", args.long_runs), "voxel_m": ("REAL", 0.2)},
        enums={"family": families})


if __name__ == "__main__":
    sys.exit(main())
