"""Replanning: the planner's view of the map, the path being tracked, and when to change it.

- The map the planner sees: the voxel map (observed + fused predictions), its outer ring fenced
  (the world ends at its bounds), inflated by the robot; rebuilt only when its blocked voxels
  change (most scans only turn unknown into free).
- When: every `replan_period_s`, when the new map invalidates the rest of the path, or when the
  path ends short of the goal. A periodic plan replaces a still-valid path only if it saves
  `replan_improvement` of the remaining energy (sampling planners return a different route each
  call; switching every second makes the robot dither).
- From where: a new path that turns away from the robot's motion starts at its braking point;
  a start inside the inflated margin plans from the nearest valid point (escape).
- Stall recovery (`occnav.trial.stall`): after `stall_recovery_s` without getting closer to the
  goal, plans price driving like flying until the robot has landed closer.
- Far blocks by predictions (`TrialConfig.prediction_invalidate_within_s`, gated modules, off by
  default): the tracked path is invalidated by the completed map only within that many seconds
  ahead, and by the observed map anywhere; a prediction farther on is weighed by the periodic
  replans' keep-or-replace rule instead of forcing a new route each time it moves.
- Fallback: when the completed map has no path but the observed map (no predictions) has one,
  the robot follows that path, validated against the observed map only, so that new predictions
  do not invalidate it each cycle; the completed map is tried again every `fallback_retry_s`.
  Only when the observed map has no path either does a planning failure count.
- Likely obstacles (`TrialConfig.prediction_risk_min_confidence`, off by default: rules 11 and 12
  did not ship it): voxels a network found likely but below its gate put a price on driving past
  them (`planners.risk`), and it decides one thing only: whether to drive or to fly. A drive-only
  plan on the completed map is matched by one on the cautious map, where the likely obstacles that
  drive runs past block (each 26-connected component whole; the rest stay free for a landing); if
  that one flies and costs less energy than the drive plus its price, it is taken
  (`prediction_risk_hop_ahead`: only if it takes off no farther from the goal than the robot is). The
  keep-or-replace rule adds the price to whichever of the tracked and the new path drives only,
  when the other flies. Between two drives the price plays no part: a wrong drive costs a few
  metres, and the likely layer's voxels are obstacles less than a third of the time (rule 11: route
  choices between drives, priced, cost 4-39 % more time in corridors, urban and forests, where the
  oracle gains little). The tracked path is checked on the completed map either way: the cautious
  map only adds obstacles.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy import ndimage

from occnav.robot import AIRBORNE
from occnav.trial.sensing import EPS_S
from occnav.trial.stall import StallWatch, recovery_costs
from planners import (OCCUPIED, InflatedGrid, PlanRequest, PlanResult, blocked_mask, drive_risk_field, fence,
                      first_invalid_segment, path_is_valid, plan, remaining_energy, remaining_path, remaining_risk)
from planners.grid import SNAP_M, reach_disk

MAP_KINDS = ("completed", "observed", "cautious")


class _PlannerMap:
    """One inflated planner map, rebuilt when its obstacles change: "completed" (observed +
    fused predictions), "observed" (no predictions) or "cautious" (completed + the likely obstacles a
    drive plan runs past, `Replanner._cautious_alternative`)."""

    def __init__(self, kind: str):
        assert kind in MAP_KINDS, kind
        self.kind = kind
        self.inflated: InflatedGrid | None = None
        self.blocked = None

    def refresh(self, request: PlanRequest, unknown_policy: str) -> bool:
        """Rebuild from `request.grid` if its blocked voxels changed; True if rebuilt."""
        blocked = blocked_mask(request.grid, unknown_policy)
        if self.inflated is not None and np.array_equal(blocked, self.blocked):
            return False
        self.inflated, self.blocked = InflatedGrid.from_request(request), blocked
        return True


class Replanner:
    def __init__(self, cfg, robot_cfg, vmap, goal, seed: int, log=None, gated: bool = False):
        self.cfg, self.robot_cfg, self.map, self.log = cfg, robot_cfg, vmap, log
        # for a module with a confidence gate only: the oracle's far voxels do not move
        self.horizon_s = cfg.prediction_invalidate_within_s if gated else None
        self.goal = tuple(float(v) for v in goal)
        self.seed = int(seed)
        self.base_costs, self.limits = robot_cfg.planner_costs(), robot_cfg.planner_limits()
        self.costs = self.base_costs    # what plans optimise: the base costs, or a recovery's
        self.stall = StallWatch(goal, cfg.stall_recovery_s, cfg.stall_progress_m, cfg.stall_recovery_until)
        self.completed, self.observed, self.cautious = (_PlannerMap(k) for k in MAP_KINDS)
        self.risk_j_per_m = cfg.prediction_risk_j_per_m if cfg.prediction_risk_min_confidence is not None else 0.0
        self.risk_field = None          # float [X, Y] J/m, or None while nothing is likely
        self.cautious_plans = 0         # adopted plans that came from the cautious map
        self.cautious_block = None      # bool [X, Y, Z]: the likely voxels the cautious map blocks
        self.path: PlanResult | None = None   # the path the robot tracks (its clock: the controller's)
        self.on_fallback = False        # the path was planned on the observed map
        self.map_dirty = True
        self.next_plan_s = 0.0
        self.next_completed_try_s = 0.0
        self.pending = None             # latency mode: (apply_at_s, PlanResult)
        self.failures = 0               # consecutive
        self.replans = self.plan_failures = self.fallback_plans = self.deadline_hits = 0
        self.latencies_s: list[float] = []
        self.inflate_wall_s = 0.0        # planner-map rebuilds (profiles only)

    # ---- the planner's view -----------------------------------------------------------
    def request(self, position, mode: str, kind: str = "completed") -> PlanRequest:
        with_predictions = kind != "observed"
        grid, origin, voxel = self.map.planner_grid("keep", with_predictions=with_predictions)
        if kind == "cautious":
            grid[self.cautious_block] = OCCUPIED
        if self.cfg.fence_world_bounds:
            fence(grid)
        c, r = self.cfg, self.robot_cfg
        # the landing guard grows from what the scans hit, not from a network's predictions
        seeds = self.map.occupied.copy() if c.landing_guard_m is not None and with_predictions else None
        # a network's confident free space counts as seen for a landing's descent (off: None)
        vouch = c.observed_landings and with_predictions and (mode == "fly" or c.landing_clear_from == "anywhere")
        clear = self.map.clear_unknown() if vouch and self.map.clear.any() else None
        return PlanRequest(grid=grid, origin=origin, voxel_m=voxel, start=tuple(float(v) for v in position),
                           goal=self.goal, costs=self.costs, limits=self.limits,
                           robot_radius_m=r.radius_m + c.planning_margin_m, robot_height_m=r.height_m,
                           start_mode=mode, time_budget_s=c.planner_time_budget_s, unknown_policy=c.unknown_policy,
                           planner=c.planner, seed=self.seed * 1000 + self.replans + self.plan_failures,
                           ceiling_m=c.flight_ceiling_m, goal_tolerance_m=c.goal_tolerance_m,
                           max_iterations=c.planner_iterations, landing_guard_m=c.landing_guard_m,
                           landing_seeds=seeds, landing_observed=c.observed_landings, landing_clear=clear)

    def _refresh(self, pm: _PlannerMap, position, mode: str) -> bool:
        return pm.refresh(self.request(position, mode, pm.kind), self.cfg.unknown_policy)

    def _update_risk(self) -> None:
        """The price field of the likely layer as the map holds it now (None: nothing likely)."""
        if not self.risk_j_per_m:
            return
        p = self.map.likely_obstacles()
        if not p.any():
            self.risk_field = None
            return
        g = self.map.grid
        self.risk_field = drive_risk_field(p, float(g.origin[2]), g.voxel_m, self._reach_m(), self.robot_cfg.height_m,
                                           self.risk_j_per_m)

    def _reach_m(self) -> float:
        """The inflation's reach (`planners.grid`): body radius + planning margin + one voxel."""
        return self.robot_cfg.radius_m + self.cfg.planning_margin_m + self.map.grid.voxel_m

    def _cautious_alternative(self, drive: PlanResult, s, mode: str) -> PlanResult | None:
        """A plan on the completed map with the likely obstacles `drive` runs past blocked, each
        whole (the 26-connected likely voxels that reach its route; None: it runs past none). Only
        those: likely voxels elsewhere, behind the wall a hop would cross above all, stay free for
        its landing (blocking them all made every hop fly on over them)."""
        likely = self.map.likely_obstacles() > 0
        near = self._route_columns(drive.waypoints)
        labels, _ = ndimage.label(likely, structure=np.ones((3, 3, 3), bool))
        hit = np.unique(labels[likely & near[:, :, None]])
        hit = hit[hit > 0]
        if not len(hit):
            return None
        block = np.isin(labels, hit)
        self.cautious_block = block
        self._refresh(self.cautious, s.position, mode)
        return self._plan_on(self.cautious, s, mode)

    def _hops_ahead(self, path: PlanResult, position) -> bool:
        """Does `path` leave the ground no farther from the goal (in the plane) than `position`,
        give or take the inflation's reach (a hop from where the robot stands, which may first
        back off the wall it climbs, counts)?"""
        w = np.asarray(path.waypoints, dtype=np.float64)
        up = np.flatnonzero(w[:, 2] > SNAP_M)
        goal = np.asarray(self.goal[:2], dtype=np.float64)
        # the take-off is the last ground waypoint before the first airborne one
        lift = w[max(int(up[0]) - 1, 0), :2] if len(up) else w[-1, :2]
        here = np.hypot(*(np.asarray(position[:2], dtype=np.float64) - goal))
        return bool(np.hypot(*(lift - goal)) <= here + self._reach_m())

    def _route_columns(self, waypoints) -> np.ndarray:
        """bool [X, Y]: the map columns within the inflation's reach of the driven parts of a path."""
        g = self.map.grid
        X, Y, _ = self.map.dims
        w = np.asarray(waypoints, dtype=np.float64)
        on = w[:, 2] <= SNAP_M
        marks = np.zeros((X, Y), dtype=bool)
        for a, b in zip(w[:-1][on[:-1] & on[1:]], w[1:][on[:-1] & on[1:]]):
            n = max(int(np.ceil(np.hypot(*(b[:2] - a[:2])) / (0.5 * g.voxel_m))), 1)
            xy = a[:2] + (np.arange(n + 1) / n)[:, None] * (b[:2] - a[:2])
            idx = np.floor((xy - g.origin[:2]) / g.voxel_m).astype(np.int64)
            marks[np.clip(idx[:, 0], 0, X - 1), np.clip(idx[:, 1], 0, Y - 1)] = True
        return ndimage.binary_dilation(marks, structure=reach_disk(g.voxel_m, self._reach_m()))

    def _risk_of(self, path: PlanResult, along: float = 0.0) -> float:
        """The price of `path` after `along` s on today's likely layer."""
        g = self.map.grid
        return remaining_risk(path, along, self.risk_field, g.origin, g.voxel_m)

    def _basis(self) -> _PlannerMap:
        return self.observed if self.on_fallback else self.completed

    # ---- one control step -------------------------------------------------------------
    def tick(self, t: float, robot) -> str | None:
        """Replan if due; returns the failure message when the trial must end, else None."""
        if self.pending is not None and t >= self.pending[0] - EPS_S:
            self._adopt(robot, self.pending[1], t, self.pending[2])
            self.pending = None
        s = robot.state
        mode = "fly" if s.mode in AIRBORNE else "drive"
        change = self.stall.update(t, s.position, mode == "drive")
        if change is not None:
            self.costs = recovery_costs(self.base_costs) if change else self.base_costs
            if change:
                self.next_plan_s = t     # plan at once at the recovery's prices
            if self.log is not None:
                self.log(f"t={t:.2f} stall recovery {'starts' if change else 'ends'} at "
                         f"pos={np.round(s.position, 2).tolist()}")
        fresh = False
        if self.map_dirty:
            t0 = time.perf_counter()
            self._update_risk()
            fresh = self._refresh(self.completed, s.position, mode)
            if self.on_fallback:
                fresh = self._refresh(self.observed, s.position, mode)
            elif self.horizon_s is not None:
                fresh = self._refresh(self.observed, s.position, mode) or fresh
            self.map_dirty = False
            self.inflate_wall_s += time.perf_counter() - t0
        periodic = t >= self.next_plan_s - EPS_S
        need = periodic or (self.path is not None and robot.controller.path_done)
        invalid = False
        # with a horizon, a block the robot has come near on an unchanged map counts at the periodic plan
        check = fresh or (periodic and self.horizon_s is not None)
        if self.path is not None and check and self.pending is None and not robot.controller.path_done:
            invalid = not self._still_valid(robot.controller.path_elapsed_s)
            need = need or invalid
            if self.log is not None and (invalid or self.horizon_s is not None):
                self._log_invalid(t, robot.controller.path_elapsed_s, kept=not invalid)
        if not need or self.pending is not None:
            return None
        return self._replan(t, robot, s, mode, periodic, invalid)

    def _replan(self, t, robot, s, mode, periodic, invalid) -> str | None:
        try_completed = not self.on_fallback or t >= self.next_completed_try_s - EPS_S
        res, on_fallback = None, self.on_fallback
        from_cautious = False
        if try_completed:
            res, on_fallback = self._plan_on(self.completed, s, mode), False
            if res.success and self.risk_field is not None and not _flies(res.waypoints):
                alt = self._cautious_alternative(res, s, mode)
                if alt is not None and alt.success and _flies(alt.waypoints) \
                        and alt.energy_j < res.energy_j + self._risk_of(res) \
                        and (not self.cfg.prediction_risk_hop_ahead or self._hops_ahead(alt, s.position)):
                    res, from_cautious = alt, True
        if (res is None or not res.success) and self.cfg.fallback_to_observed and self._predictions_block():
            self._refresh(self.observed, s.position, mode)
            fb = self._plan_on(self.observed, s, mode)
            if fb.success or res is None:
                res, on_fallback = fb, True
            if fb.success:
                self.fallback_plans += 1
                self.next_completed_try_s = t + self.cfg.fallback_retry_s
        if res is None:   # on a fallback path whose predictions have gone: back to the completed map
            res, on_fallback = self._plan_on(self.completed, s, mode), False
        if self.log is not None:
            self._log_plan(t, s, periodic, invalid, res, on_fallback, robot.controller.path_elapsed_s, from_cautious)
        if res.success and self._keep_current(t, robot, res, invalid, on_fallback):
            self.next_plan_s, self.failures = t + self.cfg.replan_period_s, 0
            return None
        if res.success:
            self.replans += 1
            self.cautious_plans += int(from_cautious)
            self.failures = 0
            self.next_plan_s = t + self.cfg.replan_period_s
            if self.cfg.latency_mode:
                self.pending = (t + res.planning_time_s, res, on_fallback)
            else:
                self._adopt(robot, res, t, on_fallback)
            return None
        self.plan_failures += 1
        self.failures += 1
        self.next_plan_s = t + self.cfg.retry_s
        if self.path is None or not self._still_valid(robot.controller.path_elapsed_s):
            self.path = None
            self._hold(robot)
        if self.failures >= self.cfg.max_planning_failures:
            return res.message
        return None

    def _still_valid(self, along: float) -> bool:
        """Is the tracked path, after `along` s, still clear of what invalidates it: its map's
        obstacles, or with a horizon the observed ones anywhere and the predicted ones near."""
        if self.on_fallback or self.horizon_s is None:
            return path_is_valid(self.path, self._basis().inflated, along)
        return (path_is_valid(self.path, self.completed.inflated, along, along + self.horizon_s)
                and path_is_valid(self.path, self.observed.inflated, along))

    def _plan_on(self, pm: _PlannerMap, s, mode: str) -> PlanResult:
        res = _plan_with_escape(lambda pos, m: self.request(pos, m, pm.kind), pm.inflated,
                                s.position, mode, self.cfg.escape_radius_m, self.robot_cfg.drive_speed_mps)
        if res.success and self.path is not None and self.cfg.brake_turn_deg < 180:
            res = _brake_first(res, lambda pos, m: self.request(pos, m, pm.kind), pm.inflated, s,
                               mode, self.robot_cfg, self.cfg.brake_turn_deg)
        self.latencies_s.append(res.planning_time_s)
        self.deadline_hits += int(res.deadline_hit)
        return res

    def _predictions_block(self) -> bool:
        """Do the fused predictions add any obstacle to the planner's map?"""
        return bool(self.map.predicted_obstacles().any())

    def _keep_current(self, t, robot, res, invalid, on_fallback) -> bool:
        """The keep-or-replace rule: keep a still-valid path unless `res` saves enough energy.
        A completed-map plan always replaces a fallback path the completed map rules out."""
        if self.path is None or invalid or robot.controller.path_done:
            return False
        along = robot.controller.path_elapsed_s
        if self.on_fallback and not on_fallback:
            if not path_is_valid(self.path, self.completed.inflated, along):
                return False
        old, new = remaining_energy(self.path, along, self.costs), res.energy_j
        if self.risk_field is not None and not on_fallback:   # drive against flight: the drive pays its price
            old_flies, new_flies = _flies(remaining_path(self.path, along)), _flies(res.waypoints)
            if new_flies and not old_flies:
                old += self._risk_of(self.path, along)
            elif old_flies and not new_flies:
                new += self._risk_of(res)
        return new >= (1.0 - self.cfg.replan_improvement) * old

    def _adopt(self, robot, res: PlanResult, t: float, on_fallback: bool) -> None:
        self.path, self.on_fallback = res, on_fallback
        robot.set_path(res)

    def _hold(self, robot) -> None:
        pos = robot.state.position.copy()
        robot.set_path(PlanResult(success=True, waypoints=pos[None, :], times_s=np.zeros(1), modes=[]))

    # ---- logging (debugging only) -----------------------------------------------------
    def _log_invalid(self, t: float, along: float, kept: bool = False) -> None:
        """What blocks the tracked path; `kept`: a path the horizon keeps, blocked (if at all)
        only by predictions beyond it."""
        inflated, until = self._basis().inflated, None
        if not kept and not self.on_fallback and self.horizon_s is not None:
            until = along + self.horizon_s
            if path_is_valid(self.path, inflated, along, until):   # blocked beyond: by observed voxels
                inflated, until = self.observed.inflated, None
        bad = first_invalid_segment(self.path, inflated, along, until)
        if bad is not None:
            k, a, b = bad
            pts = inflated.segment_points(a, b)
            q = pts[np.argmax(~inflated.is_valid(pts))]
            # what InflatedGrid tests there: blocked voxel centres within the inflation's reach
            # (body + margin + a voxel) of q's cell centre, over the body's layers (on the ground
            # [ground, ground + height); in the air q's layer and the ceil(height / voxel) above)
            v, o = inflated.voxel_m, inflated.origin
            c = o + (np.floor((q - o) / v) + 0.5) * v
            reach = self.robot_cfg.radius_m + self.cfg.planning_margin_m + v
            if inflated.on_ground(q[2]):
                z, h = inflated.ground_z, self.robot_cfg.height_m
            else:
                z, h = c[2] - 0.5 * v, (math.ceil(self.robot_cfg.height_m / v - 1e-9) + 1) * v
            n_obs, n_pred = self.map.obstacles_near((c[0], c[1], z), reach, h)
            if inflated is self.observed.inflated:   # the observed-only map has no predictions
                n_pred = 0
            what = f"{n_obs} observed, {n_pred} predicted voxels" if n_obs + n_pred else "the map's fenced edge"
            self.log(f"  {'kept (beyond the horizon)' if kept else 'invalid'} at t={t:.2f}: segment {k}: {np.round(a, 2).tolist()} -> {np.round(b, 2).tolist()} "
                     f"first blocked at {np.round(q, 2).tolist()} by {what}")

    def _log_plan(self, t, s, periodic, invalid, res, on_fallback, along, from_cautious=False) -> None:
        wp = np.round(np.asarray(res.waypoints)[:4], 2).tolist() if res.success else []
        old = remaining_energy(self.path, along, self.costs) if self.path is not None else None
        if old is not None:
            old = round(old)
        risk = (f" risk_new={self._risk_of(res):.0f} risk_old={self._risk_of(self.path, along):.0f} "
                f"cautious={from_cautious}" if self.risk_field is not None and self.path is not None else "")
        self.log(f"t={t:.2f} pos={np.round(s.position, 2).tolist()} yaw={s.yaw:.2f} mode={s.mode} "
                 f"E={s.total_energy_j:.0f} periodic={periodic} invalid={invalid} ok={res.success} "
                 f"fallback={on_fallback} E_new={res.energy_j:.0f} E_old={old}{risk} wp={wp} "
                 f"modes={list(res.modes)[:4]} msg={res.message}")


