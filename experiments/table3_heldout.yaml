# The held-out benchmark (issue 11): generated worlds from seeds used nowhere else in the project
# (not by table3 / table3_full (100..129), the dataset (>= 1,000,000), the tests (0..7) or the
# perf scripts (0..N)), 4 families x 4 seeds x 2 trial seeds x 4 modules = 128 trials; the same
# trial settings as table3.yaml. Nothing (worlds, seeds, thresholds) was chosen by looking at it.
#   occnav bench experiments/table3_heldout.yaml --out results/table3_heldout --workers 2
name: table3_heldout
worlds:
  families:
    wall-pillars: [500, 501, 502, 503]
    urban: [500, 501, 502, 503]
    forest: [500, 501, 502, 503]
    corridor: [500, 501, 502, 503]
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
