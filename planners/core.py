"""`plan(PlanRequest) -> PlanResult` and the replanning helpers.

Pipeline: inflate the map (`planners.grid`), check start and goal, OMPL search in the
warped space (`planners.search`), back to real waypoints, energy-aware post-processing
and timing (`planners.postprocess`). The reported energy is `planners.energy` on the
final waypoints, the same model the search optimised.

Default planner "hybridconnect" (all searches are OMPL RRTConnect): a drive-only search
start -> goal when both lie in one ground component, plus HYBRID_RESTARTS warped-space
searches; each path is post-processed, and each of its flight stretches is replaced by a
drive-only detour or by "drive to the obstacle, hop only over it" (`split_flight`) when
cheaper; the cheapest result wins. Any other optimising planner that finds nothing in
its iteration budget falls back to one RRTConnect run (message "ok (rrtconnect fallback)").
Deterministic for a seed: everything is bounded by iterations; the time budget is only a
safety net, and a result it cut says so (`PlanResult.deadline_hit`); PRM* is not
deterministic.

Measured (`OMP_NUM_THREADS=1 .venv/bin/python experiments/perf/planner.py`: 4 families x
2 maps x 3 seeds, reference = best of 4 long runs (RRT* 3000 it. / hybridconnect 12
restarts) and all short runs; prebuilt InflatedGrid; busy shared 2-core machine, all
planners in the same run), over all families:

    planner           success  median ms  E/best med  E/best p90
    hybridconnect        100%         54       1.033       1.126
    rrtconnect           100%          9       1.431       5.601
    rrtstar (400 it.)    100%         94       1.146       3.941
    informedrrtstar      100%         80       1.146       3.941
    bitstar              100%        298       1.144       3.427
    aorrtc               100%        536       1.234       5.960

Per family hybridconnect: wall-pillars 142 ms / 1.033 (p90 1.432), urban 41 / 1.016,
forest 43 / 1.024, corridor 201 ms / 1.109. Hence DEFAULT_PLANNER = "hybridconnect".
"""
from __future__ import annotations

import time

import numpy as np

from planners.api import PlanRequest, PlanResult
from planners.energy import path_energy
from planners.grid import InflatedGrid
from planners.risk import path_risk
from planners.postprocess import densify_xy, improve, modes_of, reprofiled, time_parametrize
from planners.search import PLANNERS, SearchConfig, solve_warped, unwarp_path

DEFAULT_PLANNER = "hybridconnect"
DEFAULT_ITERATIONS = {"rrtstar": 400, "informedrrtstar": 400, "bitstar": 1500, "prmstar": 400,
                      "rrtconnect": 5000, "aorrtc": 1500, "hybridconnect": 5000}
HYBRID_RESTARTS = 3          # hybridconnect: warped-space RRTConnect runs (distinct sub-seeds)
REPAIR_ITERATIONS = 1000     # ground-only RRTConnect budget for replacing one flight stretch
FALLBACK_ITERATIONS = 5000   # RRTConnect after an optimising planner found nothing


def _fail(msg: str, t0: float, planner: str) -> PlanResult:
    return PlanResult(success=False, message=msg, planning_time_s=time.perf_counter() - t0, planner=planner)


class _LandingMap:
    """`build(req)` (an `InflatedGrid.for_*landings`), built on the first descent it is asked
    about: from this request's grid, since the inflated map may be reused across requests whose
    unknown voxels differ."""

    def __init__(self, req: PlanRequest, build):
        self.req, self.build, self.grid = req, build, None

    def segment_valid(self, a, b) -> bool:
        if self.grid is None:
            self.grid = self.build(self.req)
        return self.grid.segment_valid(a, b)


def _landing_maps(req: PlanRequest):
    """(guarded, observed) landing maps for `improve`; None where the request has none."""
    if req.landing_guard_m is None:
        return None
    guarded = _LandingMap(req, InflatedGrid.for_landings)
    observed = _LandingMap(req, InflatedGrid.for_observed_landings) if req.landing_observed else None
    return guarded, observed


