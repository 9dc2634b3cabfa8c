# OccRWKV model config 'nav': The simulator's local grid (occnav.grid.NAV_GRID), the authors' topology with ~1/8 widths for real time on a 2-core CPU.
# Maps field by field onto occrwkv.config.ModelConfig (load with occrwkv.config.load_config).
name: nav
lims:
- [0.0, 25.6]
- [-12.8, 12.8]
- [-0.1, 3.1]
sizes: [128, 128, 16]
voxel_m: 0.2
num_classes: 20
widths:
  vfe_hidden: 8
  sem_in: [8, 8, 16]
  sem_out: [8, 16, 32]
  com: [4, 8, 8]
  unet: [8, 16, 32, 64, 64]
  up: [64, 32, 16, 8]
  sem_aux_hidden: 16
width_factor: 1.0
sc_class_freq: null
ss_class_freq: null
use_sem_rwkv: true
use_geo_rwkv: true
use_bev_rwkv: true
build_unused_up_rwkv: false
fine_offset_fix: true
use_ln0: true
dropout: 0.1
class_weighting: inv_sqrt
