"""Navigation trials on tiny worlds with a coarse LiDAR: success, determinism, outputs."""
import json
import re

import numpy as np
import pytest

from occnav.cli import main
from occnav.errors import ConfigError
from occnav.trial import TrialConfig, run_trial, simulate

TINY = TrialConfig(lidar_h_res=120, lidar_rate_hz=5.0, time_limit_s=30.0, planner_iterations=200)
TIMING = ("plan_latency_mean_s", "plan_latency_max_s", "perception_latency_mean_s", "perception_latency_max_s")

PILLAR = """name: small-pillar
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects:
  - {shape: box, class: building, center: [0.5, 0.0, 0.5], size: [0.6, 2.0, 1.0]}
"""
EMPTY = """name: small-empty
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects: []
"""


@pytest.fixture()
def worlds(tmp_path):
    (tmp_path / "pillar.yaml").write_text(PILLAR)
    (tmp_path / "empty.yaml").write_text(EMPTY)
    return tmp_path


def test_oracle_trial_reaches_the_goal(worlds):
    r = simulate(str(worlds / "pillar.yaml"), "oracle", 0, TINY)
    row = r.row
    assert row["success"] and row["status"] == "success" and row["collisions"] == 0
    assert row["goal_distance_m"] <= 0.5
    # the 2 m wide block is in the way: the path is longer than the 6 m straight line
    assert 6.0 < row["path_length_m"] < 12.0
    assert 0.0 <= row["min_clearance_m"] < 1.5                # it passed the block, without touching
    # perception ran every 0.5 s of sim time; the robot never entered the block's footprint
    assert abs(row["perception_calls"] - row["movement_time_s"] / 0.5) <= 1.0
    xy = r.trajectory[:, 1:3]
    assert not np.any((np.abs(xy[:, 0] - 0.5) < 0.3) & (np.abs(xy[:, 1]) < 1.0))
    assert row["energy_j"] == pytest.approx(sum(row[f"energy_{m}_j"] for m in ("drive", "takeoff", "fly", "land", "idle")))


def test_none_trial_on_an_empty_world_drives_straight(worlds):
    row = run_trial(str(worlds / "empty.yaml"), "none", 0, TINY)
    assert row["success"] and row["collisions"] == 0
    assert row["fly_fraction"] == 0.0 and row["takeoffs"] == 0
    assert row["min_clearance_m"] is None                      # nothing to clear
    assert row["path_length_m"] == pytest.approx(5.5, abs=0.3)   # 6 m less the 0.5 m tolerance
    assert row["movement_time_s"] >= 5.5                       # drive speed 1 m/s


def test_the_planning_log_says_what_invalidated_a_path(worlds):
    lines = []
    row = simulate(str(worlds / "pillar.yaml"), "none", 0, TINY, log=lines.append).row
    found = [re.search(r"first blocked at \[.*\] by (\d+) observed, (\d+) predicted voxels", line)
             for line in lines if "invalid at" in line]
    assert row["success"] and found and all(found)
    assert all(int(m[1]) > 0 and int(m[2]) == 0 for m in found)   # `none` predicts nothing


def test_same_inputs_give_identical_metrics(worlds):
    a = run_trial(str(worlds / "pillar.yaml"), "none", 3, TINY)
    b = run_trial(str(worlds / "pillar.yaml"), "none", 3, TINY)
    strip = lambda r: {k: v for k, v in r.items() if k not in TIMING and not k.startswith("wall_")}  # wall clock
    assert strip(a) == strip(b)


def test_trial_cli_writes_metrics_trajectory_and_plot(worlds, tmp_path, capsys):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("lidar_h_res: 120\nlidar_rate_hz: 5\ntime_limit_s: 30\nplanner_iterations: 200\n")
    out = tmp_path / "out"
    rc = main(["trial", "--world", str(worlds / "empty.yaml"), "--perception", "none", "--seed", "1",
               "--out", str(out), "--config", str(cfg), "--plan-log"])
    assert rc == 0
    log = (out / "plan_log.txt").read_text().splitlines()
    assert log and log[0].startswith("t=0.00 ") and "ok=True" in log[0]
    m = json.loads((out / "metrics.json").read_text())
    assert len([line for line in log if line.startswith("t=")]) >= m["replans"]
    assert m["success"] and "trajectory" not in m
    traj = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert traj["t_s"][-1] == pytest.approx(m["movement_time_s"])
    assert (out / "trajectory.png").stat().st_size > 10_000


