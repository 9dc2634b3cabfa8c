# Validation worlds, third set (session 11): the other 16 of data/synth2's 32 validation worlds
# (seeds 1300016..1300031, 4 per family; nav_val holds 1300000-07, nav_val2 1300008-15), with the
# same trial settings as table3.yaml. Like nav_val and nav_val2 a place to decide, never a test.
#   occnav bench experiments/nav_val3.yaml --out results/nav_val3 --workers 2
name: nav_val3
worlds:
  families:
    wall-pillars: [1300016, 1300020, 1300024, 1300028]
    urban: [1300017, 1300021, 1300025, 1300029]
    forest: [1300018, 1300022, 1300026, 1300030]
    corridor: [1300019, 1300023, 1300027, 1300031]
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
  time_limit_s: 120.0
  max_planning_failures: 5
  planner_time_budget_s: 30.0
  unknown_policy: optimistic
  map:
    prediction_policy: window
    observed_wins: true
    carve_stride: 2