class _Searcher:
    """One planning call's OMPL searches, each post-processed into real waypoints."""

    def __init__(self, g: InflatedGrid, req: PlanRequest):
        self.g, self.req, self.iterations = g, req, 0
        self.deadline = time.perf_counter() + req.time_budget_s
        self.deadline_hit = False
        self.landing = _landing_maps(req)

    def raw(self, planner: str, a, b, seed: int, iterations: int, ground_only: bool = False):
        """Real waypoints a -> b from one OMPL search (None: nothing found)."""
        budget = self.deadline - time.perf_counter()
        if budget <= 0:
            self.deadline_hit = True
            return None
        cfg = SearchConfig(planner=planner, max_iterations=iterations, ground_only=ground_only)
        out = solve_warped(self.g, a, b, self.req.costs, self.req.goal_tolerance_m, budget, seed, cfg)
        self.iterations += out.iterations
        self.deadline_hit |= out.deadline_hit
        if len(out.warped) < 2:
            return None
        w = unwarp_path(out.warped, self.g.ground_z)
        if np.linalg.norm(w[-1] - b) > 1e-6 and self.g.segment_valid(w[-1], b):
            w = np.vstack([w, b])
        return w

    def improved(self, planner: str, a, b, seed: int, iterations: int, ground_only: bool = False):
        w = self.raw(planner, a, b, seed, iterations, ground_only)
        return None if w is None else improve(w, self.g, self.req.costs, self.landing)

    def energy(self, w) -> float:
        return path_energy(w, self.req.costs, self.g.ground_z, self.g.snap_m)

    def risk(self, w) -> float:
        return path_risk(w, self.req.drive_risk_j_per_m, self.g.origin, self.g.voxel_m, self.g.ground_z, self.g.snap_m)

    def cost(self, w) -> float:
        """What candidates are ranked by: the energy, plus the request's price on risky driving."""
        e = self.energy(w)
        return e if self.req.drive_risk_j_per_m is None else e + self.risk(w)

    def ground_leg(self, a, b, seed: int):
        """Drive-only path a -> b (None: none found); a bare point when a == b."""
        if np.linalg.norm(np.asarray(a) - b) < 1e-9:
            return np.asarray(a)[None]
        if not self.g.same_ground_component(a, b):
            return None
        d = self.improved("rrtconnect", a, b, seed, REPAIR_ITERATIONS, ground_only=True)
        return d if d is not None and np.allclose(d[-1], b) else None

    def split_flight(self, stretch: np.ndarray, seed: int):
        """Drive inside each ground component the flight passes over and hop only between
        them: ground-only RRTConnect legs joined by straight hops along the flown route,
        re-profiled into take-off / fly / land (None: not possible or invalid)."""
        g = self.g
        xy, _ = densify_xy(stretch, 0.5 * g.voxel_m)
        comp = g.ground_component(xy)
        pieces, k = [], 0
        while True:
            last = int(np.flatnonzero(comp == comp[k])[-1])
            pieces.append((k, last))
            nxt = np.flatnonzero(comp[last + 1:] != 0)
            if not len(nxt):
                break
            k = last + 1 + int(nxt[0])
        if len(pieces) < 2 or pieces[-1][1] != len(xy) - 1:
            return None
        z0 = g.ground_z
        out = []
        for n, (i, j) in enumerate(pieces):
            a = stretch[0] if i == 0 else np.array([*xy[i], z0])
            b = stretch[-1] if j == len(xy) - 1 else np.array([*xy[j], z0])
            leg = self.ground_leg(a, b, seed + 104729 * (n + 1))
            if leg is None:
                return None
            out.append(leg)
        cand = reprofiled(np.vstack(out), g, self.req.costs)
        if cand is None or not g.path_valid(cand).all():
            return None
        return improve(cand, g, self.req.costs, self.landing)

    def repair_flights(self, w: np.ndarray, seed: int) -> np.ndarray:
        """Each flight stretch (take-off ground point .. landing ground point) is replaced by
        a ground-only RRTConnect detour, or by driving to the obstacle and hopping only over
        it (`split_flight`), when that costs less energy."""
        g = self.g
        ground = np.asarray(g.on_ground(w[:, 2]))
        k, changed = 0, False
        out = [w[:1]]
        while k < len(w) - 1:
            if ground[k] and not ground[k + 1]:
                e = k + 1
                while e < len(w) and not ground[e]:
                    e += 1
                if e < len(w):
                    stretch = w[k:e + 1]
                    sub = seed + 7919 * (k + 1)
                    d = self.ground_leg(w[k], w[e], sub)
                    if d is None:
                        d = self.split_flight(stretch, sub)
                    if d is not None and self.cost(d) < self.cost(stretch) - 1e-9:
                        out.append(d[1:])
                        changed, k = True, e
                        continue
                out.append(w[k + 1:e + 1])
                k = e
                continue
            out.append(w[k + 1:k + 2])
            k += 1
        if not changed:
            return w
        return improve(np.vstack(out), g, self.req.costs, self.landing)

    def hybrid_connect(self, start, goal, seed: int, iterations: int, restarts: int = HYBRID_RESTARTS):
        """Drive-only RRTConnect (when start and goal share a ground component), then
        `HYBRID_RESTARTS` warped-space RRTConnect runs whose flights are repaired; the
        cheapest post-processed path wins."""
        cands = []
        if self.g.same_ground_component(start, goal):
            w = self.improved("rrtconnect", start, goal, seed, iterations, ground_only=True)
            if w is not None:
                cands.append(w)
        for r in range(restarts):
            sub = seed * 1000 + r + 1
            w = self.improved("rrtconnect", start, goal, sub, iterations)
            if w is not None:
                cands.append(self.repair_flights(w, sub))
        return min(cands, key=self.cost) if cands else None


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
    s = _Searcher(g, req)
    iters = req.max_iterations or DEFAULT_ITERATIONS[name]
    if name == "hybridconnect":
        w = s.hybrid_connect(start, goal, req.seed, iters, req.restarts or HYBRID_RESTARTS)
    else:
        w = s.improved(name, start, goal, req.seed, iters)
    message = "ok"
    if w is None and name not in ("rrtconnect", "hybridconnect") and not s.deadline_hit:
        # an optimising planner can use its whole iteration budget without reaching the goal
        # region; one RRTConnect run usually finds a path at once
        w = s.improved("rrtconnect", start, goal, req.seed, FALLBACK_ITERATIONS)
        message = "ok (rrtconnect fallback)"
    if w is None:
        cut = f", cut by the {req.time_budget_s:g} s safety net" if s.deadline_hit else ""
        return PlanResult(success=False, planner=name, iterations=s.iterations, deadline_hit=s.deadline_hit,
                          message=f"no path found within the budget ({s.iterations} iterations{cut})",
                          planning_time_s=time.perf_counter() - t0)
    modes = modes_of(w, g)
    pts, times, seg_modes, speeds = time_parametrize(w, modes, req.limits)
    return PlanResult(
        success=True, message=message, waypoints=pts, times_s=times, modes=seg_modes,
        length_m=float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()),
        time_s=float(times[-1]), energy_j=s.energy(w),
        planning_time_s=time.perf_counter() - t0, planner=name, speeds_mps=speeds, iterations=s.iterations,
        deadline_hit=s.deadline_hit, risk_j=s.risk(w))


