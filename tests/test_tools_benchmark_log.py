"""The planner benchmark's OMPL benchmark log: OMPL's own parser turns it into Planner Arena's database."""
from __future__ import annotations

import importlib.util
import sqlite3
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from planners import PlanResult
from planners import benchmark_log as bl

ROOT = Path(__file__).resolve().parents[1]
STATS = Path(sys.executable).parent / "ompl_benchmark_statistics"


def _perf_planner():
    spec = importlib.util.spec_from_file_location("perf_planner", ROOT / "experiments/perf/planner.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _result(ok: bool, t: float, energy: float, iterations: int, name: str) -> PlanResult:
    wp = np.zeros((4, 3)) if ok else np.zeros((0, 3))
    return PlanResult(success=ok, waypoints=wp, length_m=12.5 if ok else 0.0, time_s=9.0 if ok else 0.0,
                      energy_j=energy if ok else 0.0, planning_time_s=t, planner=name, iterations=iterations)


def _records():
    """2 planners x (2 families x 1 map x 2 seeds); rrtstar fails one run."""
    out = []
    for family in ("urban", "forest"):
        for seed in range(2):
            for name in ("hybridconnect", "rrtstar"):
                ok = not (name == "rrtstar" and family == "forest" and seed == 1)
                out.append({"family": family, "map": 0, "seed": seed, "planner": name, "best": 100.0,
                            "result": _result(ok, (0.05, 0.06)[seed], 110.0 + seed, 500 + seed, name)})
    return out


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    args = SimpleNamespace(families=["urban", "forest"], maps=1, runs=2, long_runs=4, long_iterations=3000,
                           long_restarts=12)
    exp = _perf_planner().ompl_experiment(_records(), args, 12.5, "2025-01-02 03:04:05")
    return bl.write_log(tmp_path_factory.mktemp("log") / "planners.log", exp)


def test_log_has_the_grammar_of_ompl_benchmark_md(log):
    lines = log.read_text().splitlines()
    assert lines[0] == "OccNav version 0.1.0" and lines[1] == "Experiment occnav_planner_benchmark"
    assert lines[2] == "4 experiment properties" and lines[3] == "maps_per_family INTEGER = 1"
    assert lines[7].startswith("Running on ") and lines[8] == "Starting at 2025-01-02 03:04:05"
    for needle in ("0 is the random seed", "10.0 seconds per run", "0.0 MB per run", "4 runs per planner",
                   "12.5 seconds spent to collect the data", "1 enum type", "family|urban|forest", "2 planners",
                   "occnav_hybridconnect", "12 properties for each run", "solution length REAL", "solved BOOLEAN",
                   "iterations INTEGER", "family ENUM", "4 runs"):
        assert needle in lines, needle
    assert lines[-1] == "." and lines.count(".") == 2
    failed = [ln for ln in lines if ln.startswith("0.06; 0; ")]
    assert failed == ["0.06; 0; ; ; ; ; 501; 0; 1; 0; 1; ; "]   # rrtstar, forest, seed 1: no solution values


def test_log_parses_back(log):
    back = bl.read_log(log.read_text())
    assert back["name"] == "occnav_planner_benchmark" and back["enums"] == {"family": ["urban", "forest"]}
    assert back["properties"]["voxel_m"] == ("REAL", "0.2") and back["runs_per_planner"] == 4
    rrt = back["planners"]["occnav_rrtstar"]
    assert [p for p, _ in rrt["properties"][:5]] == ["time", "solved", "solution length", "solution segments",
                                                     "energy"]
    assert rrt["common"]["planner"] == "rrtstar" and rrt["common"]["time_budget_s"] == "10.0"
    assert rrt["runs"][0] == [0.05, True, 12.5, 3, 110.0, 9.0, 500, False, 0, 0, 0, pytest.approx(1.1)]
    assert rrt["runs"][3][1:6] == [False, None, None, None, None]


@pytest.mark.skipif(not STATS.is_file(), reason="ompl_benchmark_statistics is not installed in the venv")
def test_ompl_benchmark_statistics_builds_the_planner_arena_database(log, tmp_path):
    db = tmp_path / "planners.db"
    done = subprocess.run([str(STATS), str(log), "-d", str(db)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    con = sqlite3.connect(db)
    exp = con.execute("SELECT name, totaltime, timelimit, memorylimit, runcount, version, date, seed, "
                      "maps_per_family, voxel_m FROM experiments").fetchall()
    assert exp == [("occnav_planner_benchmark", 12.5, 10.0, 0.0, 4, "OccNav 0.1.0", "2025-01-02 03:04:05", "0",
                    1, 0.2)]
    names = dict(con.execute("SELECT id, name FROM plannerConfigs"))
    assert sorted(names.values()) == ["occnav_hybridconnect", "occnav_rrtstar"]
    cols = [c[1] for c in con.execute("PRAGMA table_info(runs)")]
    assert {"time", "solved", "solution_length", "energy", "iterations", "family", "energy_over_best"} <= set(cols)
    rows = con.execute("SELECT plannerid, time, solved, solution_length, energy, iterations, family, seed, "
                       "energy_over_best FROM runs ORDER BY id").fetchall()
    assert len(rows) == 8
    rrt = [r[1:] for r in rows if names[r[0]] == "occnav_rrtstar"]
    assert rrt[0] == (0.05, 1, 12.5, 110.0, 500, 0, 0, pytest.approx(1.1))
    assert rrt[3] == (0.06, 0, None, None, 501, 1, 1, None)        # the failed run: NULL, not 0
    assert con.execute("SELECT description FROM enums WHERE name='family' ORDER BY value").fetchall() == [
        ("urban",), ("forest",)]
    best = con.execute("SELECT plannerid, avg_solved FROM bestPlannerConfigs").fetchall()   # the views exist
    assert {names[p]: s for p, s in best} == {"occnav_hybridconnect": 1.0, "occnav_rrtstar": 0.75}


@pytest.mark.parametrize("change,words", [
    (lambda e: setattr(e, "name", "two words"), "one word"),
    (lambda e: e.properties.update({"bad name": ("REAL", 1.0)}), "experiment property"),
    (lambda e: e.planners[0].properties.__setitem__(0, ("time", "TEXT")), "type 'TEXT'"),
    (lambda e: e.planners[0].runs.append([1.0]), "a run has 1 values"),
    (lambda e: e.enums.pop("family"), "no enum of that name"),
])
def test_writer_refuses_what_the_parser_would_misread(change, words):
    args = SimpleNamespace(families=["urban"], maps=1, runs=2, long_runs=4, long_iterations=3000, long_restarts=12)
    exp = _perf_planner().ompl_experiment(_records()[:2], args, 1.0, "2025-01-02 03:04:05")
    bl.format_log(exp)
    change(exp)
    with pytest.raises(ValueError, match=words):
        bl.format_log(exp)


def test_no_ompl_needed_to_write():
    src = (ROOT / "planners/benchmark_log.py").read_text()
    assert "import ompl" not in src and "from ompl" not in src
