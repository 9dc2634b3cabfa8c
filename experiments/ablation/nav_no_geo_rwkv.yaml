# OccRWKV ablation (the paper's ablation of its RWKV blocks): the nav config without the Geo-RWKV blocks.
base: nav
name: nav-no-geo-rwkv
use_geo_rwkv: false
