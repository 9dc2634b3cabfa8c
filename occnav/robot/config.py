"""The robot's parameters: body, motion limits per mode and the energy model's constants.

The energy constants (`EnergyParams`) live with the model that uses them in
`occnav.robot.energy` and are re-exported here; imports run one way, config -> energy.

YAML (default `occnav/configs/robot.yaml`) maps onto these frozen dataclasses; an unknown
key, a non-number or a non-positive value raises `ConfigError(file, field, message)`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from occnav.configio import load_dataclass, read_yaml
from occnav.errors import ConfigError
from occnav.robot.energy import EnergyModel, EnergyParams

__all__ = ["EnergyParams", "RobotConfig", "default_config_path", "load_robot_config"]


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
        """From a YAML mapping (numbers stored as floats; `energy:` nested): an unknown key or a
        wrong type fails naming the file and the field (`energy.figure_of_merit`)."""
        if not isinstance(data, dict):
            raise ConfigError(file, None, "a robot config must be a mapping")
        return load_dataclass(cls, data, file, coerce=True, unknown="unknown key")

    @classmethod
    def from_yaml(cls, path: str | Path) -> "RobotConfig":
        return cls.from_dict(read_yaml(path), file=path)

    def with_(self, **changes) -> "RobotConfig":
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ planner export
    def planner_costs(self):
        """`planners.ModeCosts` from the energy model at cruise speeds (see EnergyModel.planner_costs)."""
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
