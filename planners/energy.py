"""The energy model shared by the search objective, post-processing and the result.

A segment a -> b of a *real* path (z >= ground_z) is classified by its end points:
- both on the ground: drive, `drive_j_per_m` x horizontal length;
- ground -> air: take-off, `takeoff_j` + flight of the segment;
- air -> ground: land, `landing_j` + flight of the segment;
- both in the air: fly, `fly_j_per_m` x 3D length + `climb_j_per_m` x ascent.

The OMPL search runs in a *warped* space whose z extends below the ground (see
`planners.search`); `warped_motion_cost` integrates the same model over a warped segment
(the part below the ground is driven, the rest flown, a crossing costs a take-off or a
landing), so what the planner optimises is exactly what the result reports.
"""
from __future__ import annotations

import math

import numpy as np

from planners.api import ModeCosts


def segment_mode(za: float, zb: float, ground_z: float, snap_m: float) -> str:
    ga, gb = za <= ground_z + snap_m, zb <= ground_z + snap_m
    if ga and gb:
        return "drive"
    if ga:
        return "takeoff"
    if gb:
        return "land"
    return "fly"


def segment_energy(a, b, mode: str, c: ModeCosts) -> float:
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    if mode == "drive":
        return c.drive_j_per_m * math.hypot(dx, dy)
    e = c.fly_j_per_m * math.sqrt(dx * dx + dy * dy + dz * dz) + c.climb_j_per_m * max(dz, 0.0)
    if mode == "takeoff":
        e += c.takeoff_j
    elif mode == "land":
        e += c.landing_j
    return e


def path_modes(w: np.ndarray, ground_z: float, snap_m: float) -> list[str]:
    return [segment_mode(w[i, 2], w[i + 1, 2], ground_z, snap_m) for i in range(len(w) - 1)]


def path_energy(w: np.ndarray, c: ModeCosts, ground_z: float, snap_m: float) -> float:
    return float(sum(segment_energy(w[i], w[i + 1], m, c)
                     for i, m in enumerate(path_modes(w, ground_z, snap_m))))


def warped_motion_cost(x1, y1, z1, x2, y2, z2, g, drive, fly, climb, takeoff, landing) -> float:
    """Energy of a warped segment; z <= g is on the ground (plain floats: called ~1e5/s)."""
    dxy = math.hypot(x2 - x1, y2 - y1)
    if z1 <= g and z2 <= g:
        return drive * dxy
    if z1 > g and z2 > g:
        dz = z2 - z1
        return fly * math.sqrt(dxy * dxy + dz * dz) + (climb * dz if dz > 0 else 0.0)
    if z1 <= g:  # take-off part way along
        f = (g - z1) / (z2 - z1)
        h = dxy * (1.0 - f)
        up = z2 - g
        return drive * dxy * f + takeoff + fly * math.sqrt(h * h + up * up) + climb * up
    f = (z1 - g) / (z1 - z2)  # air fraction, then land
    h = dxy * f
    down = z1 - g
    return fly * math.sqrt(h * h + down * down) + landing + drive * dxy * (1.0 - f)
