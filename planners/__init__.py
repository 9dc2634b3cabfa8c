"""Energy-aware hybrid aerial-ground planner on OMPL (numpy + scipy + ompl only).

`plan(PlanRequest) -> PlanResult`; `path_is_valid(result, request_or_grid, from_time_s)`,
`remaining_path` / `remaining_energy` / `remaining_risk` (the rest of a path being tracked), the
price of likely obstacles (`drive_risk_field`, `path_risk`) and the grid surgery a caller needs
(`fence`, `blocked_mask`). See `planners.core` (pipeline), `planners.grid` (inflated
occupancy), `planners.search` (OMPL set-up), `planners.energy` (cost model) and
`planners.postprocess` (shortcutting, smoothing, timing).
"""
from planners.api import (FREE, MODES, OCCUPIED, UNKNOWN, ModeCosts, ModeLimits, PlanRequest, PlanResult,
                          blocked_mask, fence)
from planners.core import (DEFAULT_PLANNER, first_invalid_segment, path_is_valid, plan, remaining_energy,
                           remaining_path, remaining_risk)
from planners.grid import InflatedGrid
from planners.risk import drive_risk_field, path_risk
from planners.search import PLANNERS

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "MODES", "ModeCosts", "ModeLimits", "PlanRequest", "PlanResult",
           "plan", "path_is_valid", "remaining_path", "remaining_energy", "remaining_risk", "drive_risk_field",
           "path_risk", "first_invalid_segment", "fence",
           "blocked_mask", "InflatedGrid", "PLANNERS", "DEFAULT_PLANNER"]
