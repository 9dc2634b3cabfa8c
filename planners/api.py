"""The planner's input and output: plain numbers and numpy arrays, no occnav types.

The robot in `occnav` fills `ModeCosts` and `ModeLimits` from its energy model; the
trial fills `PlanRequest` from its world-frame voxel map; the controller tracks
`PlanResult.waypoints` at `PlanResult.times_s` with the mode of each segment.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FREE, OCCUPIED, UNKNOWN = 0, 1, -1
MODES = ("drive", "takeoff", "fly", "land")
UNKNOWN_POLICIES = ("optimistic", "pessimistic")


class PlannerError(ValueError):
    """A request the planners cannot take (an unknown planner or policy): the one error type of
    this package. `.file` (always None), `.field` (the request field at fault) and `.message`;
    `str()` is one line. A ValueError, as these were before it existed."""

    exit_code = 2

    def __init__(self, message: str, field: str | None = None):
        self.file, self.field, self.message = None, field, message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self):
        return type(self), (self.message, self.field)


def check_planner_name(name: str) -> str:
    """The lower-case planner name, or PlannerError if no planner has it."""
    from planners.search import PLANNERS  # lazy: OMPL loads only when a request names a planner

    if not isinstance(name, str) or name.lower() not in PLANNERS:
        raise PlannerError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)}", "planner")
    return name.lower()


def check_unknown_policy(policy: str) -> str:
    if policy not in UNKNOWN_POLICIES:
        raise PlannerError(f"unknown_policy must be 'optimistic' or 'pessimistic', got {policy!r}",
                           "unknown_policy")
    return policy


@dataclass(frozen=True)
class ModeCosts:
    """Energy per unit of motion, in joules."""

    drive_j_per_m: float
    fly_j_per_m: float
    climb_j_per_m: float      # per metre of ascent, on top of fly_j_per_m
    takeoff_j: float
    landing_j: float


@dataclass(frozen=True)
class ModeLimits:
    drive_speed_mps: float = 1.0
    drive_accel_mps2: float = 1.0
    fly_speed_mps: float = 1.5
    fly_accel_mps2: float = 1.5
    climb_rate_mps: float = 0.8


@dataclass
class PlanRequest:
    """A planning query on a world-aligned voxel map.

    `grid` is int8 [X, Y, Z] with FREE / OCCUPIED / UNKNOWN, obstacles only (no ground
    voxels); voxel (0, 0, 0) has its min corner at `origin` (world frame). Positions are the
    bottom centre of the robot body; driving means z == ground_z.
    """

    grid: np.ndarray
    origin: tuple[float, float, float]
    voxel_m: float
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    costs: ModeCosts
    limits: ModeLimits = field(default_factory=ModeLimits)
    robot_radius_m: float = 0.3
    robot_height_m: float = 0.3
    start_mode: str = "drive"           # "drive" or "fly"
    # A wall-clock safety net, not the budget: searches are bounded by `max_iterations`, so a
    # plan is the same on any machine and under any load; when this net fires (a pathological
    # map on a very slow machine) the result says so in `deadline_hit`.
    time_budget_s: float = 30.0
    unknown_policy: str = "optimistic"  # unknown space is free ("optimistic") or occupied
    planner: str | None = None          # None: the measured default
    seed: int = 0
    ground_z: float = 0.0
    ceiling_m: float | None = None      # highest allowed bottom-of-body height; None: top of grid
    goal_tolerance_m: float = 0.5
    max_iterations: int | None = None   # OMPL planner iterations; None: the planner's default
    restarts: int | None = None         # hybridconnect: warped-space RRTConnect runs; None: default
    # descents keep clear of unknown voxels within this distance of occupied ones (m; None: off):
    # the post-processing moves a refused landing to the cheapest nearby point with a clear
    # column (`planners.grid.landing_blocked`, `postprocess.guard_landings`); the search and
    # `path_is_valid` do not use it
    landing_guard_m: float | None = None
    # bool [X, Y, Z]: the occupied voxels the guard grows from (None: every OCCUPIED voxel of
    # `grid`); a caller whose grid holds predicted obstacles passes the observed ones
    landing_seeds: np.ndarray | None = None
    # with the guard: a descent whose column holds any unknown voxel first moves to the nearest
    # ring (up to `postprocess.LANDING_SEARCH_M`), then the first point along the path, with a
    # column the scans saw free all the way down; only where there is none does the guarded map
    # decide. A LiDAR cannot see under itself (its lowest beam, its minimum range), so a box met
    # only by the blind cone leaves no occupied voxel for the guard to grow from
    landing_observed: bool = False
    # bool [X, Y, Z] (None: none): unknown voxels that `landing_observed` counts as seen free: a
    # caller's word that they are clear (a network's confident free space, `TrialConfig.landing_clear_max_p`).
    # Only the observed-landing map reads it; the search, the guard and validity do not
    landing_clear: np.ndarray | None = None
    # float [X, Y] (None: none): an extra cost per metre driven through each column, in J
    # (`planners.risk.drive_risk_field`: a price on likely but unconfirmed obstacles). It ranks
    # hybridconnect's candidates and the flight repairs (energy + risk) and is reported in
    # `PlanResult.risk_j`; the OMPL search and `energy_j` do not include it
    drive_risk_j_per_m: np.ndarray | None = None

    def __post_init__(self):
        """A bad request fails here as a PlannerError, not inside the search."""
        if self.planner is not None:
            check_planner_name(self.planner)
        check_unknown_policy(self.unknown_policy)
        if self.landing_guard_m is not None and not self.landing_guard_m > 0:
            raise PlannerError(f"must be > 0 or None (off), got {self.landing_guard_m!r}", "landing_guard_m")
        if self.landing_observed and self.landing_guard_m is None:
            raise PlannerError("needs landing_guard_m (the map an unobserved landing falls back to)", "landing_observed")
        c = self.landing_clear
        if c is not None and (np.shape(c) != np.shape(self.grid) or np.asarray(c).dtype != bool):
            raise PlannerError(f"must be a bool array matching the grid {np.shape(self.grid)}, got "
                               f"{np.asarray(c).dtype} {np.shape(c)}", "landing_clear")
        if c is not None and not self.landing_observed:
            raise PlannerError("needs landing_observed (the only map that reads it)", "landing_clear")
        r = self.drive_risk_j_per_m
        if r is not None and (np.shape(r) != np.shape(self.grid)[:2] or not np.all(np.asarray(r) >= 0)):
            raise PlannerError(f"must be a non-negative [X, Y] array matching the grid {np.shape(self.grid)[:2]}, "
                               f"got shape {np.shape(r)}", "drive_risk_j_per_m")


@dataclass
class PlanResult:
    success: bool
    message: str = ""
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # [N, 3] world
    times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))          # [N], from 0
    modes: list[str] = field(default_factory=list)                             # [N - 1], one of MODES
    length_m: float = 0.0
    time_s: float = 0.0
    energy_j: float = 0.0
    planning_time_s: float = 0.0
    planner: str = ""
    speeds_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))      # [N] speed at each waypoint
    iterations: int = 0                                                        # OMPL planner iterations used
    deadline_hit: bool = False   # the wall-clock safety net cut a search: not reproducible
    risk_j: float = 0.0          # `PlanRequest.drive_risk_j_per_m` along the driven parts (not in energy_j)


def blocked_mask(grid: np.ndarray, unknown_policy: str = "optimistic") -> np.ndarray:
    """bool [X, Y, Z]: the voxels that shape the inflated map (OCCUPIED, and UNKNOWN when
    pessimistic). Two grids with the same mask give the same `InflatedGrid`."""
    b = grid == OCCUPIED
    if unknown_policy == "pessimistic":
        b |= grid == UNKNOWN
    return b


def fence(grid: np.ndarray) -> np.ndarray:
    """Mark the outermost voxel columns of a planner grid [X, Y, Z] OCCUPIED (in place) and
    return it: the world ends at the map's edge, so no optimistic route squeezes along it."""
    grid[[0, -1], :, :] = OCCUPIED
    grid[:, [0, -1], :] = OCCUPIED
    return grid
