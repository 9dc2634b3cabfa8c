"""`plan(PlanRequest) -> PlanResult` and the replanning helpers.

Pipeline: inflate the map (`planners.grid`), check start and goal, OMPL search in the
warped space (`planners.search`), back to real waypoints, energy-aware post-processing
and timing (`planners.postprocess`). The reported energy is `planners.energy` on the
final waypoints, the same model the search optimised.

The default planner and its iteration count were chosen with `experiments/perf/planner.py`
(see DEFAULT_PLANNER below and that script's docstring).
"""
from __future__ import annotations

import time

import numpy as np

from planners.api import PlanRequest, PlanResult
from planners.energy import path_energy
from planners.grid import InflatedGrid
from planners.postprocess import improve, modes_of, time_parametrize
from planners.search import PLANNERS, SearchConfig, solve_warped, unwarp_path

DEFAULT_PLANNER = "rrtstar"
DEFAULT_ITERATIONS = {"rrtstar": 400, "informedrrtstar": 400, "bitstar": 1500, "prmstar": 400,
                      "rrtconnect": 5000, "aorrtc": 1500}


def _fail(msg: str, t0: float, planner: str) -> PlanResult:
    return PlanResult(success=False, message=msg, planning_time_s=time.perf_counter() - t0, planner=planner)


def plan(req: PlanRequest, grid: InflatedGrid | None = None) -> PlanResult:
    """Plan on `req.grid`; pass a prebuilt `grid` to skip the inflation."""
    t0 = time.perf_counter()
    name = (req.planner or DEFAULT_PLANNER).lower()
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)}")
    g = grid if grid is not None else InflatedGrid.from_request(req)
    start = np.array(req.start, dtype=np.float64)
    goal = np.array(req.goal, dtype=np.float64)
    if req.start_mode == "drive" or g.on_ground(start[2]):
        start[2] = max(start[2], g.ground_z) if start[2] > g.ground_z + g.snap_m else g.ground_z
    if g.on_ground(goal[2]):
        goal[2] = g.ground_z
    if not g.is_valid(start)[0]:
        return _fail(f"start invalid: {tuple(np.round(start, 3))} is in collision or outside the map", t0, name)
    if not g.is_valid(goal)[0]:
        return _fail(f"goal invalid: {tuple(np.round(goal, 3))} is in collision or outside the map", t0, name)
    cfg = SearchConfig(planner=name, max_iterations=req.max_iterations or DEFAULT_ITERATIONS[name])
    out = solve_warped(g, start, goal, req.costs, req.goal_tolerance_m, req.time_budget_s, req.seed, cfg)
    if len(out.warped) < 2:
        return PlanResult(success=False, planner=name, iterations=out.iterations,
                          message=f"no path found within the budget ({out.iterations} iterations, "
                                  f"{req.time_budget_s:g} s)", planning_time_s=time.perf_counter() - t0)
    w = unwarp_path(out.warped, g.ground_z)
    if np.linalg.norm(w[-1] - goal) > 1e-6 and g.segment_valid(w[-1], goal):
        w = np.vstack([w, goal])
    w = improve(w, g, req.costs)
    modes = modes_of(w, g)
    pts, times, seg_modes, speeds = time_parametrize(w, modes, req.limits)
    return PlanResult(
        success=True, message="ok", waypoints=pts, times_s=times, modes=seg_modes,
        length_m=float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()),
        time_s=float(times[-1]), energy_j=path_energy(w, req.costs, g.ground_z, g.snap_m),
        planning_time_s=time.perf_counter() - t0, planner=name, speeds_mps=speeds, iterations=out.iterations)


def _remaining(result: PlanResult, from_time_s: float) -> np.ndarray:
    w, t = result.waypoints, result.times_s
    if from_time_s <= 0 or len(w) < 2:
        return w
    if from_time_s >= t[-1]:
        return w[-1:]
    k = int(np.searchsorted(t, from_time_s, side="right")) - 1
    f = (from_time_s - t[k]) / max(t[k + 1] - t[k], 1e-12)
    here = w[k] + f * (w[k + 1] - w[k])
    return np.vstack([here, w[k + 1:]])


def path_is_valid(result: PlanResult, request_or_grid, from_time_s: float = 0.0) -> bool:
    """Is the part of `result` after `from_time_s` still collision-free on this map?"""
    if not result.success:
        return False
    g = request_or_grid if isinstance(request_or_grid, InflatedGrid) else InflatedGrid.from_request(request_or_grid)
    w = _remaining(result, from_time_s)
    if len(w) == 1:
        return bool(g.is_valid(w)[0])
    return bool(g.path_valid(w).all())


def replan_from(state, req: PlanRequest, mode: str | None = None, grid: InflatedGrid | None = None) -> PlanResult:
    """Plan again from the robot's current position `state` (x, y, z) to `req.goal`."""
    z = float(state[2])
    m = mode or ("drive" if z <= req.ground_z + 0.02 else "fly")
    new = PlanRequest(**{**req.__dict__, "start": tuple(float(v) for v in state[:3]), "start_mode": m})
    return plan(new, grid=grid)
