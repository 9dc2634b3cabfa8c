"""Native-torch ops for OccRWKV: Bi-WKV, segment reductions / voxel hashing, submanifold conv."""

from occrwkv.ops.scatter import scatter_count, scatter_max, scatter_mean, scatter_sum, unique_voxels
from occrwkv.ops.sparse import SparseTensor, SubMConv3d, build_rulebook
from occrwkv.ops.wkv import bi_wkv

__all__ = ["bi_wkv", "scatter_sum", "scatter_mean", "scatter_max", "scatter_count", "unique_voxels",
           "SparseTensor", "SubMConv3d", "build_rulebook"]
