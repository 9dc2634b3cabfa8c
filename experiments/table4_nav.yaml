# Table IV in navigation: OccRWKV without each family of RWKV blocks, beside the full model, in the
# default benchmark's trials (`experiments/table3.yaml`'s worlds and trial settings, two trial seeds
# per world). Every variant, the full one included, started from the shipped occrwkv_nav.pt (what it
# keeps of it) and trained the same 1000 steps (`experiments/ablation.py --init-from ... --steps`;
# occrwkv/weights/occrwkv_nav_ablation.md has the command, its SSC scores and each variant's fusion
# threshold, chosen on validation frames as the shipped model's was).
#   occnav bench experiments/table4_nav.yaml --out results/table4_nav --workers 2
name: table4_nav
worlds:
  families:
    wall-pillars: [100, 101]
    urban: [100, 101]
    forest: [100, 101]
    corridor: [100, 101]
perception: [none, occrwkv@full, occrwkv@no-sem-rwkv, occrwkv@no-geo-rwkv, occrwkv@no-bev-rwkv]
checkpoints:
  occrwkv@full: occrwkv/weights/occrwkv_nav_abl_full.pt
  occrwkv@no-sem-rwkv: occrwkv/weights/occrwkv_nav_abl_no_sem_rwkv.pt
  occrwkv@no-geo-rwkv: occrwkv/weights/occrwkv_nav_abl_no_geo_rwkv.pt
  occrwkv@no-bev-rwkv: occrwkv/weights/occrwkv_nav_abl_no_bev_rwkv.pt
trials_per_world: 2
seed: 0
trial:
  lidar: VLP16
  lidar_h_res: 600          # mapping scans at 0.6 deg azimuth (perception scans use the full 1800)
  lidar_rate_hz: 10.0
  perception_period_s: 0.5
  replan_period_s: 1.0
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
