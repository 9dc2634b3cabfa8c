"""Where a trial's wall time goes, by stage and perception module (issue 13, part 1).

Every trial row carries `wall_<stage>_s`, measured by the loop and never read by it: `lidar`
(mapping and perception scans: pybullet rayTestBatch), `map` (log-odds update and fusing
predictions), `perception` (the module's `complete`), `planning` (OMPL searches, post-processing
and planner-map inflation) and `control` (the controller and pybullet's contact checks), besides
the row's total `wall_time_s` where the benchmark recorded it. This script tabulates a results
folder of `occnav bench` (for example `make run`'s `results/table3`):

    .venv/bin/python experiments/perf/trial_profile.py results/table3
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from occnav.report import load_rows

STAGES = ("lidar", "map", "perception", "planning", "control")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="folder with trials.jsonl")
    args = ap.parse_args()
    rows = [r for r in load_rows(args.results / "trials.jsonl") if "wall_lidar_s" in r]
    if not rows:
        print("no rows with wall_<stage>_s (rows from before the profile was added?)")
        return 1
    by = defaultdict(list)
    for r in rows:
        by[r["perception"]].append(r)
    print(f"{len(rows)} trials from {args.results}; wall seconds per trial (sum over the trials / trials) "
          "and share of the staged time")
    head = "module            trials  sim s " + "".join(f"{s:>16s}" for s in STAGES) + "   total  wall/sim"
    print(head)
    grand = defaultdict(float)
    for mod, rs in sorted(by.items()):
        tot = {s: float(np.sum([r.get(f"wall_{s}_s", 0.0) for r in rs])) for s in STAGES}
        for s in STAGES:
            grand[s] += tot[s]
        all_s = sum(tot.values())
        sim = float(np.sum([r["movement_time_s"] for r in rs]))
        cells = "".join(f"{tot[s] / len(rs):8.1f} ({100 * tot[s] / all_s:3.0f} %)" for s in STAGES)
        print(f"{mod:16s} {len(rs):6d} {sim / len(rs):6.1f} {cells} {all_s / len(rs):7.1f} {all_s / sim:8.2f}")
    g = sum(grand.values())
    print("all modules: " + ", ".join(f"{s} {100 * grand[s] / g:.0f} %" for s in STAGES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
