"""Voxel grid geometry shared by the voxelizer, the mapper, the dataset and perception.

A `GridSpec` is a box in its own *grid frame*, cut into cubic voxels; array order is
[x][y][z] (C order, z fastest), as in SemanticKITTI. A grid is placed in the world by a
pose (x, y, z, yaw): the grid frame is gravity-aligned (no roll or pitch), turned by yaw
about world z and translated to (x, y, z).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    lims: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    voxel_m: float

    @property
    def dims(self) -> tuple[int, int, int]:
        return tuple(int(round((hi - lo) / self.voxel_m)) for lo, hi in self.lims)  # type: ignore[return-value]

    @property
    def origin(self) -> np.ndarray:
        """Grid-frame coordinates of the min corner of voxel (0, 0, 0)."""
        return np.array([lo for lo, _ in self.lims], dtype=np.float64)

    def centers(self) -> np.ndarray:
        """[X, Y, Z, 3] grid-frame voxel centres."""
        axes = [self.origin[a] + (np.arange(n) + 0.5) * self.voxel_m for a, n in enumerate(self.dims)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def index(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integer indices [N, 3] of grid-frame points and a mask of those inside."""
        idx = np.floor((np.asarray(xyz)[:, :3] - self.origin) / self.voxel_m).astype(np.int64)
        inside = np.ones(len(idx), dtype=bool)
        for a, n in enumerate(self.dims):  # column by column: np.all over a length-3 axis is slow
            c = idx[:, a]
            inside &= c >= 0
            inside &= c < n
        return idx, inside


# The simulator's local grid (the `nav` model config): ahead of the robot, 25.6 x 25.6 x
# 3.2 m at 0.2 m. The grid frame is the robot's *footprint frame*: gravity-aligned,
# x along the heading, origin on the ground below the sensor. z starts at -0.1 m so that
# the ground surface (z = 0) lies in the middle of layer 0.
NAV_GRID = GridSpec(lims=((0.0, 25.6), (-12.8, 12.8), (-0.1, 3.1)), voxel_m=0.2)
# SemanticKITTI's grid, in the velodyne frame.
KITTI_GRID = GridSpec(lims=((0.0, 51.2), (-25.6, 25.6), (-2.0, 4.4)), voxel_m=0.2)


def pose_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """4x4 world <- frame transform of a gravity-aligned frame."""
    c, s = math.cos(yaw), math.sin(yaw)   # libm, not numpy's SIMD: see occnav.rays
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=np.float64)


def transform_points(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    from occnav.rays import rotate_rows

    return rotate_rows(np.asarray(xyz, dtype=np.float64)[:, :3], T) + T[:3, 3]
