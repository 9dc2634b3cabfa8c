# OccRWKV ablation (the paper's ablation of its RWKV blocks): the nav config without the BEV-RWKV blocks.
base: nav
name: nav-no-bev-rwkv
use_bev_rwkv: false
