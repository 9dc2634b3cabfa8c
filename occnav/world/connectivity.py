"""Coarse 2.5D reachability between start and goal, for generators and tests.

A cell of the world grid (0.2 m) is *drivable* when no obstacle voxel below `DRIVE_CLEAR_M`
(0.5 m) lies within the robot radius (0.3 m) of it, and *flyable* when the tallest obstacle
within the robot radius leaves room under the ceiling: top + clearance 0.3 m + robot height
0.3 m <= 2.6 m. A cell is passable if either holds; the route search is a 4-connected flood fill
(scipy.ndimage.label). Obstacles are the labelled voxels above layer 0 (layer 0 holds the ground
and the ground-like patches, which never block). This is a feasibility check, not a planner:
it ignores take-off/landing space and the energy of a route.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from occnav.world.spec import ROBOT_RADIUS_M, WorldSpec
from occnav.world.voxelize import world_grid

DRIVE_CLEAR_M = 0.5
FLY_CEILING_M = 2.6
FLY_CLEARANCE_M = 0.3
ROBOT_HEIGHT_M = 0.3


def _disc(radius_m: float, voxel_m: float) -> np.ndarray:
    r = int(np.ceil(radius_m / voxel_m - 1e-9))
    i = np.arange(-r, r + 1) * voxel_m
    return i[:, None] ** 2 + i[None, :] ** 2 <= radius_m ** 2 + 1e-9


def passable_cells(spec: WorldSpec, voxel_m: float = 0.2) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """(drivable [X, Y] bool, passable [X, Y] bool, origin xy of cell (0, 0)'s min corner)."""
    labels, grid = world_grid(spec, voxel_m, ceiling_m=FLY_CEILING_M)
    occ = labels[:, :, 1:] > 0
    lower = grid.origin[2] + (np.arange(1, grid.dims[2])) * voxel_m  # lower faces of layers 1..
    top = grid.origin[2] + (np.arange(1, grid.dims[2]) + 1) * voxel_m
    low = np.any(occ[:, :, lower < DRIVE_CLEAR_M], axis=2)
    col_top = np.where(occ, top[None, None, :], 0.0).max(axis=2)
    disc = _disc(ROBOT_RADIUS_M, voxel_m)
    drivable = ~ndimage.binary_dilation(low, structure=disc)
    near_top = ndimage.maximum_filter(col_top, footprint=disc, mode="constant", cval=0.0)
    flyable = near_top + FLY_CLEARANCE_M + ROBOT_HEIGHT_M <= FLY_CEILING_M + 1e-9
    return drivable, drivable | flyable, (grid.origin[0], grid.origin[1])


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
