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

from occnav.robot.config import RobotConfig

MODES = ("drive", "takeoff", "fly", "land", "idle")


class EnergyModel:
    def __init__(self, config: RobotConfig):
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
