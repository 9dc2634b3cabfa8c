"""Energy-aware hybrid aerial-ground planner on OMPL (numpy + ompl only)."""
from planners.api import FREE, MODES, OCCUPIED, UNKNOWN, ModeCosts, ModeLimits, PlanRequest, PlanResult

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "MODES", "ModeCosts", "ModeLimits", "PlanRequest", "PlanResult"]
