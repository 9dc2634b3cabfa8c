"""The robot's parameters: body, motion limits per mode and the energy model's constants.

YAML (default `occnav/configs/robot.yaml`) maps onto these frozen dataclasses; an unknown
key, a non-number or a non-positive value raises `ConfigError(file, field, message)`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from occnav.errors import ConfigError


@dataclass(frozen=True)
class EnergyParams:
    # Always-on avionics, compute and sensing in both modes: a Jetson Xavier NX in its 10 W
    # mode (NVIDIA module spec; HE-Nav's hardware list) plus a VLP-16 LiDAR at 8 W (Velodyne datasheet).
    electronics_w: float = 18.0
    # Rolling resistance of small rubber wheels on asphalt / concrete: 0.01-0.05 (reference
    # notes section 4); 0.03 is the middle.
    rolling_coeff: float = 0.03
    # Small brushed gear-motors plus gearbox: about 50 % battery-to-wheel (reference notes section 4).
    drive_efficiency: float = 0.5
    # Bluff body: Cd about 1.0 on a 0.6 m x 0.3 m frontal area.
    drive_cda_m2: float = 0.18
    # Four 10-inch propellers: 4 * pi * 0.127^2 (reference notes section 4).
    rotor_disk_area_m2: float = 0.2027
    # Small rotors reach a figure of merit of 0.5-0.7 (Leishman, Principles of Helicopter
    # Aerodynamics, ch. 2); 0.6 as in the reference notes.
    figure_of_merit: float = 0.6
    # ESC + brushless motor, battery to shaft (reference notes section 4).
    motor_efficiency: float = 0.8
    # Battery to useful climb work (motor and propulsive losses together).
    climb_efficiency: float = 0.5
    # Fraction of m g |v_z| recovered while descending; 0 = no credit (conservative: a 3DR
    # Solo only saves ~10 % of hover power in descent, ArduPilot forum, reference notes section 4).
    descent_credit: float = 0.0
    # Quadrotor frame with the chassis below, seen edge-on in forward flight.
    fly_cda_m2: float = 0.1
    # Take-off and landing overheads on top of the motion itself: rotor spin-up and the
    # ground-effect transition (take-off), flare and spin-down (landing), as seconds of
    # hover power. Assumed values; they make a mode switch cost ~550 J and ~280 J.
    takeoff_overhead_s: float = 2.0
    landing_overhead_s: float = 1.0
    air_density_kgpm3: float = 1.225  # ISA sea level
    gravity_mps2: float = 9.81


@dataclass(frozen=True)
class RobotConfig:
    """Geometry and limits. Positions are the body's bottom centre; the collision body is
    the upright cylinder of `radius_m` and `height_m` in `occnav/assets/robot.urdf`."""

    mass_kg: float = 2.0
    radius_m: float = 0.3
    height_m: float = 0.3
    drive_speed_mps: float = 1.0       # placeholder cruise speeds (reference notes section 4)
    drive_accel_mps2: float = 1.0
    drive_yaw_rate_rps: float = 1.5    # rad/s, skid-steer turning in place
    fly_speed_mps: float = 1.5         # horizontal
    fly_accel_mps2: float = 1.5
    fly_yaw_rate_rps: float = 1.5
    climb_rate_mps: float = 0.8        # vertical speed limit, up and down
    energy: EnergyParams = field(default_factory=EnergyParams)

    def __post_init__(self):
        for f in fields(self):
            if f.name != "energy":
                _check_positive(None, f.name, getattr(self, f.name))
        for f in fields(self.energy):
            v = getattr(self.energy, f.name)
            if f.name == "descent_credit":
                if not 0.0 <= v <= 1.0:
                    raise ConfigError(None, "energy.descent_credit", f"must be in [0, 1], got {v}")
            elif f.name in ("takeoff_overhead_s", "landing_overhead_s"):
                if v < 0:
                    raise ConfigError(None, f"energy.{f.name}", f"must be >= 0, got {v}")
            else:
                _check_positive(None, f"energy.{f.name}", v)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: Any, file: str | Path | None = None) -> "RobotConfig":
        if not isinstance(data, dict):
            raise ConfigError(file, None, "a robot config must be a mapping")
        data = dict(data)
        energy = data.pop("energy", {}) or {}
        if not isinstance(energy, dict):
            raise ConfigError(file, "energy", "must be a mapping")
        top = _typed(file, "", cls, data, exclude=("energy",))
        en = _typed(file, "energy.", EnergyParams, energy)
        try:
            return cls(**top, energy=EnergyParams(**en))
        except ConfigError as e:  # re-raise with the file named
            raise ConfigError(file, e.field, e.message) from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> "RobotConfig":
        try:
            data = yaml.safe_load(Path(path).read_text())
        except OSError as e:
            raise ConfigError(path, None, f"cannot read: {e.strerror}") from None
        except yaml.YAMLError as e:
            raise ConfigError(path, None, f"malformed YAML: {str(e).splitlines()[0]}") from None
        return cls.from_dict(data, file=path)

    def with_(self, **changes) -> "RobotConfig":
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ planner export
    def planner_costs(self):
        """`planners.ModeCosts` from the energy model at cruise speeds (see EnergyModel.per_metre)."""
        from occnav.robot.energy import EnergyModel
        return EnergyModel(self).planner_costs()

    def planner_limits(self):
        from planners import ModeLimits
        return ModeLimits(drive_speed_mps=self.drive_speed_mps, drive_accel_mps2=self.drive_accel_mps2,
                          fly_speed_mps=self.fly_speed_mps, fly_accel_mps2=self.fly_accel_mps2,
                          climb_rate_mps=self.climb_rate_mps)


def default_config_path() -> Path:
    return Path(str(resources.files("occnav") / "configs" / "robot.yaml"))


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """The YAML at `path`, or the packaged default (the dataclass defaults if it is absent)."""
    if path is None:
        path = default_config_path()
        if not path.is_file():
            return RobotConfig()
    return RobotConfig.from_yaml(path)


def _check_positive(file, name: str, v: Any) -> None:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
        raise ConfigError(file, name, f"must be a positive number, got {v!r}")


def _typed(file, prefix: str, cls, data: dict, exclude=()) -> dict:
    known = {f.name for f in fields(cls)} - set(exclude)
    out = {}
    for k, v in data.items():
        if k not in known:
            raise ConfigError(file, f"{prefix}{k}", "unknown key")
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise ConfigError(file, f"{prefix}{k}", f"must be a number, got {v!r}")
        out[k] = float(v)
    return out
