"""One navigation trial: sense -> map -> perceive -> plan -> track, in sim time, with its metrics.

Loop (fixed control steps of `control_dt_s`, sim time):
    - every 1 / lidar_rate_hz: a LiDAR scan from the robot's sensor pose, inserted in the map;
    - every perception_period_s: the perception module completes the local grid of the latest
      scan; its prediction replaces the map's predicted layer (`occnav.mapping`); predicted
      voxels within `prediction_clear_radius_m` of the robot and of the goal are dropped
      (AGRNav only marks predictions outside the robot radius; the goal is free ground by the
      task's definition), so a hallucination never swallows the start or the goal;
    - replan every replan_period_s, when the map changed and the rest of the current path is
      no longer valid on it, or when the path ended short of the goal; on a planning failure
      the robot keeps a still-valid path or holds, and retries after `retry_s`;
      `max_planning_failures` consecutive failures end the trial;
    - the robot's kinematic controller (`occnav.robot`) tracks the path and books energy and
      time per mode; pybullet contact checks flag collisions.
Ends on success (within goal_tolerance_m of the goal), a collision, the sim-time limit, or
repeated planning failure. Movement time is sim time, so a trial is deterministic in
(world, perception, seed, config); wall-clock latencies are measured and reported but only
act on the robot in `latency_mode`, where a perception or planning output takes effect
`measured run time` of sim time after its input.

Minimum clearance: from the world's ground-truth grid (`world_grid`, obstacles = non-ground
voxels above layer 0), a Euclidean distance transform finds, per control step, the obstacle
voxel nearest to the body's centre; the clearance is the gap between the body's cylinder
(radius, height) and that voxel's cube, horizontal and vertical parts combined; 0 means
touching at voxel resolution. It is voxel-accurate (+-0.1 m at 0.2 m voxels), never negative.
"""
from __future__ import annotations

import math
import numbers
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from occnav.errors import ConfigError
from occnav.mapping import GROUND_CLASSES, MapConfig, VoxelMap

TRAJ_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "mode")
MODE_CODE = {"drive": 0, "takeoff": 1, "fly": 2, "land": 3}


