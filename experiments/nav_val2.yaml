# A second set of validation worlds for navigation (session 9): the next 8 validation worlds of
# the shipped checkpoints' dataset (world seeds 1,300,008-1,300,015, family = the i-th of
# wall-pillars, urban, forest, corridor), never trained on, with the benchmark's trial settings.
# One set of 8 worlds and one trial seed decides by chance where a single flight dominates a sum
# (README, validation section), so a decision rule can ask for both sets.
#   occnav bench experiments/nav_val2.yaml --out results/nav_val2 --workers 2
name: nav_val2
worlds:
  families:
    wall-pillars: [1300008, 1300012]
    urban: [1300009, 1300013]
    forest: [1300010, 1300014]
    corridor: [1300011, 1300015]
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
