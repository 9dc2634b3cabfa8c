"""Synthetic semantic-scene-completion data from the generated worlds (SemanticKITTI layout).

One sequence per world. The robot is placed at poses along feasible routes of the world
(driving, and flying for a fraction of the frames); each frame is one LiDAR scan and the
grids of the `nav` config (`occnav.grid.NAV_GRID`) at that pose:

- Grid frame = the robot's footprint frame: gravity-aligned (the robot never rolls or
  pitches, so neither does the grid), x along the heading, origin on the ground (z = 0)
  below the sensor, whatever the robot's altitude. The sensor sits at (0, 0, h) in it, with
  h = robot z (0 when driving, the altitude when flying) + the LiDAR's mount height; h is
  written per frame to `sensor_height.txt`, and `p_grid = p_velodyne + (0, 0, h)`.
- `velodyne/NNNNNN.bin`: the scan in the sensor frame (x, y, z, intensity float32). By
  default only the half revolution facing the grid (azimuth within +-90 deg, sensor x >= 0)
  is cast: the grid lies ahead of the sensor, so the other half never reaches it and every
  loader crops it away; `full_scan` casts all 360 deg.
- `labels/NNNNNN.label`: uint32 raw SemanticKITTI id of each point's hit (instance 0).
- `voxels/NNNNNN.bin`: input occupancy, the voxels that hold at least one point of this
  single scan (as SemanticKITTI's `.bin`).
- `voxels/NNNNNN.label`: ground truth, uint16 raw ids, from the world spec by the exact
  voxelizer (`occnav.world.voxelize`: a voxel takes an object's class when its centre is
  inside it; where none is, the class of any of its 2x2x2 sub-voxel centres inside one, so
  that thin fences and poles are not lost; see `solid_labels`). SOLID occupancy: the whole
  volume of every object is labelled, hidden interior included, because the planner must
  avoid the whole volume, not a shell. The voxels of this scan's hits still empty after that
  (a surface grazing a voxel) get the hit's class, so every input voxel is occupied in the
  ground truth.
- `voxels/NNNNNN.invalid`: what no evaluation should count: voxels whose centre lies
  outside the world's bounds (beyond them the world is undefined: no objects were placed
  there). The nav grid has no layer below the ground (layer 0 holds the ground surface),
  so nothing else is invalid.
- `voxels/NNNNNN.occluded`: voxels not seen from this scan: neither crossed by a ray
  (sampled at half-voxel steps from the sensor up to its hit, or to max range for rays
  without a return) nor holding a hit. Informational, as in SemanticKITTI.
- `poses.txt`: world <- sensor pose per frame (3x4 row-major, absolute world frame, not
  relative to the first frame as KITTI's). `calib.txt`: `Tr` = identity (the "camera" is
  the LiDAR) and P0..P3 = [I | 0] placeholders so that KITTI tools parse the file.

`DIR/splits.yaml` holds the sequences of each split: train and val worlds come from the
training families with disjoint seed ranges (val seeds are never used in training), test
worlds from a family withheld from training entirely (zero-shot; default `corridor`: every
class it uses (building, fence, other-vehicle, road) occurs in urban and wall-pillars, so the
test measures generalisation to an unseen layout rather than to unseen classes, which
withholding urban or forest would). Routes are shortest paths (Dijkstra) on the columns of
the world grid by `occnav.world.connectivity`'s drive/fly rules, not OMPL plans: exact,
deterministic and independent of a planner's time budget. `DIR/dataset.yaml`
records every generation parameter, so the same command (or `DatasetConfig`) regenerates
the same files byte for byte.
"""
from __future__ import annotations

import dataclasses
import multiprocessing as mp
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec
from occrwkv.data import io as kio
from occrwkv.data.labels import learning_to_raw

SPLITS = ("train", "val", "test")
# World seeds: seed * SEED_STRIDE + SPLIT_OFFSET[split] + index, so the three splits use
# disjoint seed ranges for any seed and any count below SPLIT_SPAN.
SEED_STRIDE = 1_000_000
SPLIT_SPAN = 300_000
SPLIT_OFFSET = {"train": 0, "val": SPLIT_SPAN, "test": 2 * SPLIT_SPAN}
DEFAULT_TEST_FAMILY = "corridor"
LIDAR_PRESETS = ("vlp16", "hdl64")


