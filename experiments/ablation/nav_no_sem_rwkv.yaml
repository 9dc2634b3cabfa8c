# OccRWKV ablation (the paper's ablation of its RWKV blocks): the nav config without the Sem-RWKV blocks.
base: nav
name: nav-no-sem-rwkv
use_sem_rwkv: false
