# The default benchmark (`make run` = `occnav bench`): the paper's Table III analog.
# 2 generated worlds per family (consecutive seeds 100, 101; never chosen for any module's sake)
# x 1 seed x 4 modules = 32 trials, sized for <= 15 min on a 2-core machine with --workers 2.
# Sizing from CPU times measured with OMP_NUM_THREADS=1 on a machine loaded by two training
# jobs (2026-12-13, after the map / controller fixes of issue 6):
#   none + oracle, all 16 trials: ~370 CPU s (0.35-0.65 CPU s per sim s: a 10 Hz scan of
#     9600 rays is 23-40 ms in pybullet, forest the dearest; sim times 20-92 s, forest longest);
#   networks: + ~0.36 (OccRWKV) / ~0.45 (SCONet) CPU s per perception call (inference plus the
#     full-resolution perception scan), 2 calls per sim s; with sim times like `none` (~410 sim s
#     over the 8 worlds) ~500 and ~580 CPU s;
#   total ~1450 CPU s / 2 workers = ~12 min. If trained networks make trials much longer (time
#   outs), `perception_period_s: 1.0` cuts the network share in half (~9.5 min); AGRNav
#   predicted every 0.55 s, hence 0.5 s here.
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
  planner_time_budget_s: 30.0   # a safety net only: plans are bounded by iterations (row: planner_deadline_hits)
  unknown_policy: optimistic
  map:
    prediction_policy: window  # replace inside the perceived footprint (see occnav/mapping.py)
    observed_wins: true
    carve_stride: 2
