# The default benchmark (`make run` = `occnav bench`): the paper's Table III analog.
# Sized to finish in <= 15 min on a 2-core machine with the trained models (see README for
# the measured per-trial times): 2 generated worlds per family x 1 seed x 4 modules = 32 trials.
# Worlds are fixed by (family, seed) and were not chosen to favour any module.
name: table3
worlds:
  families:
    wall-pillars: [100, 101]
    urban: [100, 101]
    forest: [100, 101]
    corridor: [100, 101]
perception: [none, sconet, occrwkv, oracle]
trials_per_world: 1
seed: 0
trial:
  lidar: VLP16
  lidar_h_res: 600          # mapping scans at 0.6 deg azimuth (perception scans use the full 1800)
  lidar_rate_hz: 10.0
  perception_period_s: 0.5
  replan_period_s: 1000.0    # event-driven: replan when the path turns invalid on the new map or ends (see README note)
  control_dt_s: 0.05
  goal_tolerance_m: 0.5
  time_limit_s: 60.0
  max_planning_failures: 5
  planner_time_budget_s: 2.0
  unknown_policy: optimistic
  map:
    prediction_policy: replace
    observed_wins: true
    carve_stride: 2
