# The default benchmark (`make run` = `occnav bench`): the paper's Table III analog.
# Sized for <= 15 min on a 2-core machine with --workers 2: 2 generated worlds per family
# (consecutive seeds 100, 101) x 1 seed x 4 modules = 32 trials. Estimate from measured CPU
# times (loaded machine, OMP_NUM_THREADS=1): none/oracle 10-35 CPU s per trial, network
# inference ~0.37 CPU s per perception tick (2 per sim s) -> ~45 CPU s per network trial;
# 16 x 45 + 16 x 20 = ~1040 CPU s / 2 workers = ~9 min. Worlds were not chosen to favour any module.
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
  replan_period_s: 1.0       # and whenever the path turns invalid on the new map or ends
  control_dt_s: 0.05
  goal_tolerance_m: 0.5
  time_limit_s: 120.0        # sim s: without perception the robot may explore along a 20 m wall first
  max_planning_failures: 5
  planner_time_budget_s: 2.0
  unknown_policy: optimistic
  map:
    prediction_policy: window  # replace inside the perceived footprint (see occnav/mapping.py)
    observed_wins: true
    carve_stride: 2
