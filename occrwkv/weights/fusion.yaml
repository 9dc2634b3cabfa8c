occrwkv_nav.pt:
  chosen_on: val split of data/synth3 (168 frames, accumulated input)
  criterion: the lowest threshold at which the obstacle voxels added to the input
    reach precision 0.5 (occrwkv.fusion)
  near_seen_chosen_by: 'validation worlds, rules 16, 20 and 21 (README): on fresh
    trial seeds 6-8, failures 0 -> 0, geo-means 0.942x time, 0.951x energy over 96
    pairs'
  near_seen_voxels: 2
  p_obstacle_min: 0.7
  precision: 0.5004
  recall: 0.0872
occrwkv_nav_abl_full.pt:
  chosen_on: val split of data/synth2 (168 frames, accumulated input)
  criterion: the lowest threshold at which the obstacle voxels added to the input
    reach precision 0.5 (occrwkv.fusion)
  p_obstacle_min: 0.85
  precision: 0.5642
  recall: 0.0174
occrwkv_nav_abl_no_bev_rwkv.pt:
  chosen_on: val split of data/synth2 (168 frames, accumulated input)
  criterion: the lowest threshold at which the obstacle voxels added to the input
    reach precision 0.5 (occrwkv.fusion)
  p_obstacle_min: 0.85
  precision: 0.6136
  recall: 0.0113
occrwkv_nav_abl_no_geo_rwkv.pt:
  chosen_on: val split of data/synth2 (168 frames, accumulated input)
  criterion: the lowest threshold at which the obstacle voxels added to the input
    reach precision 0.5 (occrwkv.fusion)
  p_obstacle_min: 0.8
  precision: 0.5009
  recall: 0.0239
occrwkv_nav_abl_no_sem_rwkv.pt:
  chosen_on: val split of data/synth2 (168 frames, accumulated input)
  criterion: the lowest threshold at which the obstacle voxels added to the input
    reach precision 0.5 (occrwkv.fusion)
  p_obstacle_min: 0.85
  precision: 0.6195
  recall: 0.0139
sconet_nav.pt:
  chosen_on: val split of data/synth2 (168 frames)
  criterion: the lowest threshold at which the obstacle voxels added to the scan reach
    precision 0.5 (occrwkv.fusion)
  p_obstacle_min: 0.9
  precision: 0.5288
  recall: 0.0042
