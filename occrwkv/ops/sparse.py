"""Pure-PyTorch submanifold sparse 3D convolution (spconv's SubMConv3d, bias-free by default).

Why: spconv's CPU build cannot train (its backward calls CUDA even for CPU tensors), and
OccRWKV's semantic branch needs trainable submanifold convolutions on the CPU.

Semantics: a :class:`SparseTensor` holds features [N, C] at unique active sites
coords [N, 4] = (b, x, y, z) of a grid (X, Y, Z).  ``SubMConv3d`` computes, at every active
site p and only there::

    out[p] = sum_{d in kernel} W[:, :, d] @ in[p + d - centre]      (inactive neighbours = 0)

i.e. exactly ``F.conv3d(dense, W, padding=k//2)`` read at the active sites, with ``W`` in
``nn.Conv3d``'s layout [out, in, k, k, k] over the dense [B, C, X, Y, Z] grid.

Rulebook: coords are packed into int64 keys ((b*X + x)*Y + y)*Z + z of the grid padded by k//2;
the shifted keys of all k^3 offsets are located in one vectorised lookup (a dense key table,
or ``torch.searchsorted`` for very large grids); out-of-grid shifts find nothing.  The result,
a neighbour table [N, k^3] (N = "no neighbour"; per-offset (in, out) index pairs derived on
demand), is cached in ``SparseTensor.indice_dict`` under (indice_key, k);
:meth:`SparseTensor.replace_feature` shares the dict, so every conv on the same voxel set
(spconv's ``indice_key`` convention) reuses one rulebook.

Compute, chosen per call by memory (``IM2COL_BYTES``):
* im2col: gather a zero-padded [N, k^3 * C_in] matrix from the neighbour table and do one GEMM
  (fastest on the CPU); without autograd, a block of rows at a time into reused buffers;
* per offset: gather the pairs' inputs, one [n_d, C_in] @ [C_in, C_out] product per offset,
  ``index_add_`` into the output (memory O(N * C), a Python loop over the 27 offsets only).
Both are plain autograd ops, so gradients w.r.t. features and weights are exact.

BatchNorm over active sites only is ``nn.BatchNorm1d`` on ``st.features``.

Backend (``OCCRWKV_SPARSE_BACKEND`` or :func:`sparse_backend`): ``auto`` (the default) hands the
k > 1 convolutions of CUDA tensors to spconv's ``SubMConv3d`` when spconv is installed (its
CUDA kernels train and are faster than the gather + GEMM above) and keeps this module's own on the
CPU, so CPU results never depend on what is installed; ``torch`` never uses spconv; ``spconv``
always does (on the CPU only forward: for checking that both compute the same convolution).
The weights stay this module's ([out, in, k, k, k]); spconv gets them as [out, k, k, k, in] per
call, so checkpoints are the same whichever backend ran.
"""

from __future__ import annotations

import functools
import math
import os
from contextlib import contextmanager
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["SparseTensor", "Rulebook", "build_rulebook", "SubMConv3d", "IM2COL_BYTES", "DENSE_TABLE_ENTRIES",
           "CHUNK_BYTES", "BACKENDS", "sparse_backend", "spconv_available"]

BACKENDS = ("auto", "torch", "spconv")
BACKEND_ENV = "OCCRWKV_SPARSE_BACKEND"
_backend: str | None = None   # None: the environment's (read on first use), else set by sparse_backend


def _current_backend() -> str:
    name = _backend if _backend is not None else os.environ.get(BACKEND_ENV, "auto")
    if name not in BACKENDS:
        raise ValueError(f"{BACKEND_ENV}={name!r}: must be one of {', '.join(BACKENDS)}")
    return name


@contextmanager
def sparse_backend(name: str):
    """Run the block with the given backend (see the module doc), then restore the previous one."""
    global _backend
    if name not in BACKENDS:
        raise ValueError(f"sparse backend {name!r}: must be one of {', '.join(BACKENDS)}")
    previous, _backend = _backend, name
    try:
        yield
    finally:
        _backend = previous


@functools.cache
def _spconv():
    """spconv.pytorch, or None when it is not installed (imported once, only when asked)."""
    try:
        import spconv.pytorch as spt
    except ImportError:
        return None
    return spt


