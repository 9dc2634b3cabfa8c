# How good must completion be? (issue 11, part 4) The degraded oracle (occnav.perception.
# DegradedOracle: the ground truth with recall r and false-positive rate fp) on the default
# benchmark's 8 worlds, from none (r = 0) to the oracle (r = 1, fp = 0). The time and energy
# ratios to `none` against each setting's completion IoU (measured on validation frames) are
# plotted by experiments/benefit_vs_iou.py as docs/results/benefit_vs_iou.png. A measurement,
# not a tuning: no threshold or setting of the benchmark is chosen from it.
#   occnav bench experiments/benefit_vs_iou.yaml --out results/benefit_vs_iou --workers 2
#   .venv/bin/python experiments/benefit_vs_iou.py results/benefit_vs_iou --data data/synth2
name: benefit_vs_iou
worlds:
  families:
    wall-pillars: [100, 101]
    urban: [100, 101]
    forest: [100, 101]
    corridor: [100, 101]
perception:
  - none
  - oracle:recall=0.25,fp=0
  - oracle:recall=0.5,fp=0
  - oracle:recall=0.75,fp=0
  - oracle:recall=0.75,fp=0.005
  - oracle:recall=0.75,fp=0.02
  - oracle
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
