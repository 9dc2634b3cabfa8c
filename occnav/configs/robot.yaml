# Default aerial-ground robot (about 2 kg, 0.6 m across, 0.3 m tall): a quadrotor on a
# wheeled chassis. Every number's source is in occnav/robot/config.py next to its field.
mass_kg: 2.0
radius_m: 0.3
height_m: 0.3
drive_speed_mps: 1.0
drive_accel_mps2: 1.0
drive_yaw_rate_rps: 1.5
fly_speed_mps: 1.5
fly_accel_mps2: 1.5
fly_yaw_rate_rps: 1.5
climb_rate_mps: 0.8
energy:
  electronics_w: 18.0
  rolling_coeff: 0.03
  drive_efficiency: 0.5
  drive_cda_m2: 0.18
  rotor_disk_area_m2: 0.2027
  figure_of_merit: 0.6
  motor_efficiency: 0.8
  climb_efficiency: 0.5
  descent_credit: 0.0
  fly_cda_m2: 0.1
  takeoff_overhead_s: 2.0
  landing_overhead_s: 1.0
  air_density_kgpm3: 1.225
