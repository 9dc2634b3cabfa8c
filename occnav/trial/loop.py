"""One navigation trial: sense -> perceive -> replan -> act, in fixed control steps of sim time.

Per control step (`control_dt_s`): `Sensing` scans when due and updates the map; `Perceiving`
completes the local grid when due and fuses the prediction into the map; `Replanner` replans
when due, invalid or done; the robot's kinematic controller tracks the path and books energy
and time per mode; pybullet contact checks flag collisions. A trial ends on success (within
`goal_tolerance_m` of the goal, on the ground), a collision, the sim-time limit, or
`max_planning_failures` consecutive planning failures. Nothing in the loop reads the clock,
so a trial is the same in (world, perception, seed, config) on any machine; wall-clock
latencies are measured and reported, and act on the robot only in `latency_mode`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from occnav.mapping import VoxelMap
from occnav.trial.config import TrialConfig
from occnav.trial.metrics import MODE_CODE, TRAJ_COLUMNS, Clearance, trial_row
from occnav.trial.perceiving import Perceiving
from occnav.trial.replanning import Replanner
from occnav.trial.sensing import Sensing
from occnav.world.resolve import resolve_world


@dataclass
class TrialResult:
    row: dict                     # flat, JSON-able metrics (+ a decimated trajectory)
    trajectory: np.ndarray        # [T, 6] TRAJ_COLUMNS, every control step
    voxel_map: VoxelMap           # the final map (observed + last prediction)
    spec: object                  # the WorldSpec
    frames: list | None = None    # with `record_s`: top-view snapshots for a replay (report.animate_trial)


def _snapshot(t: float, robot, sensing, replanner) -> dict:
    """What a replay frame shows: observed obstacle and predicted-only columns, the robot, the
    rest of its current path."""
    from planners import remaining_path

    m = sensing.map
    occ = m.occupied.any(axis=2)
    pred = m.predicted_obstacles().any(axis=2) & ~occ
    path = (remaining_path(replanner.path, robot.controller.path_elapsed_s) if replanner.path is not None
            else np.zeros((0, 3)))
    return {"t_s": t, "position": robot.state.position.copy(), "mode": robot.state.mode,
            "occupied": np.packbits(occ), "predicted": np.packbits(pred), "shape": occ.shape,
            "path": np.asarray(path, dtype=np.float32), "fallback": replanner.on_fallback}

def _module(perception, checkpoint, device: str):
    """(module, its name, the device it runs on) for a module name or a module object."""
    from occnav.perception import effective_device, get_module

    if isinstance(perception, str):
        if device != "cpu":
            from occrwkv.device import resolve_device

            device = effective_device(perception, resolve_device(device, field="device"))
        return get_module(perception, checkpoint, device), perception, device
    # an object was built by the caller: only it knows where it runs
    name = getattr(perception, "name", type(perception).__name__)
    return perception, name, str(getattr(perception, "device", "cpu"))


def simulate(world, perception="none", seed: int = 0, config: TrialConfig = TrialConfig(),
             checkpoint: str | None = None, log=None, record_s: float | None = None,
             device: str = "cpu") -> TrialResult:
    """Run one trial. `perception`: a module name (see `occnav.perception`) or an object with
    its protocol; `log`: optional callable(str) receiving one line per planning decision;
    `record_s`: keep a top-view snapshot every that many sim seconds (for a replay); `device`:
    where a network module runs (cpu, cuda[:N], auto), recorded in the row as
    `perception_device` because GPU float results may differ from the CPU's."""
    import pybullet as p

    from occnav.robot import Robot, load_robot_config
    from occnav.world.build import build_world

    cfg, spec = config, resolve_world(world)
    module, module_name, module_device = _module(perception, checkpoint, device)
    module.reset(spec)
    robot_cfg = load_robot_config(cfg.robot)
    goal = np.array([spec.goal[0], spec.goal[1], 0.0])
    start = np.array([spec.start[0], spec.start[1], 0.0])
    clearance = Clearance(spec, cfg.map.voxel_m, robot_cfg.radius_m, robot_cfg.height_m)
    client = p.connect(p.DIRECT)
    try:
        built = build_world(spec, client)
        ground_ids = {built.ground_id} | {b for b, o in zip(built.object_ids, spec.objects) if o.ground_like}
        robot = Robot(client, robot_cfg, cfg.control_dt_s, ground_ids=ground_ids, position=start,
                      yaw=math.atan2(goal[1] - start[1], goal[0] - start[0]), max_lag_m=cfg.track_max_lag_m)
        sensing = Sensing(spec, cfg, np.random.default_rng(seed), client, built.body_class, robot.body_id)
        perceiving = Perceiving(module, cfg, goal)
        replanner = Replanner(cfg, robot_cfg, sensing.map, goal, seed, log, gated=perceiving.threshold > 0)
        status, error, traj, frames, next_frame = "timeout", None, [], [], 0.0
        for _ in range(int(math.ceil(cfg.time_limit_s / cfg.control_dt_s - 1e-9))):
            t = robot.state.time_s
            if sensing.tick(t, robot):
                replanner.map_dirty = True
            if perceiving.tick(t, robot, sensing):
                replanner.map_dirty = True
            failure = replanner.tick(t, robot)
            if record_s and t >= next_frame - 1e-9:
                frames.append(_snapshot(t, robot, sensing, replanner))
                next_frame += record_s
            if failure is not None:
                status, error = "planning_failure", failure
                break
            t0 = time.perf_counter()
            s = robot.step()
            sensing.wall_s["control"] += time.perf_counter() - t0
            traj.append((s.time_s, *s.position, s.yaw, MODE_CODE.get(s.mode, 0)))
            if s.collided:
                status = "collision"
                break
            if np.linalg.norm(s.position - goal) <= cfg.goal_tolerance_m and s.mode == "drive":
                status = "success"
                break
    finally:
        p.disconnect(client)
    replanner.stall.close(robot.state.time_s)
    traj_a = np.asarray(traj, dtype=np.float64).reshape(-1, len(TRAJ_COLUMNS))
    row = trial_row(world=world, spec=spec, module_name=module_name, seed=seed, cfg=cfg, status=status,
                    error=error, state=robot.state, traj=traj_a, goal=goal, replanner=replanner,
                    perceiving=perceiving, clearance=clearance)
    row["perception_device"] = module_device
    # where the wall time went (never read by the loop): experiments/perf/trial_profile.py
    wall = dict(sensing.wall_s)
    wall["map"] = wall.get("map", 0.0) + perceiving.fuse_wall_s
    wall["planning"] = float(sum(replanner.latencies_s)) + replanner.inflate_wall_s
    row.update({f"wall_{k}_s": round(v, 4) for k, v in sorted(wall.items())})
    return TrialResult(row=row, trajectory=traj_a, voxel_map=sensing.map, spec=spec,
                       frames=frames if record_s else None)


def run_trial(world, perception="none", seed: int = 0, config: TrialConfig = TrialConfig(),
              checkpoint: str | None = None, device: str = "cpu") -> dict:
    """The flat JSON-able row of one trial (see `simulate` for the trajectory and map)."""
    return simulate(world, perception, seed, config, checkpoint, device=device).row
