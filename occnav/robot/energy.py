"""Battery power of the aerial-ground robot per mode (watts), from first-principles models.

Driving (wheeled chassis):
    P_drive(v) = P_e + C_rr m g v / eta_d + 0.5 rho CdA_d v^3 / eta_d
Flying (momentum theory for the induced power of the rotors in hover, Leishman ch. 2):
    P_ind      = (m g)^1.5 / sqrt(2 rho A) / FM / eta_m
    P_fly(v_h, v_z) = P_e + P_ind + P_climb(v_z) + 0.5 rho CdA_f v_h^3 / eta_m
    P_climb    = m g v_z / eta_c            (v_z > 0)
               = -credit m g |v_z|          (v_z < 0; credit 0 by default: no saving in descent)
The induced-power saving of forward flight (translational lift) is ignored: conservative,
and it keeps hover the cheapest flight state, which a planner should not exploit anyway.
Take-off and landing add fixed overheads (`takeoff_overhead_s`, `landing_overhead_s` of rotor
power P_ind) on top of the flight power of their own motion.

With the defaults (2 kg): P_drive(1 m/s) ~ 19.4 W, P_hover = P_e + P_ind ~ 18 + 257 = 275 W:
flying costs ~14x more per second; propulsion alone (P_ind 257 W vs 1.4 W of traction) ~180x,
matching reported platforms (reference notes section 4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

MODES = ("drive", "takeoff", "fly", "land", "idle")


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


class EnergyConfig(Protocol):
    """What the model reads of an `occnav.robot.config.RobotConfig` (typed structurally, so that
    this module does not import config: config imports it for `EnergyParams` and `planner_costs`)."""

    mass_kg: float
    drive_speed_mps: float
    fly_speed_mps: float
    climb_rate_mps: float
    energy: EnergyParams


class EnergyModel:
    def __init__(self, config: EnergyConfig):
        self.config = config
        self.p = config.energy

    @property
    def weight_n(self) -> float:
        return self.config.mass_kg * self.p.gravity_mps2

    def drive_power_w(self, speed_mps: float) -> float:
        v = abs(speed_mps)
        traction = self.p.rolling_coeff * self.weight_n * v
        drag = 0.5 * self.p.air_density_kgpm3 * self.p.drive_cda_m2 * v ** 3
        return self.p.electronics_w + (traction + drag) / self.p.drive_efficiency

    def induced_power_w(self) -> float:
        """Rotor power to hover (battery side)."""
        ideal = self.weight_n ** 1.5 / math.sqrt(2.0 * self.p.air_density_kgpm3 * self.p.rotor_disk_area_m2)
        return ideal / self.p.figure_of_merit / self.p.motor_efficiency

    def fly_power_w(self, horizontal_speed_mps: float = 0.0, vertical_speed_mps: float = 0.0) -> float:
        vz = vertical_speed_mps
        if vz >= 0:
            climb = self.weight_n * vz / self.p.climb_efficiency
        else:
            climb = -self.p.descent_credit * self.weight_n * abs(vz)
        drag = 0.5 * self.p.air_density_kgpm3 * self.p.fly_cda_m2 * abs(horizontal_speed_mps) ** 3 / self.p.motor_efficiency
        rotors = max(self.induced_power_w() + climb + drag, 0.0)
        return self.p.electronics_w + rotors

    def hover_power_w(self) -> float:
        return self.fly_power_w(0.0, 0.0)

    def idle_power_w(self) -> float:
        return self.p.electronics_w

    def power_w(self, mode: str, horizontal_speed_mps: float, vertical_speed_mps: float) -> float:
        if mode == "drive":
            return self.drive_power_w(horizontal_speed_mps)
        if mode in ("fly", "takeoff", "land"):
            return self.fly_power_w(horizontal_speed_mps, vertical_speed_mps)
        if mode == "idle":
            return self.idle_power_w()
        raise ValueError(f"unknown mode {mode!r}")

    @property
    def takeoff_j(self) -> float:
        return self.p.takeoff_overhead_s * self.induced_power_w()

    @property
    def landing_j(self) -> float:
        return self.p.landing_overhead_s * self.induced_power_w()

    def planner_costs(self):
        """Per-metre costs at cruise speed for `planners.ModeCosts`.

        drive_j_per_m = P_drive(v_d) / v_d, fly_j_per_m = P_fly(v_f, 0) / v_f. climb_j_per_m is
        chosen so that fly_j_per_m + climb_j_per_m equals the true cost of a vertical climb at
        the climb rate, P_fly(0, v_c) / v_c: slanted climbs are then slightly overestimated.
        """
        from planners import ModeCosts
        c = self.config
        drive = self.drive_power_w(c.drive_speed_mps) / c.drive_speed_mps
        fly = self.fly_power_w(c.fly_speed_mps, 0.0) / c.fly_speed_mps
        vertical = self.fly_power_w(0.0, c.climb_rate_mps) / c.climb_rate_mps
        return ModeCosts(drive_j_per_m=drive, fly_j_per_m=fly, climb_j_per_m=max(vertical - fly, 0.0),
                         takeoff_j=self.takeoff_j, landing_j=self.landing_j)
