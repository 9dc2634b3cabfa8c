"""Energy-aware hybrid aerial-ground planner on OMPL (numpy + scipy + ompl only).

`plan(PlanRequest) -> PlanResult`; `path_is_valid(result, request_or_grid, from_time_s)`;
`replan_from(state, request)`. See `planners.core` (pipeline), `planners.grid` (inflated
occupancy), `planners.search` (OMPL set-up), `planners.energy` (cost model) and
`planners.postprocess` (shortcutting, smoothing, timing).
"""
from planners.api import FREE, MODES, OCCUPIED, UNKNOWN, ModeCosts, ModeLimits, PlanRequest, PlanResult
from planners.core import DEFAULT_PLANNER, path_is_valid, plan, replan_from
from planners.grid import InflatedGrid
from planners.search import PLANNERS

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "MODES", "ModeCosts", "ModeLimits", "PlanRequest", "PlanResult",
           "plan", "path_is_valid", "replan_from", "InflatedGrid", "PLANNERS", "DEFAULT_PLANNER"]
