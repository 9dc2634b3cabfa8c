"""One frame: the LiDAR scan from a pose and its grids (input occupancy, solid ground truth with
the scan's surface hits, invalid, occluded), and the per-distance-band supervision counts."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from occnav.dataset.config import BAND_M, DatasetConfig
from occnav.grid import GridSpec
from occnav.rays import ray_box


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


def preset_lidar(config: DatasetConfig, h_res: int | None):
    """The config's preset at `h_res` azimuth steps (None: the preset's), one ray thread (a pool
    runs one world per core); a `mount_z_m` override replaces the preset's mount height."""
    from occnav import lidar as L

    preset = {"vlp16": L.VLP16, "hdl64": L.HDL64}[config.lidar]
    changes = {"h_res": h_res or preset.h_res, "num_threads": 1}
    if config.mount_z_m is not None:
        changes["mount"] = (preset.mount[0], preset.mount[1], float(config.mount_z_m))
    return L.Lidar(dataclasses.replace(preset, **changes))


def make_lidar(config: DatasetConfig):
    """The frames' LiDAR: the preset at `azimuth_steps`."""
    lidar = preset_lidar(config, config.azimuth_steps)
    if not config.full_scan:
        # Only the half facing the grid (x >= 0) can hit a grid voxel: casting the other half
        # would double the ray time for points every loader crops away.
        lidar.directions = lidar.directions[lidar.directions[:, 0] >= -1e-9]
    return lidar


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
    t_in, t_out = ray_box(origin, dirs, lo, hi)
    t_in, t_out = np.maximum(t_in, 0.0), np.minimum(t_out, ranges_m)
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
        occupancy=occupancy, labels=labels, invalid=np.zeros(grid.dims, dtype=bool),  # see the package doc
        occluded=~seen, sensor_pose=sensor_pose, sensor_height_m=h,
    )


def distance_bands(grid: GridSpec) -> np.ndarray:
    """int [X, Y]: the BAND_M band of each column's horizontal distance from the sensor."""
    c = grid.centers()[:, :, 0, :2]
    return np.floor(np.hypot(c[..., 0], c[..., 1]) / BAND_M).astype(np.int64)


def band_counts(invalid: np.ndarray, bands: np.ndarray) -> np.ndarray:
    """[n_bands, 2] (supervised voxels, voxels) of one frame."""
    n = int(bands.max()) + 1
    per_column = (~invalid).sum(axis=2)
    sup = np.bincount(bands.ravel(), weights=per_column.ravel(), minlength=n)
    tot = np.bincount(bands.ravel(), minlength=n) * invalid.shape[2]
    return np.stack([sup, tot], axis=1).astype(np.int64)
