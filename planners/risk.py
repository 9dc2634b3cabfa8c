"""A price on driving where an obstacle is likely but unconfirmed.

A completion network's p(obstacle) below its fusion gate is too unsure to block the map (most of
those voxels are free), yet a route through many of them is likely to be cut when the scans get
there, and the robot then pays the detour it could have chosen at once. The caller turns such a
probability grid into a per-column extra cost (`drive_risk_field`, J per metre driven); the
planner adds `path_risk` to the energy when it ranks candidate paths (`planners.core`), and the
caller adds it when it weighs the path it tracks against a new one. The OMPL search does not see
it: its objective stays the energy model the result reports.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from planners.grid import reach_disk


def drive_risk_field(p: np.ndarray, origin_z: float, voxel_m: float, reach_m: float, height_m: float,
                     weight_j_per_m: float, ground_z: float = 0.0) -> np.ndarray:
    """float [X, Y]: `weight_j_per_m` x the largest p [X, Y, Z] over the voxels a driving body
    at a column's centre meets: layers intersecting [ground_z, ground_z + height_m], columns whose
    centre lies closer than `reach_m` (the inflation's reach, as `planners.grid` counts it)."""
    p = np.asarray(p, dtype=np.float32)
    X, Y, Z = p.shape
    k0 = max(int(math.floor((ground_z - origin_z) / voxel_m + 1e-9)), 0)
    k1 = min(int(math.floor((ground_z + height_m - origin_z) / voxel_m - 1e-6)), Z - 1)
    if k1 < k0 or not p[:, :, k0:k1 + 1].any():
        return np.zeros((X, Y), dtype=np.float32)
    col = p[:, :, k0:k1 + 1].max(axis=2)
    # a grey dilation by the disk: the same neighbourhood as the binary inflation of obstacles
    out = ndimage.maximum_filter(col, footprint=reach_disk(voxel_m, reach_m), mode="constant", cval=0.0)
    return (out * np.float32(weight_j_per_m)).astype(np.float32)


def path_risk(w: np.ndarray, field: np.ndarray | None, origin, voxel_m: float, ground_z: float = 0.0,
              snap_m: float = 0.02) -> float:
    """The extra cost of the driven parts of the polyline `w` [N, 3] on `field` (J): each
    segment with both ends on the ground, sampled every half voxel (midpoints of its pieces)."""
    if field is None or len(w) < 2 or not field.any():
        return 0.0
    w = np.asarray(w, dtype=np.float64)
    ground = w[:, 2] <= ground_z + snap_m
    X, Y = field.shape
    total = 0.0
    for a, b in zip(w[:-1][ground[:-1] & ground[1:]], w[1:][ground[:-1] & ground[1:]]):
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if length <= 0:
            continue
        n = max(int(math.ceil(length / (0.5 * voxel_m))), 1)
        t = (np.arange(n) + 0.5) / n
        xy = a[:2] + t[:, None] * (b[:2] - a[:2])
        idx = np.floor((xy - np.asarray(origin, dtype=np.float64)[:2]) / voxel_m).astype(np.int64)
        i, j = np.clip(idx[:, 0], 0, X - 1), np.clip(idx[:, 1], 0, Y - 1)
        total += float(field[i, j].sum()) * length / n
    return total