def spconv_available(cuda: bool = False) -> bool:
    """spconv is installed (`cuda`: and built with CUDA; PyPI's plain `spconv` is CPU-only,
    `spconv-cu12x` and the like are not)."""
    if _spconv() is None:
        return False
    if not cuda:
        return True
    from spconv.cppconstants import CPU_ONLY_BUILD

    return not CPU_ONLY_BUILD


def _wants_spconv(feats: torch.Tensor) -> bool:
    name = _current_backend()
    if name == "torch" or (name == "auto" and not feats.is_cuda):
        return False
    if spconv_available(cuda=feats.is_cuda):
        return True
    if name == "auto":
        return False
    what = "not installed" if _spconv() is None else "a CPU-only build, and these tensors are on CUDA"
    raise RuntimeError(f"sparse backend 'spconv' was asked for ({BACKEND_ENV} or sparse_backend), but spconv "
                       f"is {what} (pip install spconv for the CPU, spconv-cu12x or the like for CUDA)")

# Largest im2col matrix (bytes) before falling back to the per-offset loop.
IM2COL_BYTES = 256 * 2**20


# Largest dense lookup table (entries, B*X*Y*Z) for the rulebook before sorted-key search.
DENSE_TABLE_ENTRIES = 2**26


@dataclass(frozen=True)
class Rulebook:
    """Neighbour table [N, K] (value N = no neighbour; column order = kernel order of a
    Conv3d weight, flattened (dx, dy, dz) row-major); `pairs` (per-offset (in_idx, out_idx))
    are derived from it on first use, since only the per-offset compute path needs them."""

    kernel_size: int
    neighbours: torch.Tensor

    @functools.cached_property
    def pairs(self) -> tuple[tuple[torch.Tensor, torch.Tensor], ...]:
        N = self.neighbours.shape[0]
        out = []
        for j in range(self.neighbours.shape[1]):
            dst = torch.nonzero(self.neighbours[:, j] < N).squeeze(1)
            out.append((self.neighbours[dst, j], dst))
        return tuple(out)


class SparseTensor:
    """Features at active voxels: ``features`` [N, C], ``coords`` [N, 4] long (b, x, y, z),
    unique rows, ``spatial_shape`` (X, Y, Z), ``batch_size``."""

    def __init__(self, features: torch.Tensor, coords: torch.Tensor, spatial_shape, batch_size: int,
                 indice_dict: dict | None = None):
        if features.dim() != 2 or coords.dim() != 2 or coords.shape[1] != 4 or coords.shape[0] != features.shape[0]:
            raise ValueError(f"need features [N,C] and coords [N,4], got {tuple(features.shape)}, {tuple(coords.shape)}")
        self.features = features
        self.coords = coords.long()
        self.spatial_shape = tuple(int(s) for s in spatial_shape)
        self.batch_size = int(batch_size)
        self.indice_dict = {} if indice_dict is None else indice_dict

    def replace_feature(self, features: torch.Tensor) -> "SparseTensor":
        """Same voxel set (and rulebook cache), new features."""
        return SparseTensor(features, self.coords, self.spatial_shape, self.batch_size, self.indice_dict)

    @property
    def num_active(self) -> int:
        return self.coords.shape[0]

    def dense(self) -> torch.Tensor:
        """[B, C, X, Y, Z], zeros at inactive sites (differentiable w.r.t. features)."""
        X, Y, Z = self.spatial_shape
        C = self.features.shape[1]
        out = self.features.new_zeros((self.batch_size, X, Y, Z, C))
        b, x, y, z = self.coords.unbind(1)
        out = out.index_put((b, x, y, z), self.features)
        return out.permute(0, 4, 1, 2, 3).contiguous()

    def rulebook(self, kernel_size: int, indice_key: str | None = None) -> Rulebook:
        key = (indice_key, kernel_size)
        rb = self.indice_dict.get(key)
        if rb is None:
            rb = build_rulebook(self.coords, self.spatial_shape, kernel_size)
            self.indice_dict[key] = rb
        return rb


