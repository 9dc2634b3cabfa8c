# OccRWKV model config 'paper': SemanticKITTI geometry and the authors' widths; builds the 4 unused decoder RWKV blocks (37.9 M params as logged).
# Maps field by field onto occrwkv.config.ModelConfig (load with occrwkv.config.load_config).
name: paper
lims:
- [0.0, 51.2]
- [-25.6, 25.6]
- [-2.0, 4.4]
sizes: [256, 256, 32]
voxel_m: 0.2
num_classes: 20
widths:
  vfe_hidden: 16
  sem_in: [32, 64, 128]
  sem_out: [64, 128, 256]
  com: [16, 32, 64]
  unet: [64, 128, 256, 512, 512]
  up: [512, 256, 128, 128]
  sem_aux_hidden: 64
width_factor: 1.0
sc_class_freq: null
ss_class_freq: null
use_sem_rwkv: true
use_geo_rwkv: true
use_bev_rwkv: true
build_unused_up_rwkv: true
fine_offset_fix: true
use_ln0: true
dropout: 0.5
