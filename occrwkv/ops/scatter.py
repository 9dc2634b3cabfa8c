"""Segment reductions (torch_scatter replacements) and voxel hashing, native torch only.

All reductions take ``src`` [N, C] (or [N]), an ``index`` [N] long with values in [0, M) and
the output size ``M`` (``dim_size``); rows of the output that receive no element are 0 (as
torch_scatter returns for sum/mean/max).  Gradients flow through all three: ``scatter_reduce``
'amax' splits ties evenly among the maxima, ``index_add_`` is linear.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["scatter_sum", "scatter_mean", "scatter_max", "scatter_count", "unique_voxels"]


# Why pad: the CPU index_add_ / scatter_reduce kernels take a per-element path for rows of
# 4 to 15 values and a vectorised one from 16 (10k rows into 5k segments, 2 threads: amax
# 1.6 ms at width 8, 0.3 ms at 16; sum 0.52 vs 0.26 ms), so narrow rows are zero-padded to 16
# and sliced back (values and gradients unchanged).
_FAST_WIDTH = 16


def _narrow(src: torch.Tensor) -> bool:
    return src.dim() == 2 and src.device.type == "cpu" and 4 <= src.shape[1] < _FAST_WIDTH


def _padded(reduce, src: torch.Tensor, index: torch.Tensor, dim_size: int) -> torch.Tensor:
    return reduce(F.pad(src, (0, _FAST_WIDTH - src.shape[1])), index, dim_size)[:, :src.shape[1]]


def _expand_index(index: torch.Tensor, src: torch.Tensor) -> torch.Tensor:
    if index.dim() != 1 or index.shape[0] != src.shape[0]:
        raise ValueError(f"index must be [N={src.shape[0]}], got {tuple(index.shape)}")
    return index.view(-1, *([1] * (src.dim() - 1))).expand_as(src)


def scatter_sum(src: torch.Tensor, index: torch.Tensor, dim_size: int) -> torch.Tensor:
    """out[m] = sum of src[n] with index[n] == m."""
    if _narrow(src):
        return _padded(scatter_sum, src, index, dim_size)
    out = src.new_zeros((dim_size, *src.shape[1:]))
    return out.index_add_(0, index, src)


def scatter_count(index: torch.Tensor, dim_size: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Number of elements per segment, [M]."""
    return torch.zeros(dim_size, dtype=dtype, device=index.device).index_add_(
        0, index, torch.ones(index.shape[0], dtype=dtype, device=index.device))


def scatter_mean(src: torch.Tensor, index: torch.Tensor, dim_size: int) -> torch.Tensor:
    """out[m] = mean of src[n] with index[n] == m (0 for empty segments)."""
    total = scatter_sum(src, index, dim_size)
    count = scatter_count(index, dim_size, src.dtype).clamp_min(1)
    return total / count.view(-1, *([1] * (src.dim() - 1)))


def scatter_max(src: torch.Tensor, index: torch.Tensor, dim_size: int) -> torch.Tensor:
    """out[m] = elementwise max of src[n] with index[n] == m (0 for empty segments).

    Values only: OccRWKV uses ``torch_scatter.scatter_max(...)[0]``.
    """
    if _narrow(src):
        return _padded(scatter_max, src, index, dim_size)
    out = src.new_zeros((dim_size, *src.shape[1:]))
    return out.scatter_reduce(0, _expand_index(index, src), src, reduce="amax", include_self=False)


def unique_voxels(coords: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unique rows of integer voxel coordinates [N, D] (e.g. (b, x, y, z)), non-negative.

    Returns (unique [M, D] sorted lexicographically, inverse [N] with unique[inverse] == coords),
    the same as ``torch.unique(coords, dim=0, return_inverse=True)``.  Each row is packed into one
    int64 key (mixed radix from the column maxima) and a 1-D unique is taken: the 1-D sort is
    several times faster on the CPU than unique(dim=0)'s lexicographic row sort.  Falls back to
    unique(dim=0) when the key would not fit in 63 bits.
    """
    if coords.dim() != 2:
        raise ValueError(f"coords must be [N, D], got {tuple(coords.shape)}")
    coords = coords.long()
    if coords.shape[0] == 0:
        return coords.clone(), torch.zeros(0, dtype=torch.long, device=coords.device)
    if bool((coords < 0).any()):
        raise ValueError("unique_voxels needs non-negative coordinates")
    radix = coords.amax(dim=0) + 1                     # [D]
    if float(torch.log2(radix.double()).sum()) > 62:
        return torch.unique(coords, dim=0, return_inverse=True)
    mult = torch.ones_like(radix)
    mult[:-1] = torch.flip(torch.cumprod(torch.flip(radix[1:], (0,)), 0), (0,))
    keys = (coords * mult).sum(dim=1)
    ukeys, inverse = torch.unique(keys, sorted=True, return_inverse=True)
    unique = (ukeys[:, None] // mult) % radix
    return unique, inverse