def test_bad_config_and_module_are_one_line_errors(worlds, tmp_path, capsys):
    with pytest.raises(ConfigError, match="trial.lidar_rate"):
        TrialConfig.from_dict({"lidar_rate": 5}, "x.yaml")
    with pytest.raises(ConfigError, match="unknown module 'magic'"):
        run_trial(str(worlds / "empty.yaml"), "magic", 0, TINY)
    rc = main(["trial", "--world", str(worlds / "empty.yaml"), "--perception", "sconet",
               "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "missing.pt: checkpoint: no checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("data,field", [
    ({"map": 5}, "trial.map"), ({"planner_iterations": "abc"}, "trial.planner_iterations"),
    ({"planner": "nope"}, "trial.planner"), ({"time_limit_s": "long"}, "trial.time_limit_s"),
    ({"latency_mode": "yes"}, "trial.latency_mode"), ({"lidar_threads": 1.5}, "trial.lidar_threads"),
])
def test_trial_config_wrong_types_name_their_field(data, field):
    with pytest.raises(ConfigError) as info:
        TrialConfig.from_dict(data, "x.yaml")
    assert info.value.field == field and str(info.value).startswith(f"x.yaml: {field}: ")
    # the well-typed neighbours are accepted: YAML integers for float fields, a known planner
    cfg = TrialConfig.from_dict({"time_limit_s": 30, "planner": "rrtstar", "planner_iterations": 200})
    assert cfg.time_limit_s == 30 and cfg.planner == "rrtstar"


def test_network_module_from_a_checkpoint_runs_in_a_trial(worlds, tmp_path):
    import occrwkv
    from occnav.perception import make_module

    model = occrwkv.build("sconet", "tiny")  # random weights: only the plumbing is under test
    ckpt = tmp_path / "sconet_tiny.pt"
    occrwkv.save_checkpoint(model, ckpt)
    module = make_module("sconet", str(ckpt))
    assert module.grid.dims == (32, 32, 8)
    row = run_trial(str(worlds / "empty.yaml"), module, 0, TINY)
    assert row["perception"] == "sconet" and row["perception_calls"] >= 1
    assert row["perception_latency_mean_s"] > 0
    assert row["status"] in ("success", "collision", "timeout", "planning_failure")


def test_a_turning_replan_starts_from_the_braking_point():
    from types import SimpleNamespace

    from occnav.robot import load_robot_config
    from occnav.trial.replanning import _brake_first
    from planners import PlanRequest, fence
    from planners.core import plan
    from planners.grid import InflatedGrid

    rc = load_robot_config(None)
    grid = np.zeros((40, 40, 16), np.int8)
    fence(grid)
    assert grid[0].all() and grid[:, -1].all() and not grid[1:-1, 1:-1].any()

    def request(pos, mode, goal=(2.0, -3.0, 0.0)):
        return PlanRequest(grid=grid, origin=(-4.0, -4.0, -0.1), voxel_m=0.2, start=tuple(pos), goal=goal,
                           costs=rc.planner_costs(), limits=rc.planner_limits(), start_mode=mode, seed=0,
                           robot_radius_m=0.4, max_iterations=200)

    g = InflatedGrid.from_request(request((0, 0, 0), "drive"))
    state = SimpleNamespace(position=np.zeros(3), velocity=np.array([1.0, 0.0, 0.0]))
    turn = plan(request((0, 0, 0), "drive"), grid=g)                     # the goal lies behind-right
    out = _brake_first(turn, request, g, state, "drive", rc, 30.0)
    # v^2 / (2 a) = 0.5 m straight ahead first, reached after 2 d / v = 1 s, then the new path
    assert np.allclose(out.waypoints[0], 0.0) and np.allclose(out.waypoints[1], [0.5, 0.0, 0.0])
    assert out.times_s[1] == pytest.approx(1.0) and len(out.modes) == len(out.waypoints) - 1
    ahead = plan(request((0, 0, 0), "drive", goal=(3.0, 0.0, 0.0)), grid=g)  # straight on: unchanged
    assert _brake_first(ahead, request, g, state, "drive", rc, 30.0) is ahead


def test_a_gated_network_skips_the_argmax_and_a_reused_one_gets_it_back(worlds, tmp_path):
    """The gate rebuilds labels from the probabilities, so a gated trial asks the network for
    none; a worker reuses its modules, so the next, ungated trial must get labels again."""
    import occrwkv
    from occnav.perception import make_module
    from occnav.trial.perceiving import Perceiving, gate

    model = occrwkv.build("sconet", "tiny")
    ckpt = tmp_path / "sconet_tiny.pt"
    occrwkv.save_checkpoint(model, ckpt)
    module = make_module("sconet", str(ckpt))
    rng = np.random.default_rng(0)
    occ = rng.random(module.grid.dims) < 0.1
    pts = np.concatenate([rng.uniform(0, 6, (200, 3)), rng.random((200, 1))], 1).astype(np.float32)
    gated = TrialConfig(**{**TINY.__dict__, "prediction_min_confidence": 0.3})
    Perceiving(module, gated, (0, 0))
    fast = module.complete(None, occ, pts, None)
    assert fast.labels is None and fast.probs is not None
    Perceiving(module, TINY, (0, 0))                    # ungated (threshold 0): labels again
    full = module.complete(None, occ, pts, None)
    assert full.labels is not None and full.labels.shape == module.grid.dims
    np.testing.assert_array_equal(fast.probs, full.probs)
    np.testing.assert_array_equal(gate(fast, 0.3), gate(full, 0.3))
    assert gate(full, 0.0) is full.labels


@pytest.mark.parametrize("map_scan", [False, True])
def test_a_module_that_reads_its_input_gets_intensities(worlds, map_scan):
    """Mapping scans skip the intensity model (the map reads xyz only), so a module reading
    the mapping scan (`perception_uses_map_scan`) must still be handed real intensities."""
    from occnav.perception import Completion, PerceptionModule

    class Recorder(PerceptionModule):
        name = "recorder"

        def __init__(self):
            self.intensities = []

        def complete(self, scan, local_occupancy, points_grid, pose):
            self.intensities.append(points_grid[:, 3].copy())
            return Completion(labels=np.zeros(self.grid.dims, np.uint8))

    module = Recorder()
    cfg = TrialConfig(**{**TINY.__dict__, "perception_uses_map_scan": map_scan, "time_limit_s": 3.0})
    run_trial(str(worlds / "empty.yaml"), module, 0, cfg)
    values = np.concatenate(module.intensities)
    assert len(module.intensities) >= 2 and len(values) > 100 and np.isfinite(values).all()


def test_the_path_clock_reaches_the_trial_and_a_clock_that_never_waits_changes_nothing(worlds):
    import dataclasses

    rows = {lag: run_trial(str(worlds / "pillar.yaml"), "none", 0, dataclasses.replace(TINY, track_max_lag_m=lag))
            for lag in (None, 1e6, 0.2)}
    strip = lambda r: {k: v for k, v in r.items() if k not in TIMING and not k.startswith("wall_")}
    # the replanner reads the controller's clock: equal to sim time without waits, so the rows agree
    assert strip(rows[None]) == strip(rows[1e6])
    assert rows[0.2]["success"] and rows[0.2]["movement_time_s"] != rows[None]["movement_time_s"]


WALL = """name: small-wall
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects:
  - {shape: box, class: building, center: [0.0, 0.0, 0.4], size: [0.4, 6.0, 0.8]}
"""


def record_plan_requests(monkeypatch) -> list:
    """The `PlanRequest`s a trial's replanner sends, in order (the planner still answers them)."""
    import occnav.trial.replanning as replanning

    seen = []
    real_plan = replanning.plan

    def recording_plan(req, grid=None):
        seen.append(req)
        return real_plan(req, grid=grid)

    monkeypatch.setattr(replanning, "plan", recording_plan)
    return seen


def test_the_landing_guard_reaches_the_planner_grown_from_observed_voxels_only(tmp_path, monkeypatch):
    """A wall across the whole world must be flown over; with the guard on, every plan request
    carries it, seeded with the map's observed obstacles and not with the oracle's predictions."""
    import dataclasses

    (tmp_path / "wall.yaml").write_text(WALL)
    seen = record_plan_requests(monkeypatch)
    row = run_trial(str(tmp_path / "wall.yaml"), "oracle", 0,
                    dataclasses.replace(TINY, landing_guard_m=0.4, landing_observed=True))
    assert row["success"] and row["fly_fraction"] > 0
    assert seen and all(r.landing_guard_m == 0.4 and r.landing_seeds is not None and r.landing_observed
                        for r in seen)
    assert all(not (r.landing_seeds & (r.grid != 1)).any() for r in seen)    # seeds are obstacles...
    inner = lambda m: m[1:-1, 1:-1]                                              # (the fence is no seed)
    assert any((inner(r.grid == 1) & ~inner(r.landing_seeds)).any() for r in seen)   # ...but not predictions