@dataclass(frozen=True)
class TrialConfig:
    lidar: str = "VLP16"                 # preset in occnav.lidar
    lidar_h_res: int | None = None       # override the preset's azimuth steps (coarser = faster)
    lidar_range_m: float | None = None   # override the preset's max range
    lidar_noise_std_m: float = 0.0
    lidar_threads: int = 1               # pybullet rayTestBatch threads (1 inside a pool)
    lidar_rate_hz: float = 10.0
    # Perception input: a scan at the preset's full azimuth resolution over the half revolution
    # facing the grid (what `occnav dataset` trains on), cast at each perception tick for
    # modules that read their input; True: the regular mapping scan instead.
    perception_uses_map_scan: bool = False
    perception_period_s: float = 0.5
    replan_period_s: float = 1.0
    control_dt_s: float = 0.05
    goal_tolerance_m: float = 0.5
    time_limit_s: float = 120.0          # sim s; `none` may explore along a 20 m wall first
    max_planning_failures: int = 5
    retry_s: float = 0.2
    planner: str | None = None           # None: the planners package's measured default
    planner_time_budget_s: float = 1.0
    planner_iterations: int | None = None
    unknown_policy: str = "optimistic"
    flight_ceiling_m: float = 2.6        # highest bottom-of-body height the planner may use
    planning_margin_m: float = 0.1       # added to the robot radius for planning (tracking error)
    # a periodic replan replaces a still-valid path only if it saves this fraction of the
    # remaining path's energy: sampling planners return a different route each call, and
    # switching every second makes the robot dither between them
    replan_improvement: float = 0.05
    # the world ends at its bounds: the planner map's outer ring of voxels is an obstacle, so
    # that no optimistic (unknown = free) route squeezes past a wall's end along the map edge
    fence_world_bounds: bool = True
    # a new path that leaves the robot's current direction of motion by more than this angle
    # starts from the robot's braking point instead (the straight stop along its velocity is
    # prepended): a moving robot cannot follow a path from rest at its current position, and
    # its overshoot would cross space the planner never checked
    brake_turn_deg: float = 30.0
    escape_radius_m: float = 1.0         # start inside the inflated map: plan from the nearest valid point
    # >= robot radius + planning margin + one voxel (the inflation reach) + half a voxel diagonal:
    # a cleared disc smaller than that still lets an inflated prediction cover the goal cell
    prediction_clear_radius_m: float = 0.8
    latency_mode: bool = False
    robot: str | None = None             # robot YAML; None: occnav/configs/robot.yaml
    map: MapConfig = field(default_factory=MapConfig)
    trajectory_dt_s: float = 0.5         # decimation of the trajectory kept in the row

    def __post_init__(self):
        self._check_types()
        positive = ("lidar_rate_hz", "perception_period_s", "replan_period_s", "control_dt_s", "goal_tolerance_m",
                    "time_limit_s", "planner_time_budget_s", "retry_s", "trajectory_dt_s", "flight_ceiling_m")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(None, f"trial.{name}", f"must be > 0, got {getattr(self, name)!r}")
        if self.max_planning_failures < 1:
            raise ConfigError(None, "trial.max_planning_failures", "must be >= 1")
        if self.unknown_policy not in ("optimistic", "pessimistic"):
            raise ConfigError(None, "trial.unknown_policy", "must be optimistic or pessimistic")
        if self.planner is not None:
            from planners.search import PLANNERS  # lazy: only a named planner needs OMPL loaded

            if self.planner not in PLANNERS:
                raise ConfigError(None, "trial.planner",
                                  f"unknown planner {self.planner!r} (one of: {', '.join(PLANNERS)})")

    def _check_types(self) -> None:
        """Wrong YAML types fail here, naming the field, not later inside a trial."""
        def is_real(v):
            return isinstance(v, numbers.Real) and not isinstance(v, bool)

        def is_int(v):
            return isinstance(v, numbers.Integral) and not isinstance(v, bool)

        for f in fields(self):
            v = getattr(self, f.name)
            default = f.default
            if f.name == "map":
                ok, want = isinstance(v, MapConfig), "a mapping of map fields"
            elif f.name in ("lidar_h_res", "planner_iterations"):
                ok, want = v is None or is_int(v), "an integer or null"
            elif f.name in ("lidar_range_m",):
                ok, want = v is None or is_real(v), "a number or null"
            elif f.name in ("planner", "robot"):
                ok, want = v is None or isinstance(v, str), "a string or null"
            elif isinstance(default, bool):
                ok, want = isinstance(v, bool), "true or false"
            elif isinstance(default, int):
                ok, want = is_int(v), "an integer"
            elif isinstance(default, float):
                ok, want = is_real(v), "a number"
            elif isinstance(default, str):
                ok, want = isinstance(v, str), "a string"
            else:
                continue
            if not ok:
                raise ConfigError(None, f"trial.{f.name}", f"expected {want}, got {v!r}")

    @classmethod
    def from_dict(cls, data: dict | None, file: str | None = None) -> "TrialConfig":
        data = dict(data or {})
        known = {f.name: f for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ConfigError(file, f"trial.{key}", "unknown field")
        if isinstance(data.get("map"), dict) or data.get("map") is None:
            data["map"] = MapConfig.from_dict(data.get("map"), file)
        try:
            return cls(**data)
        except ConfigError as err:
            raise ConfigError(file, err.field, err.message) from None
        except TypeError as err:
            raise ConfigError(file, "trial", str(err)) from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> "TrialConfig":
        import yaml

        try:
            data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
        except OSError as err:
            raise ConfigError(str(path), None, f"cannot read: {err.strerror}") from None
        except yaml.YAMLError as err:
            raise ConfigError(str(path), None, f"malformed YAML: {str(err).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ConfigError(str(path), None, "must be a mapping")
        return cls.from_dict(data.get("trial", data), str(path))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["map"]["predicted_exclude_classes"] = list(d["map"]["predicted_exclude_classes"])
        return d

    def lidar_config(self, full_resolution: bool = False):
        """The mapping LiDAR; `full_resolution`: the preset's own azimuth steps (perception)."""
        import occnav.lidar as lidar

        base = getattr(lidar, self.lidar.upper(), None)
        if not isinstance(base, lidar.LidarConfig):
            raise ConfigError(None, "trial.lidar", f"unknown LiDAR preset {self.lidar!r} (VLP16, HDL64)")
        changes = {"num_threads": self.lidar_threads, "range_noise_std_m": self.lidar_noise_std_m}
        if self.lidar_h_res and not full_resolution:
            changes["h_res"] = int(self.lidar_h_res)
        if self.lidar_range_m:
            changes["range_m"] = (base.range_m[0], float(self.lidar_range_m))
        return replace(base, **changes)


def resolve_world(world):
    """A WorldSpec from a spec, a world file path, or "family:seed" (generated)."""
    from occnav.world.spec import WorldSpec, load_world

    if isinstance(world, WorldSpec):
        return world
    s = str(world)
    if ":" in s and not Path(s).exists():
        from occnav.world.generate import FAMILIES, generate

        fam, _, seed = s.rpartition(":")
        if fam not in FAMILIES or not seed.lstrip("-").isdigit():
            raise ConfigError(s, "world", f"not a world file or 'family:seed' (families: {', '.join(FAMILIES)})")
        return generate(fam, int(seed))
    return load_world(s)


@dataclass
class TrialResult:
    row: dict                     # flat, JSON-able metrics (+ a decimated trajectory)
    trajectory: np.ndarray        # [T, 6] TRAJ_COLUMNS, every control step
    voxel_map: VoxelMap           # the final map (observed + last prediction)
    spec: object                  # the WorldSpec


class _Clearance:
    """Distance from the robot's body (an upright cylinder) to the nearest ground-truth obstacle."""

    def __init__(self, spec, voxel_m: float, radius_m: float, height_m: float):
        from scipy import ndimage

        from occnav.world.voxelize import world_grid

        labels, self.grid = world_grid(spec, voxel_m)
        obst = (labels > 0) & ~np.isin(labels, GROUND_CLASSES)
        obst[:, :, 0] = False
        self.any = bool(obst.any())
        if self.any:
            # index of the nearest obstacle voxel of every voxel (from the voxel centres)
            self.nearest = ndimage.distance_transform_edt(~obst, return_distances=False, return_indices=True)
        self.voxel_m, self.r, self.half_h = voxel_m, radius_m, height_m / 2

    def min_clearance(self, xyz: np.ndarray) -> float:
        if not self.any or len(xyz) == 0:
            return math.inf if len(xyz) else math.nan
        c = np.asarray(xyz, dtype=np.float64).copy()
        c[:, 2] += self.half_h                       # the body's centre
        idx, _ = self.grid.index(c)
        idx = np.clip(idx, 0, np.array(self.grid.dims) - 1)
        near = self.nearest[:, idx[:, 0], idx[:, 1], idx[:, 2]].T
        o = self.grid.origin + (near + 0.5) * self.voxel_m
        d = o - c
        # gap between the cylinder and the obstacle voxel (a cube of half-size voxel/2)
        gh = np.maximum(np.hypot(d[:, 0], d[:, 1]) - self.r - self.voxel_m / 2, 0.0)
        gz = np.maximum(np.abs(d[:, 2]) - self.half_h - self.voxel_m / 2, 0.0)
        return float(np.min(np.hypot(gh, gz)))


def simulate(world, perception="none", seed: int = 0, config: TrialConfig = TrialConfig(),
             checkpoint: str | None = None, log=None) -> TrialResult:
    """`log`: optional callable(str) that receives one line per planning decision (debugging)."""
    import pybullet as p

    from occnav.lidar import Lidar
    from occnav.perception import PerceptionModule, get_module
    from occnav.robot import AIRBORNE, Robot, load_robot_config
    from occnav.world.build import build_world
    from planners import PlanRequest, PlanResult
    from planners.core import path_is_valid, plan
    from planners.grid import InflatedGrid

    cfg = config
    spec = resolve_world(world)
    module = perception if isinstance(perception, PerceptionModule) or hasattr(perception, "complete") \
        else get_module(str(perception), checkpoint)
    module_name = getattr(module, "name", str(perception)) if not isinstance(perception, str) else perception
    module.reset(spec)
    rng = np.random.default_rng(seed)
    robot_cfg = load_robot_config(cfg.robot)
    costs, limits = robot_cfg.planner_costs(), robot_cfg.planner_limits()
    lidar = Lidar(cfg.lidar_config())
    perc_lidar = Lidar(cfg.lidar_config(full_resolution=True))
    perc_lidar.directions = perc_lidar.directions[perc_lidar.directions[:, 0] >= -1e-9]
    uses_input = getattr(module, "uses_input", True) and not cfg.perception_uses_map_scan
    vmap = VoxelMap(spec.bounds, cfg.map)
    clearance = _Clearance(spec, cfg.map.voxel_m, robot_cfg.radius_m, robot_cfg.height_m)
    goal = np.array([spec.goal[0], spec.goal[1], 0.0])
    start = np.array([spec.start[0], spec.start[1], 0.0])
    yaw0 = math.atan2(goal[1] - start[1], goal[0] - start[0])

    client = p.connect(p.DIRECT)
    try:
        built = build_world(spec, client)
        ground_ids = {built.ground_id} | {bid for bid, obj in zip(built.object_ids, spec.objects) if obj.ground_like}
        robot = Robot(client, robot_cfg, cfg.control_dt_s, ground_ids=ground_ids, position=start, yaw=yaw0)

        dt = cfg.control_dt_s
        eps = 1e-9
        t = 0.0
        next_scan = next_perc = next_plan = 0.0
        scan = None
        path: PlanResult | None = None
        path_t0 = 0.0
        inflated = None            # InflatedGrid of the current map, rebuilt when it changes
        last_blocked = None
        map_changed = False
        failures = 0
        replans = plan_failures = 0
        plan_lat: list[float] = []
        perc_lat: list[float] = []
        pending_pred = None        # latency mode: (apply_at_s, labels, pose)
        pending_path = None        # latency mode: (apply_at_s, PlanResult)
        status, error = "timeout", None
        traj = []
        n_steps = int(math.ceil(cfg.time_limit_s / dt - 1e-9))

        def request(pos, mode):
            grid, origin, voxel = vmap.planner_grid("keep")
            if cfg.fence_world_bounds:
                _fence(grid)
            return PlanRequest(grid=grid, origin=origin, voxel_m=voxel, start=tuple(float(v) for v in pos),
                               goal=tuple(goal), costs=costs, limits=limits,
                               robot_radius_m=robot_cfg.radius_m + cfg.planning_margin_m,
                               robot_height_m=robot_cfg.height_m, start_mode=mode,
                               time_budget_s=cfg.planner_time_budget_s, unknown_policy=cfg.unknown_policy,
                               planner=cfg.planner, seed=int(seed) * 1000 + replans + plan_failures,
                               ceiling_m=cfg.flight_ceiling_m, goal_tolerance_m=cfg.goal_tolerance_m,
                               max_iterations=cfg.planner_iterations)

        def adopt(new_path):
            nonlocal path, path_t0
            path, path_t0 = new_path, t
            robot.set_path(new_path)

        def hold():
            pos = robot.state.position.copy()
            robot.set_path(PlanResult(success=True, waypoints=pos[None, :], times_s=np.zeros(1), modes=[]))

        for _ in range(n_steps):
            s = robot.state
            # ---- sense and map
            if t >= next_scan - eps:
                scan = lidar.scan(client, robot.sensor_pose(lidar.config), rng, built.body_class,
                                  exclude_ids=(robot.body_id,))
                vmap.update(scan)
                map_changed = True
                next_scan += 1.0 / cfg.lidar_rate_hz
            # ---- perceive
            if scan is not None and t >= next_perc - eps:
                pscan = (perc_lidar.scan(client, robot.sensor_pose(perc_lidar.config), rng, built.body_class,
                                         exclude_ids=(robot.body_id,)) if uses_input else scan)
                pts, occ, gpose = vmap.local_input(pscan, module.grid)
                t0 = time.perf_counter()
                comp = module.complete(pscan, occ, pts, gpose)
                perc_lat.append(time.perf_counter() - t0)
                if cfg.latency_mode:
                    pending_pred = (t + perc_lat[-1], comp.labels, gpose)
                else:
                    vmap.insert_prediction(comp.labels, module.grid, gpose)
                    _clear_near(vmap, s.position, cfg.prediction_clear_radius_m)
                    _clear_near(vmap, goal, cfg.prediction_clear_radius_m)
                    map_changed = True
                next_perc += cfg.perception_period_s
            if pending_pred is not None and t >= pending_pred[0] - eps:
                vmap.insert_prediction(pending_pred[1], module.grid, pending_pred[2])
                _clear_near(vmap, s.position, cfg.prediction_clear_radius_m)
                _clear_near(vmap, goal, cfg.prediction_clear_radius_m)
                pending_pred, map_changed = None, True
            if pending_path is not None and t >= pending_path[0] - eps:
                adopt(pending_path[1])
                pending_path = None
            # ---- replan
            mode = "fly" if s.mode in AIRBORNE else "drive"
            fresh = False
            if map_changed or inflated is None:
                req = request(s.position, mode)
                # only blocked voxels shape the inflated map (unknown ones too when pessimistic):
                # most scans only turn unknown into free, and then the rebuild is skipped
                blocked = _blocked(req.grid, cfg.unknown_policy)
                if inflated is None or not np.array_equal(blocked, last_blocked):
                    inflated = InflatedGrid.from_request(req)
                    last_blocked, fresh = blocked, True
                map_changed = False
            periodic = t >= next_plan - eps
            need = periodic or (path is not None and robot.controller.path_done)
            invalid = False
            if path is not None and fresh and pending_path is None and not robot.controller.path_done:
                invalid = not path_is_valid(path, inflated, t - path_t0)
                need = need or invalid
                if invalid and log is not None:
                    from planners.core import _remaining
                    rem = _remaining(path, t - path_t0)
                    bad = np.flatnonzero(~inflated.path_valid(rem)) if len(rem) > 1 else [0]
                    log(f"  invalid at t={t:.2f}: segment {bad[:3]} of {len(rem) - 1}: "
                        f"{np.round(rem[bad[0]], 2).tolist()} -> {np.round(rem[min(bad[0] + 1, len(rem) - 1)], 2).tolist()}")
            if need and pending_path is None:
                res = _plan_with_escape(plan, request, inflated, s.position, mode, cfg.escape_radius_m,
                                        robot_cfg.drive_speed_mps)
                if res.success and path is not None and cfg.brake_turn_deg < 180:
                    res = _brake_first(res, plan, request, inflated, s, mode, robot_cfg, cfg.brake_turn_deg)
                plan_lat.append(res.planning_time_s)
                if log is not None:
                    wp = np.round(np.asarray(res.waypoints)[:4], 2).tolist() if res.success else []
                    log(f"t={t:.2f} pos={np.round(s.position, 2).tolist()} yaw={s.yaw:.2f} mode={s.mode} "
                        f"E={s.total_energy_j:.0f} periodic={periodic} invalid={invalid} ok={res.success} "
                        f"E_new={res.energy_j:.0f} E_old={_remaining_energy(path, t - path_t0, costs) if path is not None else None} "
                        f"wp={wp} modes={list(res.modes)[:4]} msg={res.message}")
                keep_old = (res.success and path is not None and not invalid and not robot.controller.path_done
                            and res.energy_j >= (1.0 - cfg.replan_improvement)
                            * _remaining_energy(path, t - path_t0, costs))
                if keep_old:
                    next_plan = t + cfg.replan_period_s
                    failures = 0
                elif res.success:
                    replans += 1
                    failures = 0
                    next_plan = t + cfg.replan_period_s
                    if cfg.latency_mode:
                        pending_path = (t + res.planning_time_s, res)
                    else:
                        adopt(res)
                else:
                    plan_failures += 1
                    failures += 1
                    next_plan = t + cfg.retry_s
                    if path is not None and not path_is_valid(path, inflated, t - path_t0):
                        path = None
                        hold()
                    elif path is None:
                        hold()
                    if failures >= cfg.max_planning_failures:
                        status, error = "planning_failure", res.message
                        break
            # ---- act
            s = robot.step()
            t = s.time_s
            traj.append((t, *s.position, s.yaw, MODE_CODE.get(s.mode, 0)))
            if s.collided:
                status = "collision"
                break
            if np.linalg.norm(s.position - goal) <= cfg.goal_tolerance_m and s.mode == "drive":
                status = "success"
                break
    finally:
        p.disconnect(client)

    s = robot.state
    traj_a = np.asarray(traj, dtype=np.float64).reshape(-1, len(TRAJ_COLUMNS))
    flying = np.isin(traj_a[:, 5], [MODE_CODE[m] for m in AIRBORNE])
    takeoffs = int(np.sum(flying[1:] & ~flying[:-1]) + (flying[0] if len(flying) else 0))
    fly_time = float(sum(s.time_by_mode_s[m] for m in AIRBORNE))
    move_t = float(s.time_s)
    keep = _decimate(traj_a[:, 0], cfg.trajectory_dt_s)
    row = {
        "world": str(world) if not hasattr(world, "name") else getattr(world, "name"),
        "world_name": spec.name, "family": getattr(spec, "family", None), "perception": module_name,
        "seed": int(seed), "planner": cfg.planner or "default",
        "success": status == "success", "status": status, "error": error,
        "movement_time_s": move_t, "energy_j": s.total_energy_j,
        **{f"energy_{m}_j": float(v) for m, v in s.energy_j.items()},
        "path_length_m": s.total_distance_m, "fly_time_s": fly_time,
        "fly_fraction": fly_time / move_t if move_t > 0 else 0.0, "takeoffs": takeoffs,
        "replans": replans, "plan_failures": plan_failures,
        "plan_latency_mean_s": float(np.mean(plan_lat)) if plan_lat else None,
        "plan_latency_max_s": float(np.max(plan_lat)) if plan_lat else None,
        "perception_latency_mean_s": float(np.mean(perc_lat)) if perc_lat else None,
        "perception_latency_max_s": float(np.max(perc_lat)) if perc_lat else None,
        "perception_calls": len(perc_lat),
        "collisions": int(len(s.collision_ids)) if s.collided else 0,
        "min_clearance_m": _finite_or_none(clearance.min_clearance(traj_a[:, 1:4])),
        "goal_distance_m": float(np.linalg.norm(s.position - goal)),
        "trajectory": np.round(np.column_stack([traj_a[keep, :4], flying[keep]]), 3).tolist(),
    }
    return TrialResult(row=row, trajectory=traj_a, voxel_map=vmap, spec=spec)


def _remaining_energy(path, elapsed_s: float, costs) -> float:
    """Planner-model energy of the part of `path` after `elapsed_s`."""
    from planners.energy import path_energy
    from planners.grid import SNAP_M

    w, ts = np.asarray(path.waypoints, dtype=np.float64), np.asarray(path.times_s, dtype=np.float64)
    if len(w) < 2 or elapsed_s >= ts[-1]:
        return 0.0
    k = int(np.clip(np.searchsorted(ts, elapsed_s, side="right") - 1, 0, len(ts) - 2))
    f = (elapsed_s - ts[k]) / max(ts[k + 1] - ts[k], 1e-12)
    rest = np.vstack([w[k] + f * (w[k + 1] - w[k]), w[k + 1:]])
    return float(path_energy(rest, costs, 0.0, SNAP_M))


def _plan_with_escape(plan, request, inflated, position, mode, escape_radius_m, speed_mps):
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
    if not res2.success:
        return res2
    dt = float(np.linalg.norm(esc - position)) / (0.5 * speed_mps)
    res2.waypoints = np.vstack([np.asarray(position, dtype=np.float64)[None, :], res2.waypoints])
    res2.times_s = np.concatenate([[0.0], np.asarray(res2.times_s) + dt])
    res2.modes = [mode] + list(res2.modes)
    return res2


def _blocked(grid: np.ndarray, unknown_policy: str) -> np.ndarray:
    from planners.api import OCCUPIED, UNKNOWN

    b = grid == OCCUPIED
    if unknown_policy == "pessimistic":
        b |= grid == UNKNOWN
    return b


def _fence(grid: np.ndarray) -> None:
    """Mark the outermost voxel columns of a planner grid [X, Y, Z] occupied (in place)."""
    from planners.api import OCCUPIED

    grid[[0, -1], :, :] = OCCUPIED
    grid[:, [0, -1], :] = OCCUPIED


def _brake_first(res, plan, request, inflated, state, mode, robot_cfg, turn_deg: float):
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
    if not res2.success:
        return res
    res2.waypoints = np.vstack([pos[None, :], res2.waypoints])
    res2.times_s = np.concatenate([[0.0], np.asarray(res2.times_s) + 2.0 * stop_m / speed])
    res2.modes = [mode] + list(res2.modes)
    return res2


def _finite_or_none(v: float):
    return float(v) if math.isfinite(v) else None   # no obstacle in the world: no clearance


def _decimate(t: np.ndarray, step_s: float) -> np.ndarray:
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    bins = np.floor(t / step_s + 1e-9)
    keep = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    return np.unique(np.r_[keep, len(t) - 1])


def _clear_near(vmap: VoxelMap, position, radius_m: float) -> None:
    """Drop predicted voxels whose horizontal distance to the robot is under radius_m."""
    if radius_m <= 0:
        return
    g = vmap.grid
    lo = np.floor((np.asarray(position[:2]) - radius_m - g.origin[:2]) / g.voxel_m).astype(int)
    hi = np.ceil((np.asarray(position[:2]) + radius_m - g.origin[:2]) / g.voxel_m).astype(int)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, vmap.dims[:2])
    if np.any(hi <= lo):
        return
    xs = g.origin[0] + (np.arange(lo[0], hi[0]) + 0.5) * g.voxel_m
    ys = g.origin[1] + (np.arange(lo[1], hi[1]) + 0.5) * g.voxel_m
    near = (xs[:, None] - position[0]) ** 2 + (ys[None, :] - position[1]) ** 2 < radius_m ** 2
    vmap.predicted[lo[0]:hi[0], lo[1]:hi[1], :] &= ~near[:, :, None]


def run_trial(world, perception="none", seed: int = 0, config: TrialConfig = TrialConfig(),
              checkpoint: str | None = None) -> dict:
    """The flat JSON-able row of one trial (see `simulate` for the trajectory and map)."""
    return simulate(world, perception, seed, config, checkpoint).row


# ---- outputs of `occnav trial` -----------------------------------------------------------
def write_trial_outputs(result: TrialResult, out: str | Path) -> None:
    import json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    row = {k: v for k, v in result.row.items() if k != "trajectory"}
    (out / "metrics.json").write_text(json.dumps(row, indent=2) + "\n", encoding="utf-8")
    inv = {v: k for k, v in MODE_CODE.items()}
    with open(out / "trajectory.csv", "w", encoding="utf-8") as fh:
        fh.write(",".join(TRAJ_COLUMNS) + "\n")
        for r in result.trajectory:
            fh.write(f"{r[0]:.3f},{r[1]:.4f},{r[2]:.4f},{r[3]:.4f},{r[4]:.4f},{inv.get(int(r[5]), 'drive')}\n")
    plot_trial(result, out / "trajectory.png")


def plot_trial(result: TrialResult, path: str | Path) -> None:
    """Top view: the world, observed obstacle voxels (grey), the last prediction (orange,
    where not observed), driven (blue) and flown (red, dashed) segments, start and goal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from occnav.report import draw_trajectory
    from occnav.world.render import draw_world

    m = result.voxel_map
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_world(ax, result.spec, legend=False)
    occ = m.occupied.any(axis=2)
    pred = (m.predicted & ~m.observed).any(axis=2) & ~occ
    x0, x1 = m.grid.lims[0]
    y0, y1 = m.grid.lims[1]
    over = np.zeros(occ.shape + (4,))
    over[occ] = (0.2, 0.2, 0.2, 0.55)
    over[pred] = (1.0, 0.55, 0.0, 0.55)
    ax.imshow(np.transpose(over, (1, 0, 2)), origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
    tr = result.trajectory
    flying = np.isin(tr[:, 5], [1, 2, 3]).astype(float)
    draw_trajectory(ax, np.column_stack([tr[:, :4], flying]))
    ax.plot(*result.spec.start, "go", ms=8)
    ax.plot(*result.spec.goal, "r*", ms=12)
    r = result.row
    ax.set_title(f"{r['world_name']} / {r['perception']} / seed {r['seed']}: {r['status']}, "
                 f"{r['movement_time_s']:.1f} s, {r['energy_j']:.0f} J", fontsize=9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
