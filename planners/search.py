"""The OMPL search: state space, validity, energy objective, planners, termination.

State space: R^3 (x, y, w). `w` is a *warped* height: the real bottom-of-body height is
z = max(w, ground_z). w ranges over [ground_z - band, ceiling], so OMPL's own (fast,
C++) uniform sampler puts a fraction band / (band + ceiling - ground_z) of all samples
on the ground without a custom sampler (these bindings cannot replace the space's state
sampler). A straight warped segment maps to a real path that drives while w <= ground_z
and flies above it; validity (`MotionValidator` subclass, pure-Python scalar lookups into
a bytes copy of the grid at half a voxel, coarse-first with early exit: ~10x faster per
motion than the earlier vectorised numpy check) and cost (`EnergyObjective.motionCost`, from `planners.energy`) both use that
real geometry, and `unwarp_path` turns the solution into real waypoints (inserting the
points where a segment leaves or reaches the ground).

Objective: `ob.OptimizationObjective` subclass overriding `motionCost` (energy) and
`motionCostHeuristic` (admissible: min per-metre cost x straight distance; BIT* uses it).
`setCostToGoHeuristic` cannot be called from Python, so informed samplers fall back to
plain sampling.

Planners by name: see `PLANNERS` ("hybridconnect" is a strategy of several RRTConnect
searches assembled in `planners.core`). `ground_only` restricts the space to w <= ground_z:
a driving-only search, used for ground-first attempts and for replacing flights. The search is bounded by a planner-iteration count
(`max_iterations`, a PlannerTerminationCondition callable counting its calls) and by
the request's time budget as a safety net. With the same seed, RRT*, InformedRRT*,
RRTConnect, hybridconnect, BIT* and AORRTC give the same path as long as the iteration bound (not the
time budget) ends the search; PRM* builds its roadmap in a background thread and is not
deterministic.

Seeding: OMPL's RNG is global. `seed_ompl(seed)` calls `ou.RNG.setSeed` before every
search; OMPL complains ("Random number generation already started") after the first
call but honours the seed, which the console level LOG_NONE keeps quiet. Tests check
same-seed-same-path both within one process and across processes.

No OMPL object outlives `solve_warped`; it returns plain numpy, so nanobind reports no
leaked instances at interpreter exit.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from planners.api import ModeCosts
from planners.energy import warped_motion_cost
from planners.grid import InflatedGrid

ou.setLogLevel(ou.LOG_NONE)

PLANNERS = ("rrtstar", "informedrrtstar", "bitstar", "prmstar", "rrtconnect", "aorrtc", "hybridconnect")
DETERMINISTIC = ("rrtstar", "informedrrtstar", "bitstar", "rrtconnect", "aorrtc", "hybridconnect")
OPTIMIZING = ("rrtstar", "informedrrtstar", "bitstar", "prmstar", "aorrtc")


def seed_ompl(seed: int) -> None:
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)  # OMPL treats seed 0 specially; keep user seeds 0.. distinct


@dataclass(frozen=True)
class SearchConfig:
    planner: str = "rrtstar"
    max_iterations: int = 1500
    ground_band_fraction: float = 0.5   # share of samples on the ground
    range_m: float = 4.0                # RRT-family steering distance
    goal_bias: float = 0.1
    rewire_factor: float = 1.1          # RRT*: k-nearest rewiring factor (OMPL default 1.1)
    ground_only: bool = False           # w <= ground_z everywhere: a driving-only (2D) search


class _EnergyObjective(ob.OptimizationObjective):
    def __init__(self, si, costs: ModeCosts, ground_z: float):
        super().__init__(si)
        self._p = (ground_z, costs.drive_j_per_m, costs.fly_j_per_m, costs.climb_j_per_m,
                   costs.takeoff_j, costs.landing_j)
        self._h = min(costs.drive_j_per_m, costs.fly_j_per_m)
        self._g = ground_z

    def stateCost(self, s):
        return ob.Cost(0.0)

    def motionCost(self, s1, s2):
        # inlined copy of planners.energy.warped_motion_cost: this runs ~200 times per iteration
        g, drive, fly, climb, takeoff, landing = self._p
        x1, y1, z1 = s1[0], s1[1], s1[2]
        x2, y2, z2 = s2[0], s2[1], s2[2]
        dxy = math.hypot(x2 - x1, y2 - y1)
        if z1 <= g:
            if z2 <= g:
                return ob.Cost(drive * dxy)
            f = (g - z1) / (z2 - z1)
            h = dxy * (1.0 - f)
            up = z2 - g
            return ob.Cost(drive * dxy * f + takeoff + fly * math.sqrt(h * h + up * up) + climb * up)
        if z2 > g:
            dz = z2 - z1
            return ob.Cost(fly * math.sqrt(dxy * dxy + dz * dz) + (climb * dz if dz > 0 else 0.0))
        f = (z1 - g) / (z1 - z2)
        h = dxy * f
        down = z1 - g
        return ob.Cost(fly * math.sqrt(h * h + down * down) + landing + drive * dxy * (1.0 - f))

    def motionCostHeuristic(self, s1, s2):
        g = self._g
        dz = max(s2[2], g) - max(s1[2], g)
        return ob.Cost(self._h * math.sqrt((s2[0] - s1[0]) ** 2 + (s2[1] - s1[1]) ** 2 + dz * dz))


class _GridChecker:
    """Scalar and vectorised lookups on an `InflatedGrid` in warped coordinates."""

    def __init__(self, grid: InflatedGrid):
        self.grid = grid
        X, Y, Z = grid.shape
        self._air = grid.air_ok.ravel().tobytes()
        self._ground = grid.ground_ok.ravel().tobytes()
        self._dims = (X, Y, Z)
        self._o = tuple(float(v) for v in grid.origin)
        self._inv = 1.0 / grid.voxel_m
        self._g = grid.ground_z
        self._snap = grid.ground_z + grid.snap_m
        self._step = 0.5 * grid.voxel_m
        self._zmax = grid.ceiling_z

    def valid(self, x: float, y: float, w: float) -> bool:
        X, Y, Z = self._dims
        i = int((x - self._o[0]) * self._inv)
        j = int((y - self._o[1]) * self._inv)
        if not (0 <= i < X and 0 <= j < Y) or x < self._o[0] or y < self._o[1]:
            return False
        if w <= self._snap:
            return self._ground[i * Y + j] == 1
        if w > self._zmax + 1e-9:
            return False
        k = int((w - self._o[2]) * self._inv)
        return self._air[(i * Y + j) * Z + min(k, Z - 1)] == 1

    def segment(self, a0, a1, a2, b0, b1, b2) -> bool:
        """Half-voxel samples of a warped segment (start excluded: it is in the tree), every
        8th from the end first (the new state is the likeliest to collide), then all.
        Pure-Python scalar lookups into bytes: an order of magnitude faster than numpy for
        the ~10-40 samples of a tree edge."""
        g = self._g
        za = a2 if a2 > g else g
        zb = b2 if b2 > g else g
        dx, dy, dw = b0 - a0, b1 - a1, b2 - a2
        n = int(math.sqrt(dx * dx + dy * dy + (zb - za) ** 2) / self._step) + 1
        X, Y, Z = self._dims
        ox, oy, oz = self._o
        inv, snap, zmax = self._inv, self._snap, self._zmax + 1e-9
        ground, air = self._ground, self._air
        inv_n = 1.0 / n
        for order in (range(n, 0, -8), range(1, n)):
            for s in order:
                t = s * inv_n
                x, y, w = a0 + t * dx, a1 + t * dy, a2 + t * dw
                if x < ox or y < oy:
                    return False
                i, j = int((x - ox) * inv), int((y - oy) * inv)
                if i >= X or j >= Y:
                    return False
                if w <= snap:
                    if not ground[i * Y + j]:
                        return False
                elif w > zmax:
                    return False
                else:
                    k = int((w - oz) * inv)
                    if not air[(i * Y + j) * Z + (k if k < Z else Z - 1)]:
                        return False
        return True


class _MotionValidator(ob.MotionValidator):
    def __init__(self, si, checker: _GridChecker):
        super().__init__(si)
        self._seg = checker.segment

    def checkMotion(self, s1, s2):
        return self._seg(s1[0], s1[1], s1[2], s2[0], s2[1], s2[2])


_OMPL_PLANNERS = {"rrtstar": "RRTstar", "informedrrtstar": "InformedRRTstar", "bitstar": "BITstar",
                  "prmstar": "PRMstar", "rrtconnect": "RRTConnect", "aorrtc": "AORRTC"}


def _make_planner(name: str, si, cfg: SearchConfig):
    if name not in _OMPL_PLANNERS:
        raise ValueError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)}")
    p = getattr(og, _OMPL_PLANNERS[name])(si)
    if hasattr(p, "setRange"):
        p.setRange(cfg.range_m)
    if hasattr(p, "setRewireFactor"):
        p.setRewireFactor(cfg.rewire_factor)
    if hasattr(p, "setGoalBias"):
        p.setGoalBias(cfg.goal_bias)
    return p


@dataclass
class SearchOutcome:
    warped: np.ndarray      # [N, 3] solution states in warped coordinates (empty: none)
    exact: bool
    iterations: int
    cost_j: float
    deadline_hit: bool = False   # the wall-clock safety net ended the search


def solve_warped(grid: InflatedGrid, start, goal, costs: ModeCosts, goal_tolerance_m: float,
                 time_budget_s: float, seed: int, cfg: SearchConfig) -> SearchOutcome:
    checker = _GridChecker(grid)
    g = grid.ground_z
    height = max(grid.ceiling_z - g, 1e-3)
    band = height * cfg.ground_band_fraction / max(1.0 - cfg.ground_band_fraction, 1e-3)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for a in range(2):
        bounds.setLow(a, float(grid.lo[a]))
        bounds.setHigh(a, float(grid.hi[a]) - 1e-6)
    bounds.setLow(2, g - band)
    bounds.setHigh(2, g if cfg.ground_only else float(grid.ceiling_z))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    valid = checker.valid
    si.setStateValidityChecker(lambda s: valid(s[0], s[1], s[2]))
    mv = _MotionValidator(si, checker)
    si.setMotionValidator(mv)
    si.setup()
    s0, s1 = si.allocState(), si.allocState()
    s0[0], s0[1], s0[2] = (float(v) for v in start)
    s1[0], s1[1], s1[2] = (float(v) for v in goal)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(s0, s1, goal_tolerance_m)
    obj = _EnergyObjective(si, costs, g)
    pdef.setOptimizationObjective(obj)
    seed_ompl(seed)
    planner = _make_planner(cfg.planner, si, cfg)
    planner.setProblemDefinition(pdef)
    planner.setup()
    count = [0]
    deadline = time.perf_counter() + time_budget_s
    limit = cfg.max_iterations

    timed_out = [False]

    def stop() -> bool:
        count[0] += 1
        if count[0] > limit:
            return True
        # the safety net: checked every 64 iterations (a clock read per iteration costs), and
        # recorded, since a search cut by the clock depends on the machine
        if count[0] % 64 == 0 and time.perf_counter() > deadline:
            timed_out[0] = True
        return timed_out[0]

    ptc = ob.PlannerTerminationCondition(stop)
    if cfg.planner not in OPTIMIZING:
        # not optimising: stop at the first solution
        ptc = ob.plannerOrTerminationCondition(ptc, ob.exactSolnPlannerTerminationCondition(pdef))
    planner.solve(ptc)
    out = SearchOutcome(np.zeros((0, 3)), False, count[0], math.inf, timed_out[0])
    if pdef.hasExactSolution():
        path = pdef.getSolutionPath()
        states = path.getStates()
        out = SearchOutcome(np.array([[s[0], s[1], s[2]] for s in states], dtype=np.float64),
                            True, count[0], path.cost(obj).value(), timed_out[0])
    del planner, pdef, obj, mv, si, space, ptc
    return out


def unwarp_path(warped: np.ndarray, ground_z: float) -> np.ndarray:
    """Real waypoints of a warped polyline: clamp at the ground, add the crossings."""
    pts = [warped[0]]
    for a, b in zip(warped[:-1], warped[1:]):
        if (a[2] - ground_z) * (b[2] - ground_z) < 0:
            t = (ground_z - a[2]) / (b[2] - a[2])
            pts.append(a + t * (b - a))
        pts.append(b)
    w = np.array(pts, dtype=np.float64)
    w[:, 2] = np.maximum(w[:, 2], ground_z)
    return w