def _flies(waypoints) -> bool:
    """Does a path (its [N, 3] waypoints, bottom of the body) leave the ground anywhere?"""
    w = np.asarray(waypoints, dtype=np.float64)
    return bool(len(w) and (w[:, 2] > SNAP_M).any())


def _plan_with_escape(request, inflated, position, mode, escape_radius_m, speed_mps):
    """Plan from `position`; if it lies in the inflated map (the robot drifted into the safety
    margin, or a new obstacle appeared next to it), plan from the nearest valid point within
    `escape_radius_m` (rings at half-voxel steps, 16 bearings) and prepend the short move
    there: the real body still has clearance, only the margin is violated."""
    res = plan(request(position, mode), grid=inflated)
    if res.success or not res.message.startswith("start invalid") or escape_radius_m <= 0:
        return res
    v = inflated.voxel_m
    radii = np.arange(v / 2, escape_radius_m + 1e-9, v / 2)
    ang = np.arange(16) * (2 * np.pi / 16)
    cand = np.repeat(np.asarray(position, dtype=np.float64)[None, :], len(radii) * len(ang), axis=0)
    cand[:, 0] += np.repeat(radii, len(ang)) * np.tile(np.cos(ang), len(radii))
    cand[:, 1] += np.repeat(radii, len(ang)) * np.tile(np.sin(ang), len(radii))
    ok = np.flatnonzero(inflated.is_valid(cand))
    if len(ok) == 0:
        return res
    esc = cand[ok[0]]
    res2 = plan(request(esc, mode), grid=inflated)
    res2.planning_time_s += res.planning_time_s
    res2.deadline_hit |= res.deadline_hit
    if not res2.success:
        return res2
    dt = float(np.linalg.norm(esc - position)) / (0.5 * speed_mps)
    res2.waypoints = np.vstack([np.asarray(position, dtype=np.float64)[None, :], res2.waypoints])
    res2.times_s = np.concatenate([[0.0], np.asarray(res2.times_s) + dt])
    res2.modes = [mode] + list(res2.modes)
    return res2


