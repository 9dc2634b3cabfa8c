"""Inflated occupancy for the hybrid planner: a validity check is an array lookup.

The map holds obstacles only; the ground is the plane z = ground_z. The robot's body is
a vertical cylinder of radius r whose *bottom* is at the state's z and which occupies
[z, z + height].

Precomputed once per map (`InflatedGrid.build`):
- `blocked` = occupied voxels (plus unknown ones under the pessimistic policy).
- Horizontal inflation, per z layer: a voxel is inflated when a blocked voxel's centre
  lies within r + voxel (centre to centre) in the same layer (a dilation by that disk,
  as shifted ORs; `scipy.ndimage.distance_transform_edt` for large disks). The extra voxel covers the body
  being anywhere in its voxel and the obstacle filling its voxel: exact along the axes,
  at most (sqrt(2) - 1) x voxel optimistic along diagonals.
- Vertical extent: `air_ok[i, j, k]` is True when a body whose bottom lies anywhere in
  layer k fits, i.e. layers k .. k + ceil(height / voxel) are all free of inflation
  (conservative by up to one voxel). The ground column `ground_ok[i, j]` uses the exact
  layers that intersect [ground_z, ground_z + height]: the 2.5D ground layer.
- Outside the grid horizontally, below the ground, or above the ceiling: invalid. Above
  the top of the grid (body sticking out upwards) counts as free sky.

A position with z <= ground_z + `snap_m` is *on the ground* (drive mode) and is checked
against `ground_ok`; above that it is checked against `air_ok`. Segments are checked
by sampling at half a voxel (`segment_valid`), vectorised.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from planners.api import FREE, OCCUPIED, UNKNOWN, blocked_mask, check_unknown_policy

SNAP_M = 0.02  # heights up to this above the ground count as on the ground


MAX_DISK_OFFSETS = 400  # above this many disk offsets the distance transform is faster


def reach_disk(voxel_m: float, reach_m: float) -> np.ndarray:
    """bool [2k+1, 2k+1]: the cell offsets whose centre lies closer than `reach_m` to the middle
    cell's: the footprint of the inflation (and of anything priced or blocked with its reach)."""
    k = int(np.ceil(reach_m / voxel_m))
    o = np.arange(-k, k + 1) * voxel_m
    return np.hypot(o[:, None], o[None, :]) < reach_m - 1e-9


def _inflate_layers(blocked: np.ndarray, voxel_m: float, reach_m: float) -> np.ndarray:
    """Per z layer: voxels with a blocked voxel's centre closer than `reach_m` (centre to centre)."""
    if not blocked.any():
        return np.zeros_like(blocked)
    k = int(np.ceil(reach_m / voxel_m))
    disk = np.argwhere(reach_disk(voxel_m, reach_m))
    if len(disk) > MAX_DISK_OFFSETS:
        # Huge z spacing makes the 3D transform a per-layer 2D one; layers without any
        # blocked voxel get distances far beyond the threshold.
        dist = ndimage.distance_transform_edt(~blocked, sampling=(voxel_m, voxel_m, 1e6))
        return dist < reach_m - 1e-9
    # the same set as the distance transform's threshold, as an OR of shifted copies (a
    # dilation by the disk): ~30x faster for the robot's few-voxel radius
    X, Y, _ = blocked.shape
    pad = np.zeros((X + 2 * k, Y + 2 * k, blocked.shape[2]), dtype=bool)
    pad[k:k + X, k:k + Y] = blocked
    out = np.zeros_like(blocked)
    for dx, dy in disk:
        out |= pad[dx:dx + X, dy:dy + Y]
    return out


def landing_blocked(grid: np.ndarray, voxel_m: float, guard_m: float, unknown_policy: str = "optimistic",
                    seeds: np.ndarray | None = None) -> np.ndarray:
    """bool [X, Y, Z]: what a descent must keep clear of. The blocked voxels, and also every
    unknown voxel whose centre lies within `guard_m` (3D, centre to centre) of an occupied one:
    a column seen from afar or from above hides the far side and the top corners of what the
    scan hit (two landings hit such corners, 0.1 and 0.3 m beside a box the map held part of),
    and unlike a take-off, a landing moves the body into space the robot has never stood in.
    `seeds`: the occupied voxels to grow from instead of all of them (the observed ones: a
    network's scattered predictions would otherwise guard much of the unknown space)."""
    grid = np.asarray(grid)
    occ = grid == OCCUPIED if seeds is None else np.asarray(seeds, bool)
    out = blocked_mask(grid, unknown_policy)
    unknown = grid == UNKNOWN
    if not occ.any() or not unknown.any() or guard_m <= 0:
        return out
    k = int(np.floor(guard_m / voxel_m + 1e-9))
    o = np.arange(-k, k + 1)
    # a dilation by the ball as shifted ORs (the set of ndimage.binary_dilation, 3x faster on a
    # trial's 100 x 100 x 16 map: 19 offsets at 0.3 m)
    ball = [(a, b, c) for a in o for b in o for c in o if (a * a + b * b + c * c) * voxel_m ** 2 <= guard_m ** 2 + 1e-9]
    X, Y, Z = occ.shape
    pad = np.zeros((X + 2 * k, Y + 2 * k, Z + 2 * k), bool)
    pad[k:k + X, k:k + Y, k:k + Z] = occ
    near = np.zeros_like(occ)
    for a, b, c in ball:
        near |= pad[k + a:k + a + X, k + b:k + b + Y, k + c:k + c + Z]
    return out | (unknown & near)