def _encode(b, x, y, z, shape) -> torch.Tensor:
    X, Y, Z = shape
    return ((b * X + x) * Y + y) * Z + z


def build_rulebook(coords: torch.Tensor, spatial_shape, kernel_size: int) -> Rulebook:
    """Neighbour table for a submanifold conv of odd ``kernel_size`` (see module doc).

    Keys live in the grid padded by k//2 on every side, so each offset is one scalar added to
    the keys and an out-of-grid neighbour is simply a padding cell that holds no voxel. The
    shifted keys [N, k^3] are looked up in a dense key -> row table when it is small enough
    (<= DENSE_TABLE_ENTRIES), else by ``searchsorted`` in the sorted keys (same result)."""
    if kernel_size % 2 != 1:
        raise ValueError(f"submanifold conv needs an odd kernel size, got {kernel_size}")
    coords = coords.long()
    N = coords.shape[0]
    dev = coords.device
    K = kernel_size ** 3
    if N == 0:
        return Rulebook(kernel_size, torch.zeros((0, K), dtype=torch.long, device=dev))
    r = kernel_size // 2
    X, Y, Z = (int(s) + 2 * r for s in spatial_shape)
    keys = _encode(coords[:, 0], coords[:, 1] + r, coords[:, 2] + r, coords[:, 3] + r, (X, Y, Z))
    d = torch.arange(-r, r + 1, device=dev)
    offs = torch.cartesian_prod(d, d, d)                        # [K, 3], (dx, dy, dz) row-major
    nkeys = keys[:, None] + (offs[:, 0] * (Y * Z) + offs[:, 1] * Z + offs[:, 2])[None]   # [N, K]
    total = (int(coords[:, 0].max()) + 1) * X * Y * Z
    if total <= DENSE_TABLE_ENTRIES:
        table = torch.full((total,), N, dtype=torch.long, device=dev)
        table[keys] = torch.arange(N, device=dev)
        src = table[nkeys]
    else:
        sorted_keys, order = torch.sort(keys)
        pos = torch.searchsorted(sorted_keys, nkeys).clamp_max(N - 1)
        src = torch.where(sorted_keys[pos] == nkeys, order[pos], torch.full_like(pos, N))
    return Rulebook(kernel_size, src)


# Bytes of one chunk's im2col rows in the no-grad path (a few MB: stays in L2/L3 and the
# buffer is reused, where the whole matrix, 80+ MB for the paper grid, is page-faulted afresh).
CHUNK_BYTES = 8 * 2**20


