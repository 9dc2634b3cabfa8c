"""Gymnasium environment: drive or fly an aerial-ground robot to a goal in a pybullet world.

    env = gymnasium.make("occnav/AerialGroundNav-v0", world="wall-pillars:3")   # or a path / WorldSpec

World: "FAMILY:SEED" (one generated world, as everywhere in occnav), a world YAML path, or a
`WorldSpec` (`occnav.world.resolve.resolve_world`). A bare family name ("wall-pillars", the
default) generates a new world per episode from the reset seed; passing one explicitly is
deprecated (a DeprecationWarning) but kept. The robot starts at the world's start facing the goal.

Observation (Dict):
- `occupancy` uint8 [32, 32, 8]: the current LiDAR scan (16 beams, 1 deg azimuth) binned into a
  robot-frame grid, 0.4 m voxels, x and y -6.4..6.4 m (x forward, y left), z -0.2..3.0 m above the
  ground below the robot (layer 0 holds the ground). 1 = a return fell in the voxel, 0 = none
  (points only: free and unseen are not told apart; cheap by design).
- `goal` float32 [3]: the goal (on the ground) in the robot frame (x forward, y left, z up), m.
- `state` float32 [5]: robot-frame velocity (forward, left, up; m/s), height of the body's
  bottom above the ground (m), airborne flag (1 while taking off, flying or landing).
Action: Box [-1, 1]^5 float32: forward, left, up velocity (scaled by the current mode's speed
limits: drive speed, fly speed, climb rate), yaw rate (scaled by the yaw-rate limit) and mode:
> 0 asks for flight (a take-off from the ground), <= 0 for the ground (in the air the robot
descends at the climb rate and lands). While driving, left and up are ignored (unicycle).
Out-of-range actions are clipped to [-1, 1]; a NaN or infinite entry is a ValueError (clipping
would keep the NaN and turn the robot's state into NaN until the next reset).
Each step lasts `step_s` (0.1 s) of sim time in controller steps of `dt_s` (0.05 s).
Reward: progress toward the goal (m) - `energy_weight` x energy used in the step (J) -
`collision_penalty` on a collision. Terminated at the goal (within `goal_tolerance_m`,
horizontally, on the ground or in the air) or on a collision; truncated at `max_time_s`.
`info`: time_s, energy_j, energy_by_mode_j, collision, mode, distance_to_goal_m.
All randomness (world generation, LiDAR noise) comes from `self.np_random`.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p
from gymnasium import spaces

from occnav.lidar import VLP16, Lidar, LidarConfig
from occnav.robot import Robot, RobotConfig, load_robot_config
from occnav import ENV_ID  # noqa: F401  (the id, re-exported here)
from occnav.world.build import build_world
from occnav.world.generate import FAMILIES, generate
from occnav.world.resolve import resolve_world
from occnav.world.spec import WorldSpec

DEFAULT_FAMILY = "wall-pillars"
OBS_SHAPE = (32, 32, 8)
OBS_VOXEL_M = 0.4
OBS_ORIGIN = np.array([-6.4, -6.4, -0.2])
STATE_LIMIT = 100.0
GOAL_LIMIT = 1000.0


class AerialGroundNavEnv(gym.Env):
    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self, world: str | Path | WorldSpec | None = None, render_mode: str | None = None,
                 robot_config: RobotConfig | None = None, lidar: LidarConfig | None = None,
                 step_s: float = 0.1, dt_s: float = 0.05, max_time_s: float = 120.0,
                 energy_weight: float = 1e-3, collision_penalty: float = 10.0, goal_tolerance_m: float = 0.5):
        if render_mode is not None:
            raise ValueError("AerialGroundNavEnv renders nothing (headless); use render_mode=None")
        self.render_mode = render_mode
        self._family, self._spec = self._resolve_world(world)
        self.robot_config = robot_config or load_robot_config()
        self.lidar = Lidar(lidar or VLP16.with_(h_res=360, num_threads=1))
        self.step_s, self.dt_s = float(step_s), float(dt_s)
        self._substeps = max(1, int(round(step_s / dt_s)))
        self.max_time_s, self.energy_weight = float(max_time_s), float(energy_weight)
        self.collision_penalty, self.goal_tolerance_m = float(collision_penalty), float(goal_tolerance_m)

        self.observation_space = spaces.Dict({
            "occupancy": spaces.Box(0, 1, shape=OBS_SHAPE, dtype=np.uint8),
            "goal": spaces.Box(-GOAL_LIMIT, GOAL_LIMIT, shape=(3,), dtype=np.float32),
            "state": spaces.Box(-STATE_LIMIT, STATE_LIMIT, shape=(5,), dtype=np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
        self._client = p.connect(p.DIRECT)
        self._built = None
        self._built_spec = None
        self.robot: Robot | None = None

    @staticmethod
    def _resolve_world(world):
        """(family to generate per episode, or None; the fixed spec, or None)."""
        if world is None:  # the default: a new wall-pillars world per episode
            return DEFAULT_FAMILY, None
        if isinstance(world, str) and world in FAMILIES:
            warnings.warn(f"world={world!r} (a bare family, a new world per episode) is deprecated: pass "
                          f"'{world}:SEED' for one world", DeprecationWarning, stacklevel=3)
            return world, None
        return None, resolve_world(world)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        spec = self._spec
        if self._family is not None:
            spec = generate(self._family, int(self.np_random.integers(0, 2**31 - 1)))
        if spec != self._built_spec:
            p.resetSimulation(physicsClientId=self._client)
            self._built = build_world(spec, self._client)
            self.robot = Robot(self._client, self.robot_config, dt_s=self.dt_s, ground_ids=(self._built.ground_id,))
            self._built_spec = spec
        self.spec_world = spec
        (sx, sy), (gx, gy) = spec.start, spec.goal
        self.goal = np.array([gx, gy, 0.0])
        self.robot.reset((sx, sy, 0.0), yaw=math.atan2(gy - sy, gx - sx))
        self._prev_dist = self._goal_distance()
        return self._observe(), self._info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(5)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()} (NaN or inf would corrupt the robot state)")
        a = np.clip(a, -1.0, 1.0)
        cfg, s = self.robot_config, self.robot.state
        fly = bool(a[4] > 0)
        airborne_next = fly or s.airborne
        speed = cfg.fly_speed_mps if airborne_next else cfg.drive_speed_mps
        yaw_rate = cfg.fly_yaw_rate_rps if airborne_next else cfg.drive_yaw_rate_rps
        v_cmd = np.array([a[0] * speed, a[1] * speed, a[2] * cfg.climb_rate_mps])
        energy_before = s.total_energy_j
        for _ in range(self._substeps):
            s = self.robot.step_command(v_cmd, a[3] * yaw_rate, fly)
            if s.collided:
                break
        dist = self._goal_distance()
        reward = (self._prev_dist - dist) - self.energy_weight * (s.total_energy_j - energy_before)
        self._prev_dist = dist
        if s.collided:
            reward -= self.collision_penalty
        terminated = bool(s.collided or dist < self.goal_tolerance_m)
        truncated = bool(not terminated and s.time_s >= self.max_time_s - 1e-9)
        return self._observe(), float(reward), terminated, truncated, self._info()

    def close(self):
        if self._client is not None:
            p.disconnect(self._client)
            self._client = None

    # ------------------------------------------------------------------ internals
    def _goal_distance(self) -> float:
        return float(np.linalg.norm(self.goal[:2] - self.robot.state.position[:2]))

    def _observe(self) -> dict:
        s = self.robot.state
        pose = self.robot.sensor_pose(self.lidar.config)
        scan = self.lidar.scan(self._client, pose, self.np_random, self._built.body_class,
                               exclude_ids=(self.robot.body_id,))
        # sensor frame -> robot footprint frame (same axes): add the mount and the height
        offset = np.asarray(self.lidar.config.mount) + (0.0, 0.0, s.position[2])
        idx = np.floor((scan.points[:, :3] + offset - OBS_ORIGIN) / OBS_VOXEL_M).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < OBS_SHAPE), axis=1)
        occ = np.zeros(OBS_SHAPE, dtype=np.uint8)
        occ[tuple(idx[inside].T)] = 1
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        rot = np.array([[c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]])  # robot <- world
        goal = rot @ (self.goal - s.position)
        vel = rot @ s.velocity
        state = np.array([*vel, s.position[2], 1.0 if s.airborne else 0.0])
        return {"occupancy": occ,
                "goal": np.clip(goal, -GOAL_LIMIT, GOAL_LIMIT).astype(np.float32),
                "state": np.clip(state, -STATE_LIMIT, STATE_LIMIT).astype(np.float32)}

    def _info(self) -> dict:
        s = self.robot.state
        return {"time_s": s.time_s, "energy_j": s.total_energy_j, "energy_by_mode_j": dict(s.energy_j),
                "collision": s.collided, "mode": s.mode, "distance_to_goal_m": self._goal_distance()}