@dataclass
class InflatedGrid:
    air_ok: np.ndarray        # bool [X, Y, Z]: a body with bottom in layer k fits
    ground_ok: np.ndarray     # bool [X, Y]: a body standing on the ground fits
    origin: np.ndarray        # [3] world min corner of voxel (0, 0, 0)
    voxel_m: float
    ground_z: float
    ceiling_z: float          # highest allowed bottom-of-body z
    lo: np.ndarray            # [3] lower bounds of valid positions (x, y, ground_z)
    hi: np.ndarray            # [3] upper bounds (x, y, ceiling_z)
    snap_m: float = SNAP_M

    @classmethod
    def build(cls, grid: np.ndarray, origin, voxel_m: float, robot_radius_m: float,
              robot_height_m: float, unknown_policy: str = "optimistic", ground_z: float = 0.0,
              ceiling_m: float | None = None) -> "InflatedGrid":
        check_unknown_policy(unknown_policy)
        blocked = blocked_mask(np.asarray(grid), unknown_policy)
        return cls.from_blocked(blocked, origin, voxel_m, robot_radius_m, robot_height_m, ground_z, ceiling_m)

    @classmethod
    def from_blocked(cls, blocked: np.ndarray, origin, voxel_m: float, robot_radius_m: float,
                     robot_height_m: float, ground_z: float = 0.0, ceiling_m: float | None = None) -> "InflatedGrid":
        """`build` from the bool [X, Y, Z] mask of voxels the body must keep clear of."""
        origin = np.asarray(origin, dtype=np.float64)
        X, Y, Z = blocked.shape
        inflated = _inflate_layers(blocked, voxel_m, robot_radius_m + voxel_m)
        n_up = int(np.ceil(robot_height_m / voxel_m - 1e-9))
        # any inflation in layers k..k+n_up, via a cumulative sum along z (sky above is free)
        padded = np.concatenate([inflated, np.zeros((X, Y, n_up + 1), bool)], axis=2)
        csum = np.concatenate([np.zeros((X, Y, 1), np.int32), np.cumsum(padded, axis=2, dtype=np.int32)], axis=2)
        air_ok = (csum[:, :, n_up + 1:n_up + 1 + Z] - csum[:, :, :Z]) == 0
        k0 = int(np.floor((ground_z - origin[2]) / voxel_m + 1e-9))
        k1 = int(np.floor((ground_z + robot_height_m - origin[2]) / voxel_m - 1e-6))
        k0, k1 = max(k0, 0), min(k1, Z - 1)
        ground_ok = ~inflated[:, :, k0:k1 + 1].any(axis=2) if k1 >= k0 else np.ones((X, Y), bool)
        top = origin[2] + Z * voxel_m
        ceiling_z = float(top - robot_height_m if ceiling_m is None else min(ceiling_m, top))
        lo = np.array([origin[0], origin[1], ground_z])
        hi = np.array([origin[0] + X * voxel_m, origin[1] + Y * voxel_m, ceiling_z])
        return cls(air_ok=air_ok, ground_ok=ground_ok, origin=origin, voxel_m=float(voxel_m),
                   ground_z=float(ground_z), ceiling_z=ceiling_z, lo=lo, hi=hi)

    @classmethod
    def from_request(cls, req) -> "InflatedGrid":
        return cls.build(req.grid, req.origin, req.voxel_m, req.robot_radius_m, req.robot_height_m,
                         req.unknown_policy, req.ground_z, req.ceiling_m)

    @classmethod
    def for_landings(cls, req) -> "InflatedGrid":
        """The map a descent is checked on (`PlanRequest.landing_guard_m`): `landing_blocked`."""
        blocked = landing_blocked(req.grid, req.voxel_m, req.landing_guard_m, req.unknown_policy, req.landing_seeds)
        return cls.from_blocked(blocked, req.origin, req.voxel_m, req.robot_radius_m, req.robot_height_m,
                                req.ground_z, req.ceiling_m)

    @classmethod
    def for_observed_landings(cls, req) -> "InflatedGrid":
        """The map that prefers descents through observed space (`PlanRequest.landing_observed`):
        every unknown voxel blocks, except those `PlanRequest.landing_clear` vouches for, and the
        guard's voxels block even then: a network's word beside an observed obstacle is the least
        sure it gives (95 % right 1-2 voxels out), and the guard is there for corners no ray saw.
        Without the word this map is stricter than the guarded one already."""
        if req.landing_clear is None:
            return cls.build(req.grid, req.origin, req.voxel_m, req.robot_radius_m, req.robot_height_m,
                             "pessimistic", req.ground_z, req.ceiling_m)
        grid = np.asarray(req.grid)
        vouched = np.where((grid == UNKNOWN) & req.landing_clear, np.int8(FREE), grid)
        blocked = blocked_mask(vouched, "pessimistic") | landing_blocked(
            grid, req.voxel_m, req.landing_guard_m, req.unknown_policy, req.landing_seeds)
        return cls.from_blocked(blocked, req.origin, req.voxel_m, req.robot_radius_m, req.robot_height_m,
                                req.ground_z, req.ceiling_m)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.air_ok.shape

    def on_ground(self, z) -> np.ndarray:
        return np.asarray(z) <= self.ground_z + self.snap_m

    def is_valid(self, points: np.ndarray) -> np.ndarray:
        """bool [N] for world positions [N, 3] (bottom centre of the body)."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        inside = np.all((p >= self.lo - 1e-9) & (p <= self.hi + 1e-9), axis=1)
        X, Y, Z = self.shape
        idx = np.floor((p - self.origin) / self.voxel_m).astype(np.int64)
        i = np.clip(idx[:, 0], 0, X - 1)
        j = np.clip(idx[:, 1], 0, Y - 1)
        k = np.clip(idx[:, 2], 0, Z - 1)
        ground = self.on_ground(p[:, 2])
        ok = np.where(ground, self.ground_ok[i, j], self.air_ok[i, j, k])
        return ok & inside

    def segment_points(self, a, b) -> np.ndarray:
        """Points along a->b every half voxel, end points included."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        n = int(np.ceil(np.linalg.norm(b - a) / (0.5 * self.voxel_m))) + 1
        t = np.linspace(0.0, 1.0, max(n, 2))[:, None]
        return a + t * (b - a)

    def ground_component(self, xy) -> np.ndarray:
        """int [M]: 8-connected component of `ground_ok` under each (x, y) (0: blocked),
        labelled once per grid (half-voxel samples move at most one cell per axis)."""
        if not hasattr(self, "_components"):
            self._components = ndimage.label(self.ground_ok, structure=np.ones((3, 3), bool))[0]
        X, Y, _ = self.shape
        idx = np.floor((np.atleast_2d(np.asarray(xy, float))[:, :2] - self.origin[:2]) / self.voxel_m).astype(int)
        return self._components[np.clip(idx[:, 0], 0, X - 1), np.clip(idx[:, 1], 0, Y - 1)]

    def same_ground_component(self, a, b) -> bool:
        """Can a driving path join a and b at all? A cheap necessary condition that lets the
        planner skip hopeless ground searches."""
        la, lb = self.ground_component(np.array([a[:2], b[:2]], float))
        return bool(la != 0 and la == lb)

    def _flat(self):
        # bytes copies and plain-float constants for scalar lookups: pure-Python indexing
        # beats numpy on the few dozen points of one segment
        if not hasattr(self, "_flat_cache"):
            X, Y, Z = self.shape
            self._flat_cache = (self.air_ok.ravel().tobytes(), self.ground_ok.ravel().tobytes(), X, Y, Z,
                                *(float(v) for v in self.origin), *(float(v) - 1e-9 for v in self.lo),
                                *(float(v) + 1e-9 for v in self.hi), 1.0 / self.voxel_m,
                                self.ground_z + self.snap_m, 0.5 * self.voxel_m)
        return self._flat_cache

    def segment_valid(self, a, b) -> bool:
        """`is_valid` on every point of `segment_points(a, b)`, same floor/clip/bounds rules.
        Every 8th point first (an obstacle is found after a few lookups), then all of them."""
        air, ground, X, Y, Z, ox, oy, oz, lx, ly, lz, hx, hy, hz, inv, snap, half = self._flat()
        a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
        dx, dy, dz = float(b[0]) - a0, float(b[1]) - a1, float(b[2]) - a2
        n = max(int(math.ceil(math.sqrt(dx * dx + dy * dy + dz * dz) / half)), 1)
        inv_n = 1.0 / n
        for order in (range(n, -1, -8), range(n + 1)):
            for s in order:
                t = s * inv_n if s < n else 1.0
                x, y, z = a0 + t * dx, a1 + t * dy, a2 + t * dz
                if not (lx <= x <= hx and ly <= y <= hy and lz <= z <= hz):
                    return False
                i = int((x - ox) * inv)    # x >= ox - 1e-9: truncation is the clipped floor
                j = int((y - oy) * inv)
                if i >= X:
                    i = X - 1
                if j >= Y:
                    j = Y - 1
                if z <= snap:
                    if not ground[i * Y + j]:
                        return False
                else:
                    k = int((z - oz) * inv)
                    if not air[(i * Y + j) * Z + (0 if k < 0 else k if k < Z else Z - 1)]:
                        return False
        return True

    def path_valid(self, waypoints: np.ndarray) -> np.ndarray:
        """bool [N - 1]: validity of each segment of a polyline."""
        w = np.asarray(waypoints, dtype=np.float64)
        return np.array([self.segment_valid(w[i], w[i + 1]) for i in range(len(w) - 1)], dtype=bool)
