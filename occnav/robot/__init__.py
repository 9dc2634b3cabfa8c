"""The aerial-ground robot: config (limits, energy constants), energy model, kinematic
tracking controller and the pybullet body with contact checks."""
from occnav.robot.body import Robot, silence_stdout, urdf_path
from occnav.robot.config import RobotConfig, default_config_path, load_robot_config
from occnav.robot.controller import AIRBORNE, Controller, RobotState
from occnav.robot.energy import MODES, EnergyModel, EnergyParams

__all__ = ["Robot", "RobotConfig", "EnergyParams", "EnergyModel", "Controller", "RobotState",
           "load_robot_config", "default_config_path", "urdf_path", "silence_stdout", "MODES", "AIRBORNE"]