def _im2col_chunked(padded: torch.Tensor, neighbours: torch.Tensor, wmat: torch.Tensor) -> torch.Tensor:
    """cols @ wmat (cols = padded[neighbours] flattened per row) a block of rows at a time,
    into preallocated buffers (no autograd). Each output row is the same GEMM row as with
    the whole matrix."""
    N, K = neighbours.shape
    C = padded.shape[1]
    rows = max(64, min(N, CHUNK_BYTES // max(1, K * C * padded.element_size())))
    flat = neighbours.reshape(-1)
    out = padded.new_empty((N, wmat.shape[1]))
    buf = padded.new_empty((rows * K, C))
    for s in range(0, N, rows):
        e = min(N, s + rows)
        cols = torch.index_select(padded, 0, flat[s * K:e * K], out=buf[:(e - s) * K])
        torch.mm(cols.view(e - s, K * C), wmat, out=out[s:e])
    return out


class SubMConv3d(nn.Module):
    """Submanifold 3D convolution on a :class:`SparseTensor` (spconv.SubMConv3d semantics).

    Weight layout is nn.Conv3d's [out, in, k, k, k]; init is Conv3d's default.  Returns a
    SparseTensor on the same voxel set.  ``mode``: 'auto' (im2col when it fits IM2COL_BYTES),
    'im2col' or 'offsets'.
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3, bias: bool = False,
                 indice_key: str | None = None, mode: str = "auto"):
        super().__init__()
        if mode not in ("auto", "im2col", "offsets"):
            raise ValueError(f"mode must be auto, im2col or offsets, got {mode!r}")
        self.in_channels, self.out_channels, self.kernel_size = in_channels, out_channels, kernel_size
        self.indice_key, self.mode = indice_key, mode
        k = kernel_size
        self.weight = nn.Parameter(torch.empty(out_channels, in_channels, k, k, k))
        self.bias = nn.Parameter(torch.empty(out_channels)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # same as nn.Conv3d
        nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))
        if self.bias is not None:
            bound = 1 / math.sqrt(self.in_channels * self.kernel_size ** 3)
            nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, st: SparseTensor) -> SparseTensor:
        feats = st.features
        if feats.shape[1] != self.in_channels:
            raise ValueError(f"expected {self.in_channels} input channels, got {feats.shape[1]}")
        K = self.kernel_size ** 3
        w = self.weight.reshape(self.out_channels, self.in_channels, K)
        if self.kernel_size == 1:
            out = feats @ w[:, :, 0].t()
        elif _wants_spconv(feats):
            out = self._spconv_forward(st)
        else:
            rb = st.rulebook(self.kernel_size, self.indice_key)
            N = feats.shape[0]
            use_im2col = self.mode == "im2col" or (
                self.mode == "auto" and N * K * self.in_channels * feats.element_size() <= IM2COL_BYTES)
            if use_im2col:
                padded = torch.cat([feats, feats.new_zeros((1, feats.shape[1]))], dim=0)
                wmat = w.permute(2, 1, 0).reshape(K * self.in_channels, self.out_channels)
                if torch.is_grad_enabled() and (feats.requires_grad or self.weight.requires_grad):
                    # index_select on the flat table: ~3x faster than advanced indexing on the CPU
                    cols = padded.index_select(0, rb.neighbours.reshape(-1)).view(N, K * self.in_channels)
                    out = cols @ wmat
                else:
                    out = _im2col_chunked(padded, rb.neighbours, wmat)
            else:
                centre = K // 2
                out = feats @ w[:, :, centre].t()
                for j, (src, dst) in enumerate(rb.pairs):
                    if j == centre or src.numel() == 0:
                        continue
                    out = out.index_add(0, dst, feats[src] @ w[:, :, j].t())
        if self.bias is not None:
            out = out + self.bias
        return st.replace_feature(out)

    def _spconv_forward(self, st: SparseTensor) -> torch.Tensor:
        """[N, out] by spconv's SubMConv3d on the same sites, in the same order, with this
        module's weight (autograd reaches it through the permuted copy)."""
        spt = _spconv()
        conv = self.__dict__.get("_spconv_conv")   # not a submodule: the state dict stays ours
        if conv is None:
            conv = spt.SubMConv3d(self.in_channels, self.out_channels, self.kernel_size,
                                  padding=self.kernel_size // 2, bias=False, indice_key=self.indice_key)
            self.__dict__["_spconv_conv"] = conv
        # spconv's own rulebooks (keyed by indice_key, as ours) live beside ours, shared by
        # every SparseTensor on this voxel set
        cache = st.indice_dict.setdefault(("spconv",), {"pairs": {}, "indices": None})
        if cache["indices"] is None:
            cache["indices"] = st.coords.to(torch.int32).contiguous()
        x = spt.SparseConvTensor(st.features.contiguous(), cache["indices"], list(st.spatial_shape),
                                 st.batch_size, indice_dict=cache["pairs"])
        weight = self.weight.permute(0, 2, 3, 4, 1).contiguous()
        return torch.func.functional_call(conv, {"weight": weight}, (x,)).features

    def extra_repr(self) -> str:
        return (f"{self.in_channels}, {self.out_channels}, kernel_size={self.kernel_size}, "
                f"bias={self.bias is not None}, indice_key={self.indice_key!r}")


def dense_submconv_reference(st: SparseTensor, weight: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
    """Dense masked equivalent, [N, out]: conv3d of the zero-filled grid read at the active
    sites (for checks; O(B X Y Z) memory)."""
    k = weight.shape[-1]
    y = F.conv3d(st.dense(), weight, bias, padding=k // 2)
    b, x, yy, z = st.coords.unbind(1)
    return y.permute(0, 2, 3, 4, 1)[b, x, yy, z]
