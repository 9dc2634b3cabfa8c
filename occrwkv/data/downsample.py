"""Majority pooling of completion labels to 1/2, 1/4 and 1/8 resolution.

Rule (OccRWKV / LMSCNet): a block takes its most frequent label among 1..19 (ties: the
lowest id); with none, 0 (empty) if any voxel of the block is empty, else 255 (ignored).
Vectorised: the grid is reshaped into blocks and one bincount over (block, label) pairs
counts every block at once.
"""
from __future__ import annotations

import numpy as np

from .labels import IGNORE, NUM_CLASSES

_OTHER = NUM_CLASSES  # bin for 255 and any out-of-range id


def downsample_labels(label: np.ndarray, factor: int) -> np.ndarray:
    """uint8 [X, Y, Z] learning ids (255 ignored) -> uint8 [X/f, Y/f, Z/f]."""
    label = np.asarray(label)
    if factor == 1:
        return label.astype(np.uint8, copy=True)
    X, Y, Z = label.shape
    if X % factor or Y % factor or Z % factor:
        raise ValueError(f"grid {label.shape} is not divisible by {factor}")
    bx, by, bz = X // factor, Y // factor, Z // factor
    blocks = label.reshape(bx, factor, by, factor, bz, factor).transpose(0, 2, 4, 1, 3, 5)
    blocks = blocks.reshape(bx * by * bz, factor ** 3).astype(np.int64)
    blocks[(blocks < 0) | (blocks >= NUM_CLASSES)] = _OTHER
    n_bins = NUM_CLASSES + 1
    offsets = np.arange(len(blocks), dtype=np.int64)[:, None] * n_bins
    counts = np.bincount((blocks + offsets).ravel(), minlength=len(blocks) * n_bins).reshape(-1, n_bins)
    sem = counts[:, 1:NUM_CLASSES]
    out = np.where(sem.max(axis=1) > 0, sem.argmax(axis=1) + 1, np.where(counts[:, 0] > 0, 0, IGNORE))
    return out.astype(np.uint8).reshape(bx, by, bz)


def downsample_all(label: np.ndarray, factors=(2, 4, 8)) -> dict[str, np.ndarray]:
    """{"label_1_2": ..., "label_1_4": ..., "label_1_8": ...} pooled from full resolution."""
    return {f"label_1_{f}": downsample_labels(label, f) for f in factors}
