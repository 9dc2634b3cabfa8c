"""Behaviour tests of the hybrid planner on small maps (10 x 10 x 3 m at 0.2 m)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planners import InflatedGrid, ModeCosts, ModeLimits, PlanRequest, path_is_valid, plan
from planners.api import OCCUPIED, UNKNOWN

V = 0.2
COSTS = ModeCosts(drive_j_per_m=15.0, fly_j_per_m=300.0, climb_j_per_m=30.0, takeoff_j=150.0, landing_j=150.0)
LIMITS = ModeLimits(drive_speed_mps=1.0, drive_accel_mps2=1.0, fly_speed_mps=1.5, fly_accel_mps2=1.5,
                    climb_rate_mps=0.8)
ORIGIN = (0.0, 0.0, -0.1)   # layer 0 is centred on the ground, as in the nav grid
AIR = ("takeoff", "fly", "land")


def empty(x_m=10.0, y_m=10.0, z_m=3.2) -> np.ndarray:
    return np.zeros((int(round(x_m / V)), int(round(y_m / V)), int(round(z_m / V))), np.int8)


def cells(lo_m: float, hi_m: float, axis_origin: float = 0.0) -> slice:
    return slice(int(round((lo_m - axis_origin) / V)), int(round((hi_m - axis_origin) / V)))


def wall_x(grid, x_m, height_m, y_from=0.0, y_to=None, value=OCCUPIED):
    y_to = grid.shape[1] * V if y_to is None else y_to
    grid[cells(x_m, x_m + 0.2), cells(y_from, y_to), cells(-0.1, height_m, -0.1)] = value
    return grid


def request(grid, start, goal, **kw) -> PlanRequest:
    return PlanRequest(grid=grid, origin=ORIGIN, voxel_m=V, start=start, goal=goal, costs=COSTS,
                       limits=LIMITS, time_budget_s=5.0, seed=kw.pop("seed", 0), **kw)


def air_points(r) -> np.ndarray:
    return r.waypoints[r.waypoints[:, 2] > 0.02]


def test_full_wall_is_flown_over_only_near_the_wall():
    g = wall_x(empty(), 5.0, 1.0)
    r = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    assert r.success, r.message
    assert any(m in AIR for m in r.modes) and "drive" in r.modes
    assert r.modes[0] == "drive" and r.modes[-1] == "drive"
    air = air_points(r)
    assert np.all(np.abs(air[:, 0] - 5.1) <= 2.0), air
    assert air[:, 2].max() >= 0.9  # body bottom above the 1 m wall (top of its voxels at 0.9 m)
    assert r.energy_j < COSTS.drive_j_per_m * 12 + COSTS.takeoff_j + COSTS.landing_j + COSTS.fly_j_per_m * 4.5


def test_gap_two_metres_off_the_line_is_driven_through():
    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.0, 5.2), cells(6.4, 7.6), :] = 0  # 1.2 m gap centred 2 m off the straight line y = 5
    r = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    assert r.success, r.message
    assert set(r.modes) == {"drive"}
    assert np.allclose(r.waypoints[:, 2], 0.0)
    crossing = r.waypoints[np.argmin(np.abs(r.waypoints[:, 0] - 5.1))]
    assert 6.0 < crossing[1] < 8.0 or np.any((r.waypoints[:-1, 0] < 5) & (r.waypoints[1:, 0] > 5))


def test_gap_behind_a_long_detour_is_not_worth_it():
    # hop: 300 J for take-off + landing, ~2.6 m of flight (up, across, down) ~ 800 J;
    # the only gap: ~92 m of extra driving ~ 1400 J
    g = wall_x(empty(6.0, 50.0), 3.0, 0.6)
    g[cells(3.0, 3.2), cells(48.0, 49.4), :] = 0
    r = plan(request(g, (1.0, 2.0, 0.0), (5.0, 2.0, 0.0)))
    assert r.success, r.message
    assert any(m in AIR for m in r.modes)
    assert r.length_m < 15.0


def test_obstacle_above_the_ceiling_is_driven_around():
    g = empty()
    g[cells(4.0, 6.0), cells(4.0, 6.0), :] = OCCUPIED  # full height: nothing to fly over
    r = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), ceiling_m=2.5))
    assert r.success, r.message
    dense = np.concatenate([np.linspace(a, b, 40) for a, b in zip(r.waypoints[:-1], r.waypoints[1:])])
    inside = (dense[:, 0] > 3.75) & (dense[:, 0] < 6.25) & (dense[:, 1] > 3.75) & (dense[:, 1] < 6.25)
    assert not inside.any()
    assert np.abs(dense[:, 1] - 5.0).max() > 1.0


def test_unknown_gap_optimistic_drives_pessimistic_flies():
    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.0, 5.2), cells(4.0, 6.0), cells(-0.1, 1.0, -0.1)] = UNKNOWN  # unseen part of the wall
    opt = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), unknown_policy="optimistic"))
    pes = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), unknown_policy="pessimistic"))
    assert opt.success and pes.success
    assert set(opt.modes) == {"drive"}          # unknown treated as free: through the gap
    assert any(m in AIR for m in pes.modes)     # unknown treated as wall: over it
    assert pes.energy_j > opt.energy_j + COSTS.takeoff_j


def _pillars(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = empty()
    for _ in range(10):
        i, j = rng.integers(8, 42, size=2)
        g[i:i + 4, j:j + 4, :rng.integers(3, 16)] = OCCUPIED
    g[:, :, :] = np.where(np.arange(50)[:, None, None] < 6, 0, g)   # start area free
    g[44:] = 0                                                      # goal area free
    return wall_x(g, 7.0, 0.8)


@pytest.mark.parametrize("seed", [0, 1])
def test_path_is_valid_and_timing_respects_limits(seed):
    g = _pillars(seed)
    req = request(g, (0.6, 1.0, 0.0), (9.4, 9.0, 0.0), seed=seed)
    r = plan(req)
    assert r.success, r.message
    inflated = InflatedGrid.from_request(req)
    w, t, v = r.waypoints, r.times_s, r.speeds_mps
    dense = np.concatenate([np.linspace(a, b, max(int(np.linalg.norm(b - a) / (V / 4)), 2))
                            for a, b in zip(w[:-1], w[1:])])
    assert inflated.is_valid(dense).all()
    assert np.allclose(w[0], req.start) and np.allclose(w[-1], req.goal)
    assert len(r.modes) == len(w) - 1 and len(t) == len(w) == len(v)
    assert v[0] == 0 and v[-1] == 0 and np.all(np.diff(t) > 0)
    for k, mode in enumerate(r.modes):
        L = np.linalg.norm(w[k + 1] - w[k])
        dt = t[k + 1] - t[k]
        vmax, amax = ((LIMITS.drive_speed_mps, LIMITS.drive_accel_mps2) if mode == "drive"
                      else (LIMITS.fly_speed_mps, LIMITS.fly_accel_mps2))
        assert max(v[k], v[k + 1]) <= vmax + 1e-9
        assert abs(v[k + 1] - v[k]) / dt <= amax + 1e-6
        assert dt == pytest.approx(2 * L / (v[k] + v[k + 1]), rel=1e-6)
        if mode != "drive":
            assert max(v[k], v[k + 1]) * abs(w[k + 1, 2] - w[k, 2]) / L <= LIMITS.climb_rate_mps + 1e-6
        else:
            assert w[k, 2] == 0 and w[k + 1, 2] == 0
    assert r.time_s == pytest.approx(t[-1])


def test_replanning_helpers_and_failures():
    g = wall_x(empty(), 5.0, 1.0)
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0))
    r = plan(req)
    assert path_is_valid(r, req)
    blocked = g.copy()
    blocked[cells(7.0, 7.6), :, :] = OCCUPIED                 # a new full-height wall after the first
    assert not path_is_valid(r, request(blocked, req.start, req.goal))
    assert path_is_valid(r, request(blocked, req.start, req.goal), from_time_s=r.time_s)  # nothing left
    bad = plan(request(g, (5.1, 5.0, 0.0), (9.0, 5.0, 0.0)))
    assert not bad.success and "start invalid" in bad.message
    bad = plan(request(g, (1.0, 5.0, 0.0), (5.1, 5.0, 0.0)))
    assert not bad.success and "goal invalid" in bad.message
    closed = g.copy()
    closed[cells(5.0, 5.2), :, :] = OCCUPIED                  # wall up to the top of the grid
    none = plan(request(closed, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), max_iterations=200))
    assert not none.success and "no path" in none.message


def test_a_time_window_checks_only_that_part_of_the_path():
    from planners import first_invalid_segment, remaining_path

    req = request(empty(), (1.0, 5.0, 0.0), (9.0, 5.0, 0.0))
    r = plan(req)
    assert r.success and not any(m in AIR for m in r.modes)
    blocked = empty()
    blocked[cells(7.0, 7.6), :, :] = OCCUPIED                 # a wall across the path, 6 m on
    wall = InflatedGrid.from_request(request(blocked, req.start, req.goal))
    # when the robot is at x = 5.5 m, short of the wall's inflated reach
    assert np.all(np.diff(r.waypoints[:, 0]) > 0)
    t_near = float(np.interp(5.5, r.waypoints[:, 0], r.times_s))
    assert path_is_valid(r, wall, 0.0, t_near)                # the wall lies beyond the window
    assert not path_is_valid(r, wall, 0.0, t_near + 3.0)      # ... and inside a longer one
    assert not path_is_valid(r, wall, 0.0)                    # no window: the whole rest
    assert first_invalid_segment(r, wall, 0.0, t_near) is None
    assert first_invalid_segment(r, wall, 0.0, t_near + 3.0) is not None
    part = remaining_path(r, 1.0, 2.0)
    assert part[0] == pytest.approx(remaining_path(r, 1.0)[0])
    assert part[-1] == pytest.approx(remaining_path(r, 2.0)[0])  # it ends where the robot is at 2 s


def test_optimising_planner_without_a_solution_falls_back_to_rrtconnect():
    g = wall_x(empty(), 5.0, 1.0)
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), planner="rrtstar", max_iterations=1)
    r = plan(req)     # one RRT* iteration cannot reach a goal 8 m away with a 4 m range
    assert r.success and "fallback" in r.message, r.message
    assert r.planner == "rrtstar" and r.iterations > 1
    assert path_is_valid(r, req)
    assert any(m in AIR for m in r.modes)      # the post-processed fallback still hops the wall
    ok = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), planner="rrtstar"))
    assert ok.success and ok.message == "ok"


def test_hybridconnect_drives_around_a_flyable_block_when_cheaper():
    # a 1.6 m cube on the straight line: hopping it costs > 800 J, driving round ~ 2 m more
    g = empty()
    g[cells(4.0, 6.0), cells(4.0, 6.0), cells(-0.1, 1.6, -0.1)] = OCCUPIED
    r = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), planner="hybridconnect"))
    assert r.success and set(r.modes) == {"drive"}
    assert r.energy_j < COSTS.drive_j_per_m * 11.0


SCRIPT = """
import json, numpy as np, sys
sys.path.insert(0, {root!r})
from tests.test_planner import _pillars, request, plan
r = plan(request(_pillars(3), (0.6, 1.0, 0.0), (9.4, 9.0, 0.0), seed=5))
r2 = plan(request(_pillars(3), (0.6, 1.0, 0.0), (9.4, 9.0, 0.0), seed=5))
print(json.dumps([r.waypoints.tolist(), r2.waypoints.tolist()]))
"""


def test_same_seed_same_path_within_and_across_processes_and_no_leaks():
    root = str(Path(__file__).resolve().parents[1])
    a = plan(request(_pillars(3), (0.6, 1.0, 0.0), (9.4, 9.0, 0.0), seed=5))
    b = plan(request(_pillars(3), (0.6, 1.0, 0.0), (9.4, 9.0, 0.0), seed=5))
    assert a.success and np.array_equal(a.waypoints, b.waypoints)
    proc = subprocess.run([sys.executable, "-c", SCRIPT.format(root=root)], capture_output=True, text=True,
                          timeout=60, cwd=root)
    assert proc.returncode == 0, proc.stderr
    assert "leaked" not in proc.stderr
    first, second = json.loads(proc.stdout.strip().splitlines()[-1])
    assert np.array_equal(np.array(first), a.waypoints) and np.array_equal(np.array(second), a.waypoints)


def test_a_price_on_driving_through_a_gap_makes_the_planner_hop_the_wall_instead():
    from planners import path_risk

    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.0, 5.2), cells(6.4, 7.6), :] = 0          # the gap of the test above: driven through
    free = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    assert set(free.modes) == {"drive"} and free.risk_j == 0.0
    field = np.zeros(g.shape[:2], np.float32)
    field[cells(4.0, 6.2), cells(6.0, 8.0)] = 2000.0     # J per metre driven in and around the gap
    zero = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), drive_risk_j_per_m=np.zeros_like(field)))
    assert np.array_equal(zero.waypoints, free.waypoints)   # a zero price changes nothing
    priced = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), drive_risk_j_per_m=field))
    assert priced.success and any(m in AIR for m in priced.modes)
    assert priced.risk_j == pytest.approx(path_risk(priced.waypoints, field, ORIGIN, V))
    assert priced.energy_j + priced.risk_j < free.energy_j + path_risk(free.waypoints, field, ORIGIN, V)