@dataclass(frozen=True)
class DatasetConfig:
    """Everything that determines a generated dataset (written to `DIR/dataset.yaml`)."""

    families: tuple[str, ...]
    worlds: int = 8                    # training worlds
    frames_per_world: int = 50
    seed: int = 0
    val_worlds: int | None = None      # None: max(1, worlds // 8)
    test_worlds: int | None = None     # None: as many as val worlds
    test_family: str = DEFAULT_TEST_FAMILY   # "none": no test split
    lidar: str = "vlp16"
    azimuth_steps: int | None = None   # rays per beam per revolution; None: the preset's (as trials)
    full_scan: bool = False            # False: cast only the half revolution facing the grid
    grid: GridSpec = NAV_GRID
    fly_fraction: float = 0.25         # frames flown although driving would be possible
    fly_altitude_m: tuple[float, float] = (0.5, 2.0)   # robot z above the column top
    max_robot_z_m: float = 2.3         # sensor <= 2.7 m: well inside the 3.1 m grid
    lateral_noise_m: float = 0.4       # pose offset across the route (std)
    heading_noise_rad: float = 0.35    # heading about the route direction (std)
    mount_z_m: float | None = None     # None: the LiDAR preset's mount height
    ray_step_m: float | None = None    # None: half a voxel

    @property
    def n_val(self) -> int:
        return max(1, self.worlds // 8) if self.val_worlds is None else self.val_worlds

    @property
    def n_test(self) -> int:
        if self.test_family == "none":
            return 0
        return self.n_val if self.test_worlds is None else self.test_worlds

    @property
    def train_families(self) -> tuple[str, ...]:
        return tuple(f for f in self.families if f != self.test_family)


@dataclass(frozen=True)
class SequenceTask:
    name: str
    split: str
    family: str
    world_seed: int
    frames: int


@dataclass
class Frame:
    """One frame's arrays; grids are [X, Y, Z] in the grid (footprint) frame."""

    points: np.ndarray          # [N, 4] float32, sensor frame
    point_labels: np.ndarray    # [N] uint8 learning ids
    occupancy: np.ndarray       # bool
    labels: np.ndarray          # uint8 learning ids (ground truth)
    invalid: np.ndarray         # bool
    occluded: np.ndarray        # bool
    sensor_pose: np.ndarray     # 4x4 world <- sensor
    sensor_height_m: float


@dataclass
class DatasetSummary:
    out: Path
    sequences: list[SequenceTask] = field(default_factory=list)
    frames: int = 0
    wall_s: float = 0.0

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0


# ---------------------------------------------------------------------------------------
# planning the dataset
def validate(config: DatasetConfig) -> None:
    from occnav.world.generate import FAMILIES

    def bad(field_: str, msg: str):
        raise ConfigError(None, field_, msg)

    for f in config.families:
        if f not in FAMILIES:
            bad("families", f"unknown family {f!r} (known: {', '.join(FAMILIES)})")
    if config.test_family != "none" and config.test_family not in FAMILIES:
        bad("test_family", f"unknown family {config.test_family!r} (known: {', '.join(FAMILIES)}, none)")
    if not config.train_families:
        bad("families", f"no family left for training once the test family {config.test_family!r} is withheld")
    for name, value in (("worlds", config.worlds), ("frames_per_world", config.frames_per_world)):
        if value < 1:
            bad(name, f"must be at least 1, got {value}")
    for name, value in (("val_worlds", config.n_val), ("test_worlds", config.n_test)):
        if value < 0:
            bad(name, f"must be at least 0, got {value}")
    if max(config.worlds, config.n_val, config.n_test) >= SPLIT_SPAN:
        bad("worlds", f"at most {SPLIT_SPAN - 1} worlds per split")
    if config.seed < 0:
        bad("seed", "must be non-negative")
    if config.lidar not in LIDAR_PRESETS:
        bad("lidar", f"unknown preset {config.lidar!r} (known: {', '.join(LIDAR_PRESETS)})")
    if config.azimuth_steps is not None and config.azimuth_steps < 8:
        bad("azimuth_steps", "must be at least 8")
    if not 0.0 <= config.fly_fraction <= 1.0:
        bad("fly_fraction", "must be in [0, 1]")


def plan_sequences(config: DatasetConfig) -> list[SequenceTask]:
    """Train, then val, then test sequences, numbered 00, 01, ... (more digits if needed)."""
    specs: list[tuple[str, str, int]] = []
    train_f = config.train_families
    for i in range(config.worlds):
        specs.append(("train", train_f[i % len(train_f)], i))
    for i in range(config.n_val):
        specs.append(("val", train_f[i % len(train_f)], i))
    for i in range(config.n_test):
        specs.append(("test", config.test_family, i))
    digits = max(2, len(str(len(specs) - 1)))
    return [
        SequenceTask(
            name=f"{k:0{digits}d}", split=split, family=family,
            world_seed=config.seed * SEED_STRIDE + SPLIT_OFFSET[split] + i,
            frames=config.frames_per_world,
        )
        for k, (split, family, i) in enumerate(specs)
    ]


# ---------------------------------------------------------------------------------------
# routes and poses
@dataclass
class _RouteMap:
    """2D maps over the world grid's columns (world-aligned, cell (i, j) centre at xy)."""

    origin_xy: np.ndarray   # min corner of cell (0, 0)
    cell_m: float
    drive_ok: np.ndarray    # bool [X, Y]: the robot (inflated) fits on the ground
    top_m: np.ndarray       # float [X, Y]: highest obstacle surface within the safe radius
    top_route_m: np.ndarray # float [X, Y]: the same within the robot radius
    fly_ok: np.ndarray      # bool [X, Y]: everything within the robot radius can be flown over
    passable: np.ndarray    # bool [X, Y]: driven or flown over on a route
    drive_safe: np.ndarray  # bool [X, Y]: drivable with a voxel of margin (for pose offsets)
    fly_safe: np.ndarray    # bool [X, Y]: flyable with a voxel of margin

    def cell(self, xy) -> tuple[int, int]:
        ij = np.floor((np.asarray(xy, dtype=float) - self.origin_xy) / self.cell_m).astype(int)
        ij = np.clip(ij, 0, np.array(self.drive_ok.shape) - 1)
        return int(ij[0]), int(ij[1])

    def center(self, ij) -> np.ndarray:
        return self.origin_xy + (np.asarray(ij, dtype=float) + 0.5) * self.cell_m


def route_map(spec, config: DatasetConfig) -> _RouteMap:
    """Drivable / flyable columns by the rules of `occnav.world.connectivity` (the generators
    guarantee a route on them): drivable when no obstacle below DRIVE_CLEAR_M lies within the
    robot radius, flyable when the tallest obstacle within it leaves clearance under the ceiling."""
    from occnav.world import connectivity as C
    from occnav.world.voxelize import world_grid

    labels, wgrid = world_grid(spec, voxel_m=config.grid.voxel_m, ceiling_m=C.FLY_CEILING_M)
    v = wgrid.voxel_m
    occ = labels[:, :, 1:] > 0                    # layer 0 holds the ground and flat patches
    lower = wgrid.origin[2] + np.arange(1, wgrid.dims[2]) * v
    tops = np.where(occ, (lower + v)[None, None, :], 0.0).max(axis=2)
    low = occ[:, :, lower < C.DRIVE_CLEAR_M].any(axis=2)

    def disc(radius_m: float) -> np.ndarray:
        r = int(np.ceil(radius_m / v - 1e-9))
        i = np.arange(-r, r + 1) * v
        return i[:, None] ** 2 + i[None, :] ** 2 <= radius_m ** 2 + 1e-9

    def flyable(top: np.ndarray) -> np.ndarray:
        return top + C.FLY_CLEARANCE_M + C.ROBOT_HEIGHT_M <= C.FLY_CEILING_M + 1e-9

    # Routes use the generator's rule (so they exist); poses off the route keep one more voxel
    # of margin, since a centre-labelled voxel hides up to half a voxel of its object.
    d_route, d_safe = disc(C.ROBOT_RADIUS_M), disc(C.ROBOT_RADIUS_M + v)
    drive_ok = ~ndimage.binary_dilation(low, structure=d_route)
    top_route = ndimage.maximum_filter(tops, footprint=d_route, mode="constant", cval=0.0)
    fly_ok = flyable(top_route)
    top_safe = ndimage.maximum_filter(tops, footprint=d_safe, mode="constant", cval=0.0)
    drive_safe = ~ndimage.binary_dilation(low, structure=d_safe)
    return _RouteMap(wgrid.origin[:2].copy(), v, drive_ok, top_safe, top_route, fly_ok, drive_ok | fly_ok,
                     drive_safe, flyable(top_safe))


def _nearest(mask: np.ndarray, ij: tuple[int, int]) -> tuple[int, int]:
    if mask[ij]:
        return ij
    cand = np.argwhere(mask)
    if len(cand) == 0:
        return ij
    k = int(np.argmin(((cand - np.array(ij)) ** 2).sum(axis=1)))
    return int(cand[k, 0]), int(cand[k, 1])


def shortest_route(rmap: _RouteMap, start_xy, goal_xy, fly_cost: float = 10.0) -> np.ndarray | None:
    """[N, 2] world xy of the cheapest 8-connected cell path (None if there is none); flown
    cells cost `fly_cost` times a driven one.

    A ground-truth route for sampling poses: Dijkstra on the columns, deterministic and
    independent of the OMPL planner's time budget.
    """
    nx, ny = rmap.passable.shape
    # driving close to obstacles costs double, so routes keep to the middle of passages
    cost = np.where(rmap.drive_safe, 1.0, np.where(rmap.drive_ok, 2.0, fly_cost))
    ids = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
        b = (slice(a[0].start + di, a[0].stop + di), slice(a[1].start + dj, a[1].stop + dj))
        ok = rmap.passable[a] & rmap.passable[b]
        step = np.hypot(di, dj) * 0.5 * (cost[a] + cost[b])
        rows.append(ids[a][ok]); cols.append(ids[b][ok]); w.append(step[ok])
    rows, cols, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    s = _nearest(rmap.passable, rmap.cell(start_xy))
    g = _nearest(rmap.passable, rmap.cell(goal_xy))
    _, pred = dijkstra(graph, directed=False, indices=ids[s], return_predecessors=True)
    node, path = ids[g], []
    if pred[node] < 0 and node != ids[s]:
        return None
    while node >= 0:
        path.append(node)
        node = pred[node]
    path = np.array(path[::-1])
    return rmap.center(np.stack([path // ny, path % ny], axis=1))


def _random_route(rmap: _RouteMap, rng: np.random.Generator, min_len_m: float = 8.0) -> np.ndarray | None:
    cand = np.argwhere(rmap.drive_ok)
    if len(cand) < 2:
        return None
    for _ in range(20):
        a, b = cand[rng.integers(len(cand), size=2)]
        if np.hypot(*(a - b)) * rmap.cell_m >= min_len_m:
            route = shortest_route(rmap, rmap.center(a), rmap.center(b))
            if route is not None:
                return route
    return None


def sample_poses(rmap: _RouteMap, routes: list[np.ndarray], counts: list[int], config: DatasetConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """[K, 4] robot poses (x, y, z, yaw) along the routes: stratified in arc length, offset
    across the route, heading along it with noise; flying where the route flies and for a
    `fly_fraction` of the rest."""
    from occnav.world import connectivity as C

    out = []
    lo, hi = config.fly_altitude_m
    for route, k in zip(routes, counts):
        if k == 0:
            continue
        seg = np.hypot(*np.diff(route, axis=0).T) if len(route) > 1 else np.zeros(0)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        length = s[-1]
        s_k = (np.arange(k) + rng.random(k)) / k * length
        for sk in s_k:
            p = np.array([np.interp(sk, s, route[:, 0]), np.interp(sk, s, route[:, 1])])
            a = np.array([np.interp(sk - 1.0, s, route[:, 0]), np.interp(sk - 1.0, s, route[:, 1])])
            b = np.array([np.interp(sk + 1.0, s, route[:, 0]), np.interp(sk + 1.0, s, route[:, 1])])
            d = b - a
            heading = float(np.arctan2(d[1], d[0])) if np.hypot(*d) > 1e-6 else float(rng.uniform(-np.pi, np.pi))
            normal = np.array([-np.sin(heading), np.cos(heading)])
            q = p + normal * rng.normal(0.0, config.lateral_noise_m)
            yaw = heading + rng.normal(0.0, config.heading_noise_rad)
            fly = rng.random() < config.fly_fraction
            alt = rng.uniform(lo, hi)
            ok = rmap.fly_safe if fly else rmap.drive_safe
            if not ok[rmap.cell(q)]:
                q = p
            if not rmap.passable[rmap.cell(q)]:   # a diagonal step's corner: take its vertex
                q = route[int(np.argmin(np.hypot(*(route - p).T)))]
            ij = rmap.cell(q)
            if fly and not rmap.fly_safe[ij]:    # under a canopy, say: drive
                fly = False
            fly = fly or not rmap.drive_ok[ij]   # the route flies here
            z = 0.0
            if fly:
                top = float(rmap.top_m[ij] if rmap.fly_safe[ij] else rmap.top_route_m[ij])
                z = float(min(max(top + alt, top + C.FLY_CLEARANCE_M), config.max_robot_z_m))
            out.append((q[0], q[1], z, float(np.arctan2(np.sin(yaw), np.cos(yaw)))))
    return np.array(out, dtype=np.float64).reshape(-1, 4)


# ---------------------------------------------------------------------------------------
# grids of one scan
def input_occupancy(points_grid: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Voxels that hold at least one point (grid frame)."""
    occ = np.zeros(grid.dims, dtype=bool)
    idx, inside = grid.index(points_grid)
    idx = idx[inside]
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return occ


def observed_voxels(origin: np.ndarray, dirs: np.ndarray, ranges_m: np.ndarray, grid: GridSpec,
                    step_m: float) -> np.ndarray:
    """Voxels crossed by rays from `origin` (grid frame) along unit `dirs` up to `ranges_m`.

    Each ray is clipped to the grid box (slab test) and sampled every `step_m` inside it;
    the samples' voxels are marked, so the cost is proportional to the in-grid ray length.
    """
    seen = np.zeros(grid.dims, dtype=bool)
    if len(dirs) == 0:
        return seen
    lo = grid.origin
    hi = lo + np.array(grid.dims) * grid.voxel_m
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1 = (lo - origin) * inv
        t2 = (hi - origin) * inv
    t1 = np.where(np.isnan(t1), -np.inf, t1)
    t2 = np.where(np.isnan(t2), np.inf, t2)
    t_in = np.maximum(np.minimum(t1, t2).max(axis=1), 0.0)
    t_out = np.minimum(np.maximum(t1, t2).min(axis=1), ranges_m)
    n = np.ceil((t_out - t_in) / step_m).astype(np.int64)
    keep = n > 0
    t_in, t_out, n, d = t_in[keep], t_out[keep], n[keep], dirs[keep]
    if len(n) == 0:
        return seen
    # voxel coordinates along each ray: c = c0 + dc * t, in float32 to halve memory traffic
    v = grid.voxel_m
    c0 = ((origin - lo) / v).astype(np.float32)
    dc = (d / v).astype(np.float32)
    ray = np.repeat(np.arange(len(n), dtype=np.int32), n)
    j = np.arange(int(n.sum()), dtype=np.float32) - np.repeat((np.cumsum(n) - n).astype(np.float32), n)
    t = np.minimum(np.repeat(t_in.astype(np.float32), n) + (j + 0.5) * np.float32(step_m),
                   np.repeat(t_out.astype(np.float32), n))
    dims = grid.dims
    flat = np.zeros(len(t), dtype=np.int64)
    for axis, mult in ((0, dims[1] * dims[2]), (1, dims[2]), (2, 1)):
        # samples lie inside the box by construction; the clip only absorbs rounding
        i = np.clip((c0[axis] + dc[ray, axis] * t).astype(np.int32), 0, dims[axis] - 1)
        flat += i.astype(np.int64) * mult
    seen.reshape(-1)[flat] = True
    return seen


def outside_bounds(spec, grid: GridSpec, pose) -> np.ndarray:
    """bool [X, Y, Z]: voxels whose centre lies outside the world's xy bounds."""
    x, y, _, yaw = pose
    xs = grid.origin[0] + (np.arange(grid.dims[0]) + 0.5) * grid.voxel_m
    ys = grid.origin[1] + (np.arange(grid.dims[1]) + 0.5) * grid.voxel_m
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    c, s = np.cos(yaw), np.sin(yaw)
    wx, wy = x + c * gx - s * gy, y + s * gx + c * gy
    x0, y0, x1, y1 = spec.bounds
    out2d = (wx < x0) | (wx > x1) | (wy < y0) | (wy > y1)
    return np.broadcast_to(out2d[:, :, None], grid.dims).copy()


def solid_labels(spec, grid: GridSpec, pose) -> np.ndarray:
    """uint8 [X, Y, Z] ground truth: the voxelizer's centre rule, and where that leaves a voxel
    empty, the class of any of its 2x2x2 sub-voxel centres inside an object.

    The centre rule alone drops objects thinner than a voxel (0.1-0.15 m fences, 0.16 m poles)
    wherever they miss a centre; the planner must avoid them, so a voxel an object fills to
    about an eighth counts as occupied (objects at least half a voxel thick are never lost).
    """
    from occnav.world.voxelize import voxelize

    coarse = np.array(voxelize(spec, grid, pose=pose), dtype=np.uint8)
    fine_grid = GridSpec(lims=grid.lims, voxel_m=grid.voxel_m / 2)
    f = voxelize(spec, fine_grid, pose=pose)
    f = np.maximum(f[0::2], f[1::2])
    f = np.maximum(f[:, 0::2], f[:, 1::2])
    f = np.maximum(f[:, :, 0::2], f[:, :, 1::2])
    return np.where(coarse > 0, coarse, f)


def _add_surface_hits(labels: np.ndarray, points_grid: np.ndarray, point_labels: np.ndarray,
                      grid: GridSpec) -> None:
    """Give empty ground-truth voxels that hold a hit the hit's class (in place).

    A surface that only grazes a voxel leaves it empty in `solid_labels` although the scan
    hits it; adding the hit voxels keeps input occupancy a subset of the ground truth, as in
    SemanticKITTI, whose ground truth is voxelized from labelled points.
    """
    idx, inside = grid.index(points_grid)
    sel = inside & (point_labels > 0)
    idx, cls = idx[sel], point_labels[sel]
    empty = labels[idx[:, 0], idx[:, 1], idx[:, 2]] == 0
    idx, cls = idx[empty], cls[empty]
    labels[idx[:, 0], idx[:, 1], idx[:, 2]] = cls


def scan_frame(spec, client_id: int, lidar, body_class, robot_pose, grid: GridSpec,
               rng: np.random.Generator, step_m: float) -> Frame:
    """Scan from a robot pose (x, y, z, yaw) and build the frame's grids.

    The grid is posed at the ground point below the sensor, (sx, sy, 0, yaw): h = sensor z.
    """
    x, y, z, yaw = (float(v) for v in robot_pose)
    sensor_pose = lidar.config.sensor_pose(x, y, z, yaw)
    x, y, h = (float(v) for v in sensor_pose[:3, 3])
    scan = lidar.scan(client_id, sensor_pose, rng, body_class)
    pts = np.asarray(scan.points, dtype=np.float32).reshape(-1, 4)
    lift = np.array([0.0, 0.0, h])
    # float32, as `occnav.mapping.local_input` lifts a trial's scan: the same voxels
    pts_grid = pts[:, :3].copy()
    pts_grid[:, 2] += np.float32(h)
    occupancy = input_occupancy(pts_grid, grid)
    rng_m = np.linalg.norm(pts[:, :3].astype(np.float64), axis=1)
    good = rng_m > 1e-6
    miss = np.asarray(scan.miss_dirs, dtype=np.float64).reshape(-1, 3)
    dirs = np.concatenate([pts[good, :3] / rng_m[good, None], miss])
    ranges = np.concatenate([rng_m[good], np.full(len(miss), float(scan.max_range_m))])
    seen = observed_voxels(lift, dirs, ranges, grid, step_m) | occupancy
    labels = solid_labels(spec, grid, (x, y, 0.0, yaw))
    point_labels = np.asarray(scan.labels, dtype=np.uint8).reshape(-1)
    _add_surface_hits(labels, pts_grid, point_labels, grid)
    return Frame(
        points=pts, point_labels=point_labels,
        occupancy=occupancy, labels=labels, invalid=outside_bounds(spec, grid, (x, y, 0.0, yaw)),
        occluded=~seen, sensor_pose=sensor_pose, sensor_height_m=h,
    )


def write_frame(seq_dir: Path, index: int, frame: Frame) -> None:
    name = kio.frame_name(index)
    kio.write_points(seq_dir / "velodyne" / f"{name}.bin", frame.points)
    kio.write_point_labels(seq_dir / "labels" / f"{name}.label", learning_to_raw(frame.point_labels))
    vox = seq_dir / "voxels"
    kio.write_voxel_bits(vox / f"{name}.bin", frame.occupancy)
    kio.write_voxel_labels(vox / f"{name}.label", learning_to_raw(frame.labels))
    kio.write_voxel_bits(vox / f"{name}.invalid", frame.invalid)
    kio.write_voxel_bits(vox / f"{name}.occluded", frame.occluded)


def kitti_calib() -> dict[str, np.ndarray]:
    """Identity placeholders: the velodyne is the reference frame (Tr = I)."""
    eye = np.eye(4)
    return {"P0": eye, "P1": eye, "P2": eye, "P3": eye, "Tr": eye}


# ---------------------------------------------------------------------------------------
# one world = one sequence
def make_lidar(config: DatasetConfig):
    """The preset at `azimuth_steps`, one ray thread (a pool runs one world per core); a
    `mount_z_m` override replaces the preset's mount height."""
    from occnav import lidar as L

    preset = {"vlp16": L.VLP16, "hdl64": L.HDL64}[config.lidar]
    changes = {"h_res": config.azimuth_steps or preset.h_res, "num_threads": 1}
    if config.mount_z_m is not None:
        changes["mount"] = (preset.mount[0], preset.mount[1], float(config.mount_z_m))
    lidar = L.Lidar(dataclasses.replace(preset, **changes))
    if not config.full_scan:
        # Only the half facing the grid (x >= 0) can hit a grid voxel: casting the other half
        # would double the ray time for points every loader crops away.
        lidar.directions = lidar.directions[lidar.directions[:, 0] >= -1e-9]
    return lidar


def config_lidar_dict(config: DatasetConfig) -> dict:
    cfg = dataclasses.asdict(make_lidar(config).config)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.items()}


def sequence_poses(spec, config: DatasetConfig, frames: int, rng: np.random.Generator) -> np.ndarray:
    """[K, 4] robot poses: most along the start -> goal route, the rest along a random route."""
    rmap = route_map(spec, config)
    main = shortest_route(rmap, spec.start, spec.goal)
    # the generators guarantee a route; without one, stay at the start (never inside a wall)
    routes = [main if main is not None else np.array([spec.start, spec.start], dtype=float)]
    extra = _random_route(rmap, rng) if frames >= 4 else None
    if extra is not None:
        routes.append(extra)
    n_main = frames if extra is None else int(np.ceil(frames * 0.6))
    return sample_poses(rmap, routes, [n_main, frames - n_main], config, rng)


def _stamp(task: SequenceTask, config: DatasetConfig) -> dict:
    return {"task": dataclasses.asdict(task), "config": config_dict(config)}


def generate_sequence(task: SequenceTask, config: DatasetConfig, out: Path, progress=None,
                      resume: bool = False) -> dict:
    """Generate and write one sequence; `progress(n)` is called as frames are done.

    The last file written is `generation.yaml` (task, config, counts); with `resume`, a
    sequence whose stamp matches is kept as it is (generation is deterministic)."""
    import pybullet as p

    from occnav.world.build import build_world
    from occnav.world.generate import generate
    from occnav.world.spec import save_world

    seq_dir = kio.sequence_dir(out, task.name)
    stamp_path = seq_dir / "generation.yaml"
    if resume and stamp_path.is_file():
        old = yaml.safe_load(stamp_path.read_text()) or {}
        if {k: old.get(k) for k in ("task", "config")} == _stamp(task, config):
            if progress is not None:
                progress(task.frames)
            return old["result"]
    stamp_path.unlink(missing_ok=True)
    for kind in ("velodyne", "labels", "voxels"):   # no stale frames of an earlier run
        if (seq_dir / kind).is_dir():
            shutil.rmtree(seq_dir / kind)
    spec = generate(task.family, task.world_seed)
    seq_dir.mkdir(parents=True, exist_ok=True)
    save_world(spec, seq_dir / "world.yaml")
    rng = np.random.default_rng([task.world_seed, 1])
    poses = sequence_poses(spec, config, task.frames, rng)
    step = config.ray_step_m or config.grid.voxel_m / 2
    lidar = make_lidar(config)
    cid = p.connect(p.DIRECT)
    try:
        built = build_world(spec, cid)
        sensor_poses, heights, n_points = [], [], 0
        for k, pose in enumerate(poses):
            frame_rng = np.random.default_rng([task.world_seed, 2, k])
            fr = scan_frame(spec, cid, lidar, built.body_class, pose, config.grid, frame_rng, step)
            write_frame(seq_dir, k, fr)
            sensor_poses.append(fr.sensor_pose)
            heights.append(fr.sensor_height_m)
            n_points += len(fr.points)
            if progress is not None:
                progress(1)
    finally:
        p.disconnect(cid)
    kio.write_poses(seq_dir / "poses.txt", np.array(sensor_poses))
    kio.write_calib(seq_dir / "calib.txt", kitti_calib())
    kio.write_sensor_heights(seq_dir / "sensor_height.txt", np.array(heights))
    result = {"name": task.name, "frames": len(poses), "points": n_points,
              "flying": int(np.sum(poses[:, 2] > 0))}
    stamp_path.write_text(yaml.safe_dump({**_stamp(task, config), "result": result}, sort_keys=False))
    return result


# ---------------------------------------------------------------------------------------
# the whole dataset
def _worker_init(queue) -> None:
    global _QUEUE
    _QUEUE = queue


_QUEUE = None


def _worker(task: SequenceTask, config: DatasetConfig, out: str, resume: bool) -> dict:
    return generate_sequence(task, config, Path(out), progress=_QUEUE.put, resume=resume)


def config_dict(config: DatasetConfig) -> dict:
    d = dataclasses.asdict(config)
    d["families"] = list(config.families)
    d["fly_altitude_m"] = list(config.fly_altitude_m)
    d["grid"] = {"lims": [list(map(float, l)) for l in config.grid.lims], "voxel_m": float(config.grid.voxel_m),
                 "dims": list(config.grid.dims)}
    d["val_worlds"], d["test_worlds"] = config.n_val, config.n_test
    return d


def write_metadata(config: DatasetConfig, tasks: list[SequenceTask], out: Path, results: list[dict]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    splits = {s: [t.name for t in tasks if t.split == s] for s in SPLITS}
    (out / "splits.yaml").write_text(yaml.safe_dump(splits, sort_keys=False))
    by_name = {r["name"]: r for r in results}
    meta = {
        "format": "SemanticKITTI SSC layout; see occnav/dataset.py for frames and .invalid/.occluded",
        "generator": "occnav dataset",
        "config": config_dict(config),
        "lidar": config_lidar_dict(config),
        "seed_rule": f"world_seed = seed * {SEED_STRIDE} + {SPLIT_OFFSET} [split] + index",
        "sequences": [
            {"name": t.name, "split": t.split, "family": t.family, "world_seed": t.world_seed,
             "frames": by_name.get(t.name, {}).get("frames", t.frames),
             "flying_frames": by_name.get(t.name, {}).get("flying")}
            for t in tasks
        ],
    }
    (out / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))


def generate_dataset(config: DatasetConfig, out, workers: int = 1, progress: bool = True,
                     resume: bool = False) -> DatasetSummary:
    """Generate every sequence of `config` under `out`, `workers` worlds at a time; `resume`
    keeps the sequences an interrupted run of the same config finished."""
    from tqdm import tqdm

    validate(config)
    out = Path(out)
    tasks = plan_sequences(config)
    total = sum(t.frames for t in tasks)
    t0 = time.perf_counter()
    results: list[dict] = []
    with tqdm(total=total, unit="frame", desc="dataset", file=sys.stderr, disable=not progress,
              dynamic_ncols=True) as bar:
        if workers <= 1:
            for t in tasks:
                results.append(generate_sequence(t, config, out, progress=bar.update, resume=resume))
        else:
            ctx = mp.get_context("spawn")
            queue = ctx.Manager().Queue()
            with ctx.Pool(min(workers, len(tasks)), initializer=_worker_init, initargs=(queue,)) as pool:
                pending = [pool.apply_async(_worker, (t, config, str(out), resume)) for t in tasks]
                done = 0
                while done < total:
                    try:
                        n = queue.get(timeout=0.5)
                        done += n
                        bar.update(n)
                    except Exception:  # queue.Empty: check for a failed worker
                        for r in pending:
                            if r.ready() and not r.successful():
                                r.get()
                results = [r.get() for r in pending]
    write_metadata(config, tasks, out, results)
    return DatasetSummary(out=out, sequences=tasks, frames=sum(r["frames"] for r in results),
                          wall_s=time.perf_counter() - t0)
