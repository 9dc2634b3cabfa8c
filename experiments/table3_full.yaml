# The full benchmark: 30 generated worlds per family (seeds 100..129;
# the synthetic training data uses world seeds 0..63, validation 300000+ and test 600000+) x 2 trial seeds x 4 modules
# = 960 trials. Same trial settings as table3.yaml. Parallel: --workers N, or --backend ray on a cluster;
# resumable with --resume. occnav bench experiments/table3_full.yaml --out results/table3_full
name: table3_full
worlds:
  families:
    wall-pillars: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129]
    urban: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129]
    forest: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129]
    corridor: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129]
perception: [none, sconet, occrwkv, oracle]
trials_per_world: 2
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
  planner_time_budget_s: 30.0   # a safety net only: plans are bounded by iterations (row: planner_deadline_hits)
  unknown_policy: optimistic
  map:
    prediction_policy: window  # replace inside the perceived footprint (see occnav/mapping.py)
    observed_wins: true
    carve_stride: 2
