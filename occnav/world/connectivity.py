"""Coarse 2.5D reachability between start and goal, for generators and tests.

A cell of the world grid (0.2 m) is *drivable* when no obstacle voxel below `DRIVE_CLEAR_M`
(0.5 m) lies within the robot radius (0.3 m) of it, and *flyable* when the tallest obstacle
within the robot radius leaves room under the ceiling: top + clearance 0.3 m + robot height
0.3 m <= 2.6 m. A cell is passable if either holds; the route search is a 4-connected flood fill
(scipy.ndimage.label). Obstacles are the labelled voxels above layer 0 (layer 0 holds the ground
and the ground-like patches, which never block). This is a feasibility check, not a planner:
it ignores take-off/landing space and the energy of a route.

The 2D column maths (`world_columns`, `disc_footprint`, `drivable_columns`, `top_within`,
`flyable`) is public: `occnav.dataset.routes` builds its route map on the same rules.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from occnav.world.spec import ROBOT_RADIUS_M, WorldSpec
from occnav.world.voxelize import world_grid

DRIVE_CLEAR_M = 0.5
FLY_CEILING_M = 2.6
FLY_CLEARANCE_M = 0.3
ROBOT_HEIGHT_M = 0.3


@dataclass(frozen=True)
class Columns:
    """The world grid's columns (world-aligned; cell (i, j) spans origin_xy + [i, i+1) * voxel_m)."""

    low: np.ndarray         # bool [X, Y]: an obstacle voxel whose lower face is below DRIVE_CLEAR_M
    top_m: np.ndarray       # float [X, Y]: highest obstacle surface in the column (0 where none)
    origin_xy: np.ndarray   # min corner of cell (0, 0)
    voxel_m: float


def world_columns(spec: WorldSpec, voxel_m: float = 0.2) -> Columns:
    """Obstacle columns of the world grid up to the fly ceiling (obstacles: labels above layer 0)."""
    labels, grid = world_grid(spec, voxel_m, ceiling_m=FLY_CEILING_M)
    v = grid.voxel_m
    occ = labels[:, :, 1:] > 0                    # layer 0 holds the ground and flat patches
    lower = grid.origin[2] + np.arange(1, grid.dims[2]) * v   # lower faces of layers 1..
    tops = np.where(occ, (lower + v)[None, None, :], 0.0).max(axis=2)
    low = occ[:, :, lower < DRIVE_CLEAR_M].any(axis=2)
    return Columns(low=low, top_m=tops, origin_xy=grid.origin[:2].copy(), voxel_m=v)


def disc_footprint(radius_m: float, voxel_m: float) -> np.ndarray:
    """bool [2r+1, 2r+1]: the cells whose centres lie within `radius_m` of the middle one."""
    r = int(np.ceil(radius_m / voxel_m - 1e-9))
    i = np.arange(-r, r + 1) * voxel_m
    return i[:, None] ** 2 + i[None, :] ** 2 <= radius_m ** 2 + 1e-9


def drivable_columns(low: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """bool [X, Y]: no low obstacle within the footprint."""
    return ~ndimage.binary_dilation(low, structure=footprint)


def top_within(top_m: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """float [X, Y]: the highest column top within the footprint (0 beyond the grid)."""
    return ndimage.maximum_filter(top_m, footprint=footprint, mode="constant", cval=0.0)


def flyable(top_m: np.ndarray) -> np.ndarray:
    """bool: a robot above obstacles `top_m` high keeps its clearance under the ceiling."""
    return top_m + FLY_CLEARANCE_M + ROBOT_HEIGHT_M <= FLY_CEILING_M + 1e-9


def passable_cells(spec: WorldSpec, voxel_m: float = 0.2) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """(drivable [X, Y] bool, passable [X, Y] bool, origin xy of cell (0, 0)'s min corner)."""
    cols = world_columns(spec, voxel_m)
    disc = disc_footprint(ROBOT_RADIUS_M, voxel_m)
    drivable = drivable_columns(cols.low, disc)
    fly = flyable(top_within(cols.top_m, disc))
    return drivable, drivable | fly, (cols.origin_xy[0], cols.origin_xy[1])


def _cell(xy, origin, voxel_m, shape) -> tuple[int, int]:
    i = int(np.clip(np.floor((xy[0] - origin[0]) / voxel_m), 0, shape[0] - 1))
    j = int(np.clip(np.floor((xy[1] - origin[1]) / voxel_m), 0, shape[1] - 1))
    return i, j


def route_exists(spec: WorldSpec, voxel_m: float = 0.2) -> bool:
    """Start and goal are drivable cells joined by passable (driving or flying) cells."""
    drivable, passable, origin = passable_cells(spec, voxel_m)
    s = _cell(spec.start, origin, voxel_m, drivable.shape)
    g = _cell(spec.goal, origin, voxel_m, drivable.shape)
    if not (drivable[s] and drivable[g]):
        return False
    comp, _ = ndimage.label(passable)
    return comp[s] == comp[g] != 0


def drive_route_exists(spec: WorldSpec, voxel_m: float = 0.2) -> bool:
    """Like `route_exists`, driving only (to tell worlds that force a flight)."""
    drivable, _, origin = passable_cells(spec, voxel_m)
    s = _cell(spec.start, origin, voxel_m, drivable.shape)
    g = _cell(spec.goal, origin, voxel_m, drivable.shape)
    comp, _ = ndimage.label(drivable)
    return bool(drivable[s] and comp[s] == comp[g])
