# Validation worlds for navigation: where decisions are made (a new checkpoint, a fusion
# threshold, a controller or planner rule), so that the benchmark (table3.yaml) and the held-out
# worlds (table3_heldout.yaml) stay tests. These are the first 8 validation worlds of the
# dataset the shipped checkpoints were trained on (README; `--seed 0`: world_seed = 1 * 1000000 + 300000 + i,
# family = the i-th of wall-pillars, urban, forest, corridor): the worlds whose frames choose the
# fusion thresholds, never trained on. The same trial settings as table3.yaml.
#   occnav bench experiments/nav_val.yaml --out results/nav_val --workers 2
#   occnav bench experiments/nav_val.yaml --out results/nav_val_candidate --workers 2 \
#       --perception none,occrwkv --checkpoint occrwkv=CANDIDATE.pt
name: nav_val
worlds:
  families:
    wall-pillars: [1300000, 1300004]
    urban: [1300001, 1300005]
    forest: [1300002, 1300006]
    corridor: [1300003, 1300007]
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
