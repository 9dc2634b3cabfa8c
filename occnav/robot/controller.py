"""Kinematic tracking controller: follows a timed, moded path in fixed steps within limits.

The robot is *kinematic*: its state is integrated here and the pybullet body is only placed
(no dynamics). That makes trials exactly reproducible and cheap (no physics sub-steps), and
matches AGRNav's simulator, which also assumes perfect odometry. Energy and time are booked
per mode from `EnergyModel`.

Motion per mode (world frame, positions are the bottom centre of the body):
- drive: unicycle. z is pinned to 0; the heading turns toward the commanded velocity within
  `drive_yaw_rate_rps`; the forward speed follows |v_cmd| times an alignment factor that is 1
  on heading and 0 from 45 degrees of heading error on (turn in place first; no sideways
  motion) within `drive_speed_mps` and `drive_accel_mps2`.
- takeoff / fly / land: holonomic in 3D; horizontal speed within `fly_speed_mps`, vertical
  within `climb_rate_mps`, the change of the velocity vector within `fly_accel_mps2`; the
  heading turns toward the horizontal velocity within `fly_yaw_rate_rps`.
- Path tracking: v_cmd = v_ref + feedback toward the reference position at the path's clock,
  the feedback min(k e, sqrt(2 a e)) so that the robot brakes in time at the end. The path's
  clock runs with sim time, except that with `max_lag_m` set it slows while the robot is
  farther than half of that from the reference and stops at `max_lag_m`: a robot turning in
  place after a reversal otherwise falls a metre behind and then drives the straight line to
  the reference, across space the planner never checked (wall-pillars:1300028, a pole box's
  corner cut at 1 m/s).
Mode switches: leaving the ground (drive -> takeoff / fly) books `takeoff_j`; arriving back
(entering land, or drive straight from flight) books `landing_j`.
After the path ends the robot holds its last waypoint: on the ground that is `idle`
(electronics only), in the air it is hovering (`fly`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from occnav.robot.config import RobotConfig
from occnav.robot.energy import MODES, EnergyModel

AIRBORNE = ("takeoff", "fly", "land")
FEEDBACK_GAIN = 2.0  # 1/s
REVERSE_BELOW_MPS = 0.3
# forward speed scales with (cos e - cos A) / (1 - cos A) for a heading error e, zero beyond A:
# with the plain cos e a robot turning toward a path that reverses drove off at 60-90 degrees
# of error and swept sideways through space the planner never checked (wall-pillars:101: a
# pillar hit while turning back after a braking stop)
DRIVE_ALIGN_RAD = np.deg2rad(45.0)
POSITION_TOL_M = 0.005


def _zero_by_mode() -> dict[str, float]:
    return {m: 0.0 for m in MODES}


@dataclass
class RobotState:
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world, bottom centre
    yaw: float = 0.0
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world
    mode: str = "drive"                                                # drive | takeoff | fly | land
    time_s: float = 0.0
    energy_j: dict[str, float] = field(default_factory=_zero_by_mode)
    time_by_mode_s: dict[str, float] = field(default_factory=_zero_by_mode)
    distance_m: dict[str, float] = field(default_factory=_zero_by_mode)
    collided: bool = False
    collision_ids: list[int] = field(default_factory=list)

    @property
    def total_energy_j(self) -> float:
        return float(sum(self.energy_j.values()))

    @property
    def total_distance_m(self) -> float:
        return float(sum(self.distance_m.values()))

    @property
    def airborne(self) -> bool:
        return self.mode in AIRBORNE


# Scalar maths here is `math` (the C library), never numpy: numpy's scalar arctan2 / cos / norm
# take SIMD kernels on CPUs with AVX-512 and the C library elsewhere, and a last-bit difference
# in a heading grows into a different trajectory (see occnav/rays.py).
def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def _norm(v) -> float:
    return math.sqrt(sum(float(x) * float(x) for x in v))


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = _norm(v)
    return v * (limit / n) if n > limit else v


class Controller:
    def __init__(self, config: RobotConfig, dt_s: float = 0.05, max_lag_m: float | None = None):
        self.config = config
        self.energy = EnergyModel(config)
        self.dt_s = float(dt_s)
        self.max_lag_m = max_lag_m
        self.state = RobotState()
        self._path = None
        self._clock = self._path_start = 0.0   # the path's own time (sim s), see max_lag_m

    # ------------------------------------------------------------------ set-up
    def reset(self, position=(0.0, 0.0, 0.0), yaw: float = 0.0, mode: str | None = None,
              velocity=(0.0, 0.0, 0.0)) -> RobotState:
        pos = np.asarray(position, dtype=np.float64).copy()
        if mode is None:
            mode = "drive" if pos[2] <= 1e-6 else "fly"
        if mode == "drive":
            pos[2] = 0.0
        self.state = RobotState(position=pos, yaw=float(yaw), velocity=np.asarray(velocity, dtype=np.float64).copy(),
                                mode=mode)
        self._path = None
        return self.state

    def set_path(self, path) -> None:
        """`path`: a `planners.PlanResult`-like object with waypoints [N, 3], times_s [N]
        (relative to now) and modes [N - 1]."""
        wp = np.asarray(path.waypoints, dtype=np.float64).reshape(-1, 3)
        ts = np.asarray(path.times_s, dtype=np.float64).reshape(-1)
        modes = list(path.modes)
        if len(wp) != len(ts) or len(modes) != max(len(wp) - 1, 0) or np.any(np.diff(ts) < 0):
            raise ValueError("path needs N waypoints, N non-decreasing times and N-1 modes")
        unknown = set(modes) - set(AIRBORNE) - {"drive"}
        if unknown:
            raise ValueError(f"unknown path modes {sorted(unknown)}")
        self._path = (wp, ts + self.state.time_s, modes)
        # the clock takes the same float steps as state.time_s, so that without waits the two
        # stay bit-equal (and rows equal those of a controller without a clock)
        self._clock = self._path_start = self.state.time_s

    @property
    def path_done(self) -> bool:
        return self._path is None or self._clock >= self._path[1][-1] - 1e-9

    @property
    def path_elapsed_s(self) -> float:
        """How far along its timing the current path is (sim s since set_path, less the waits)."""
        return self._clock - self._path_start

    # ------------------------------------------------------------------ stepping
    def step(self) -> RobotState:
        """One step tracking the path (or holding position without one)."""
        s = self.state
        if self._path is None or len(self._path[0]) == 0:
            return self._hold()
        wp, ts, modes = self._path
        t = self._clock
        if t >= ts[-1] - 1e-9:
            ref_pos, ref_vel = wp[-1], np.zeros(3)
            mode = modes[-1] if modes else s.mode
            if mode in ("takeoff",):
                mode = "fly"
            if mode == "land":
                mode = "drive" if s.position[2] <= 1e-3 else "land"
        else:
            i = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2))
            span = ts[i + 1] - ts[i]
            u = 0.0 if span <= 0 else (t - ts[i]) / span
            ref_pos = wp[i] + u * (wp[i + 1] - wp[i])
            ref_vel = np.zeros(3) if span <= 0 else (wp[i + 1] - wp[i]) / span
            mode = modes[i]
        self._switch_mode(mode)
        err = ref_pos - s.position
        rate = self._clock_rate(err, s.mode) if t < ts[-1] - 1e-9 else 1.0
        ref_vel = ref_vel * rate   # x * 1.0 is x exactly: without waits nothing changes
        v_cmd = ref_vel + self._feedback(err, s.mode)
        # brake in time for the point where this mode's run ends (a stop or a mode switch):
        # a lagging robot would otherwise overshoot it when the reference halts there
        stop = wp[self._run_end(modes, t)]
        to_stop = stop - s.position
        if s.mode == "drive":
            to_stop[2] = 0.0
        accel = self.config.drive_accel_mps2 if s.mode == "drive" else self.config.fly_accel_mps2
        v_cmd = _clip_norm(v_cmd, math.sqrt(2.0 * accel * _norm(to_stop)) + 1e-9)
        if s.mode == "drive":
            v_new, yaw_new = self._drive_toward(v_cmd)
        else:
            v_new, yaw_new = self._fly_toward(v_cmd)
        holding = self.path_done and s.mode == "drive" and _norm(v_new) < 1e-6
        self._clock += self.dt_s * rate
        return self._integrate(v_new, yaw_new, bucket="idle" if holding else None)

    def step_command(self, v_robot, yaw_rate_rps: float, fly: bool) -> RobotState:
        """One step of a velocity command in the robot frame (forward, left, up; m/s) and a yaw
        rate (rad/s). `fly` asks for flight: from the ground that is a take-off; releasing it
        in the air descends at the climb rate (mode land) until touch-down, then drives.
        While driving, the sideways and vertical commands are ignored (unicycle)."""
        s = self.state
        v_robot = np.asarray(v_robot, dtype=np.float64)
        if fly and s.mode in ("drive", "land"):
            self._switch_mode("fly")
        elif not fly and s.mode in ("fly", "takeoff"):
            self._switch_mode("land")
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        yaw_rate_lim = self.config.drive_yaw_rate_rps if s.mode == "drive" else self.config.fly_yaw_rate_rps
        yaw_new = s.yaw + float(np.clip(yaw_rate_rps, -yaw_rate_lim, yaw_rate_lim)) * self.dt_s
        if s.mode == "drive":
            fwd = float(np.clip(v_robot[0], -self.config.drive_speed_mps, self.config.drive_speed_mps))
            cur = float(s.velocity[0] * c + s.velocity[1] * sn)
            fwd = cur + float(np.clip(fwd - cur, -self.config.drive_accel_mps2 * self.dt_s,
                                      self.config.drive_accel_mps2 * self.dt_s))
            v_new = fwd * np.array([math.cos(yaw_new), math.sin(yaw_new), 0.0])
        else:
            v_world = np.array([c * v_robot[0] - sn * v_robot[1], sn * v_robot[0] + c * v_robot[1], v_robot[2]])
            if s.mode == "land":
                v_world[2] = -self.config.climb_rate_mps
            v_new = self._fly_limits(v_world)
        state = self._integrate(v_new, _wrap(yaw_new))
        if state.mode == "land" and state.position[2] <= 1e-9:
            self._switch_mode("drive")
        return state

    # ------------------------------------------------------------------ internals
    def _hold(self) -> RobotState:
        s = self.state
        if s.mode == "drive":
            v_new, yaw = self._drive_toward(np.zeros(3))
            return self._integrate(v_new, yaw, bucket="idle" if _norm(v_new) < 1e-6 else None)
        v_new, yaw = self._fly_toward(np.zeros(3))
        return self._integrate(v_new, yaw)

    def _run_end(self, modes: list[str], t: float) -> int:
        """Index of the waypoint ending the run of same-mode segments active at time t."""
        ts = self._path[1]
        if not modes or t >= ts[-1]:
            return len(ts) - 1
        i = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(modes) - 1))
        j = i
        while j + 1 < len(modes) and modes[j + 1] == modes[i]:
            j += 1
        return j + 1

    def _switch_mode(self, mode: str) -> None:
        s = self.state
        if mode == s.mode:
            return
        if s.mode == "drive" and mode in AIRBORNE:
            s.energy_j["takeoff"] += self.energy.takeoff_j
        elif s.mode in ("takeoff", "fly") and mode in ("land", "drive"):
            s.energy_j["land"] += self.energy.landing_j
        if mode == "drive":
            s.position[2] = 0.0
            s.velocity[2] = 0.0
        s.mode = mode

    def _clock_rate(self, err: np.ndarray, mode: str) -> float:
        """How fast the path's clock runs: 1 while the robot is within half of `max_lag_m` of
        its reference, slowing linearly to 0 at `max_lag_m` (a clock that stops outright
        also drops the reference's velocity, and the robot crawls after it on feedback)."""
        if self.max_lag_m is None:
            return 1.0
        lag = math.hypot(err[0], err[1]) if mode == "drive" else _norm(err)
        return min(max(2.0 - 2.0 * lag / self.max_lag_m, 0.0), 1.0)

    def _feedback(self, err: np.ndarray, mode: str) -> np.ndarray:
        e = err.copy()
        if mode == "drive":
            e[2] = 0.0
        n = _norm(e)
        if n < POSITION_TOL_M:  # a dead band, so that a robot holding a point comes to rest
            return np.zeros(3)
        accel = self.config.drive_accel_mps2 if mode == "drive" else self.config.fly_accel_mps2
        return e / n * min(FEEDBACK_GAIN * n, math.sqrt(2.0 * accel * n))

    def _drive_toward(self, v_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        cfg, s, dt = self.config, self.state, self.dt_s
        speed_cmd = math.hypot(v_cmd[0], v_cmd[1])
        yaw = s.yaw
        if speed_cmd > 1e-3:
            target = math.atan2(v_cmd[1], v_cmd[0])
            # small corrections behind the robot (an overshoot at the goal) are driven in
            # reverse rather than by turning around, which would swing the body sideways
            sign = -1.0 if math.cos(target - yaw) < 0 and speed_cmd < REVERSE_BELOW_MPS else 1.0
            if sign < 0:
                target += math.pi
            turn = _wrap(target - yaw)
            yaw = _wrap(yaw + float(np.clip(turn, -cfg.drive_yaw_rate_rps * dt, cfg.drive_yaw_rate_rps * dt)))
            cos_a = math.cos(DRIVE_ALIGN_RAD)
            speed_cmd *= sign * max((math.cos(_wrap(target - yaw)) - cos_a) / (1.0 - cos_a), 0.0)
        speed_cmd = float(np.clip(speed_cmd, -cfg.drive_speed_mps, cfg.drive_speed_mps))
        cur = float(s.velocity[0] * math.cos(s.yaw) + s.velocity[1] * math.sin(s.yaw))  # signed forward speed
        speed = cur + float(np.clip(speed_cmd - cur, -cfg.drive_accel_mps2 * dt, cfg.drive_accel_mps2 * dt))
        return speed * np.array([math.cos(yaw), math.sin(yaw), 0.0]), yaw

    def _fly_limits(self, v_cmd: np.ndarray) -> np.ndarray:
        cfg = self.config
        v = v_cmd.copy()
        v[:2] = _clip_norm(v[:2], cfg.fly_speed_mps)
        v[2] = float(np.clip(v[2], -cfg.climb_rate_mps, cfg.climb_rate_mps))
        return self.state.velocity + _clip_norm(v - self.state.velocity, cfg.fly_accel_mps2 * self.dt_s)

    def _fly_toward(self, v_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        cfg, s, dt = self.config, self.state, self.dt_s
        v = self._fly_limits(v_cmd)
        yaw = s.yaw
        if math.hypot(v[0], v[1]) > 0.2:
            turn = _wrap(math.atan2(v[1], v[0]) - yaw)
            yaw = _wrap(yaw + float(np.clip(turn, -cfg.fly_yaw_rate_rps * dt, cfg.fly_yaw_rate_rps * dt)))
        return v, yaw

    def _integrate(self, v_new: np.ndarray, yaw_new: float, bucket: str | None = None) -> RobotState:
        s, dt = self.state, self.dt_s
        v_new = np.asarray(v_new, dtype=np.float64).copy()
        pos = s.position + v_new * dt
        if s.mode == "drive":
            pos[2], v_new[2] = 0.0, 0.0
        elif pos[2] < 0.0:  # the ground stops a descent
            v_new[2] = -s.position[2] / dt
            pos[2] = 0.0
        s.position, s.velocity, s.yaw = pos, v_new, float(yaw_new)
        bucket = bucket or s.mode
        power = self.energy.power_w(bucket, math.hypot(v_new[0], v_new[1]), float(v_new[2]))
        s.energy_j[bucket] += power * dt
        s.time_by_mode_s[bucket] += dt
        s.distance_m[bucket] += _norm(v_new) * dt
        s.time_s += dt
        return s
