occrwkv_nav.pt:
  chosen_on: val split of /work/data/synth2 (168 frames)
  criterion: best F0.5 of the obstacle voxels added to the scan (occrwkv.fusion)
  p_occupied_min: 0.6
  precision: 0.3062
  recall: 0.1492
sconet_nav.pt:
  chosen_on: val split of /work/data/synth2 (168 frames)
  criterion: best F0.5 of the obstacle voxels added to the scan (occrwkv.fusion)
  p_occupied_min: 0.6
  precision: 0.3037
  recall: 0.1281