def _brake_first(res, request, inflated, state, mode, robot_cfg, turn_deg: float):
    """`res`, or a plan from the robot's braking point with the stop prepended when `res`
    turns away from the current velocity by more than `turn_deg` (or changes height first)."""
    v = np.asarray(state.velocity, dtype=np.float64).copy()
    if mode == "drive":
        v[2] = 0.0
    speed = float(np.linalg.norm(v))
    if speed < 0.2:
        return res
    pos = np.asarray(state.position, dtype=np.float64)
    w = np.asarray(res.waypoints, dtype=np.float64)
    far = np.flatnonzero(np.linalg.norm(w - pos, axis=1) >= 0.3)
    if len(far):
        d = (w[far[0]] - pos) / np.linalg.norm(w[far[0]] - pos)
        if float(d @ v) / speed >= math.cos(math.radians(turn_deg)):
            return res
    accel = robot_cfg.drive_accel_mps2 if mode == "drive" else robot_cfg.fly_accel_mps2
    stop_m = speed * speed / (2.0 * accel)
    stop = pos + v / speed * stop_m
    stop[2] = max(stop[2], 0.0)
    if not inflated.is_valid(stop[None])[0] or not inflated.segment_valid(pos, stop):
        return res
    res2 = plan(request(stop, mode), grid=inflated)
    res2.planning_time_s += res.planning_time_s
    res2.deadline_hit |= res.deadline_hit
    if not res2.success:
        return res
    res2.waypoints = np.vstack([pos[None, :], res2.waypoints])
    res2.times_s = np.concatenate([[0.0], np.asarray(res2.times_s) + 2.0 * stop_m / speed])
    res2.modes = [mode] + list(res2.modes)
    return res2