def remaining_path(result: PlanResult, from_time_s: float, until_time_s: float | None = None) -> np.ndarray:
    """[M, 3] waypoints of `result` after `from_time_s`: the interpolated point there, then
    the later waypoints (one point once the path's time is over); with `until_time_s`, only up
    to the interpolated point at that time."""
    w, t = result.waypoints, result.times_s
    if len(w) < 2:
        return w
    if until_time_s is not None and until_time_s < t[-1]:
        k = int(np.searchsorted(t, until_time_s, side="right")) - 1
        w, t = np.vstack([w[:k + 1], _point_at(w, t, k, until_time_s)]), np.append(t[:k + 1], until_time_s)
    if from_time_s <= 0:
        return w
    if from_time_s >= t[-1]:
        return w[-1:]
    k = int(np.searchsorted(t, from_time_s, side="right")) - 1
    return np.vstack([_point_at(w, t, k, from_time_s), w[k + 1:]])


def _point_at(w: np.ndarray, t: np.ndarray, k: int, time_s: float) -> np.ndarray:
    f = (time_s - t[k]) / max(t[k + 1] - t[k], 1e-12)
    return w[k] + f * (w[k + 1] - w[k])


def path_is_valid(result: PlanResult, request_or_grid, from_time_s: float = 0.0,
                  until_time_s: float | None = None) -> bool:
    """Is the part of `result` after `from_time_s` (and before `until_time_s`, if given) still
    collision-free on this map?"""
    if not result.success:
        return False
    g = request_or_grid if isinstance(request_or_grid, InflatedGrid) else InflatedGrid.from_request(request_or_grid)
    w = remaining_path(result, from_time_s, until_time_s)
    if len(w) == 1:
        return bool(g.is_valid(w)[0])
    return bool(g.path_valid(w).all())


def first_invalid_segment(result: PlanResult, grid: InflatedGrid, from_time_s: float = 0.0,
                          until_time_s: float | None = None):
    """(index, from xyz, to xyz) of the first segment of the rest of `result` (up to
    `until_time_s`, if given) that is no longer valid on `grid`, or None: what a replanning log
    says about an invalidated path."""
    w = remaining_path(result, from_time_s, until_time_s)
    if len(w) < 2:
        return None if grid.is_valid(w)[0] else (0, w[0], w[0])
    bad = np.flatnonzero(~grid.path_valid(w))
    return None if not len(bad) else (int(bad[0]), w[bad[0]], w[bad[0] + 1])


def remaining_risk(result: PlanResult, from_time_s: float, field, origin, voxel_m: float,
                   ground_z: float = 0.0) -> float:
    """`planners.risk.path_risk` of the part of `result` after `from_time_s` on `field` (J): the
    price a tracked path pays on today's map, which may hold risks its plan did not see."""
    from planners.grid import SNAP_M

    if field is None or len(result.waypoints) < 2 or from_time_s >= result.times_s[-1]:
        return 0.0
    return path_risk(remaining_path(result, from_time_s), field, origin, voxel_m, ground_z, SNAP_M)


def remaining_energy(result: PlanResult, from_time_s: float, costs, ground_z: float = 0.0) -> float:
    """Planner-model energy (J) of the part of `result` after `from_time_s`: what a new plan
    must beat to replace it."""
    from planners.grid import SNAP_M

    if len(result.waypoints) < 2 or from_time_s >= result.times_s[-1]:
        return 0.0
    return float(path_energy(remaining_path(result, from_time_s), costs, ground_z, SNAP_M))
