"""The robot in a pybullet world: the shipped URDF body placed by the kinematic controller,
and contact checks of its collision cylinder against the world's bodies."""
from __future__ import annotations

import contextlib
import os
import sys
from importlib import resources

import numpy as np
import pybullet as p

from occnav.errors import ConfigError
from occnav.robot.config import RobotConfig
from occnav.robot.controller import Controller, RobotState

PENETRATION_TOL_M = 1e-3  # touching within this is not a collision (resting on a surface)


@contextlib.contextmanager
def silence_stdout():
    """Bullet prints warnings (b3Warning ...) to C-level stdout; swallow them around a load."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # captured stdout without a descriptor
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def urdf_path() -> str:
    return str(resources.files("occnav") / "assets" / "robot.urdf")


class Robot:
    """A kinematic aerial-ground robot in `client_id`'s world.

    `ground_ids` are bodies it may touch (the ground plane: driving on it, landing on it);
    contact with any other body is a collision. Positions are the body's bottom centre.
    `max_lag_m`: the controller's path clock waits for a robot that far behind (`Controller`).
    """

    def __init__(self, client_id: int, config: RobotConfig | None = None, dt_s: float = 0.05,
                 ground_ids=(), position=(0.0, 0.0, 0.0), yaw: float = 0.0, max_lag_m: float | None = None):
        self.client_id = client_id
        self.config = config or RobotConfig()
        self.ground_ids = set(int(g) for g in ground_ids)
        with silence_stdout():
            self.body_id = p.loadURDF(urdf_path(), basePosition=list(position), useFixedBase=True,
                                      physicsClientId=client_id)
        self._check_geometry()
        self.controller = Controller(self.config, dt_s, max_lag_m)
        self.reset(position, yaw)

    def _check_geometry(self) -> None:
        lo, hi = (np.array(v) for v in p.getAABB(self.body_id, physicsClientId=self.client_id))
        # Bullet pads AABBs by its collision margin (~0.04 m): compare loosely.
        radius, height = (hi[0] - lo[0]) / 2, hi[2] - lo[2]
        if abs(radius - self.config.radius_m) > 0.06 or abs(height - self.config.height_m) > 0.1:
            raise ConfigError(None, "radius_m", f"robot config ({self.config.radius_m} m x {self.config.height_m} m)"
                              " does not match the URDF collision cylinder (0.3 m x 0.3 m)")

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> RobotState:
        return self.controller.state

    @property
    def dt_s(self) -> float:
        return self.controller.dt_s

    def reset(self, position=(0.0, 0.0, 0.0), yaw: float = 0.0, mode: str | None = None,
              velocity=(0.0, 0.0, 0.0)) -> RobotState:
        self.controller.reset(position, yaw, mode, velocity)
        self._place()
        return self.state

    def sensor_pose(self, lidar_config) -> np.ndarray:
        s = self.state
        return lidar_config.sensor_pose(*s.position, s.yaw)

    # ------------------------------------------------------------------ motion
    def set_path(self, path) -> None:
        self.controller.set_path(path)

    def step(self) -> RobotState:
        self.controller.step()
        return self._after_step()

    def step_command(self, v_robot, yaw_rate_rps: float, fly: bool) -> RobotState:
        self.controller.step_command(v_robot, yaw_rate_rps, fly)
        return self._after_step()

    def follow(self, path, duration_s: float | None = None, stop_on_collision: bool = True) -> RobotState:
        """Track `path` for `duration_s` (default: until its last time stamp)."""
        self.set_path(path)
        if duration_s is None:
            duration_s = float(np.asarray(path.times_s)[-1]) if len(path.times_s) else 0.0
        for _ in range(int(round(duration_s / self.dt_s))):
            self.step()
            if stop_on_collision and self.state.collided:
                break
        return self.state

    # ------------------------------------------------------------------ contacts
    def _place(self) -> None:
        s = self.state
        p.resetBasePositionAndOrientation(self.body_id, s.position.tolist(),
                                          p.getQuaternionFromEuler((0.0, 0.0, s.yaw)),
                                          physicsClientId=self.client_id)

    def _after_step(self) -> RobotState:
        self._place()
        hits = self.contacts()
        if hits:
            self.state.collided = True
            self.state.collision_ids.extend(h for h in hits if h not in self.state.collision_ids)
        return self.state

    def contacts(self) -> list[int]:
        """Ids of non-ground bodies the collision cylinder penetrates now.

        The broad phase is an AABB query around the body (the world is static, so its AABBs
        are current without a simulation step); each candidate gets an exact closest-points test.
        """
        s, r, h = self.state, self.config.radius_m, self.config.height_m
        lo = [s.position[0] - r - 0.05, s.position[1] - r - 0.05, s.position[2] - 0.05]
        hi = [s.position[0] + r + 0.05, s.position[1] + r + 0.05, s.position[2] + h + 0.05]
        cands = p.getOverlappingObjects(lo, hi, physicsClientId=self.client_id) or ()
        out = []
        for bid in sorted({c[0] for c in cands} - {self.body_id} - self.ground_ids):
            pts = p.getClosestPoints(self.body_id, bid, distance=0.0, physicsClientId=self.client_id)
            if any(pt[8] < -PENETRATION_TOL_M for pt in pts):
                out.append(bid)
        return out

    def remove(self) -> None:
        p.removeBody(self.body_id, physicsClientId=self.client_id)
