"""Route scans: the mapping scans a trial's robot makes between two training frames.

A trial scans at 10 Hz (every ~0.1 m at driving speed) and hands a network with
`map.input_mode: accumulated` every voxel its map has seen; a training frame's accumulated
input (`occrwkv.data.accumulate`) held only the scans of the frames before it on its route,
a few metres apart, so the networks were trained on a much sparser input than the one they
are given in a trial. With `route_scan_spacing_m` set, `occnav dataset` also scans along each
route chain every `route_scan_spacing_m` up to the chain's last frame, with the trial's
mapping LiDAR (`route_scan_h_res` azimuth steps, the whole revolution), and writes the world
voxels they hit to the sequence's `route_cells.npz`:

- `cells` int32 [M, 3]: world voxel indices, floor((p - (0, 0, z0)) / voxel_m), as the trial's
  world map and `occrwkv.data.accumulate` quantise (x, y from 0, z from the grid's floor);
- `frame` int32 [M]: the first frame of the chain whose input holds the cell (a scan at arc
  length s belongs to every frame of its chain at s or beyond; each cell is listed once per
  chain, with its earliest frame);
- `voxel_m`, `z0_m`: the quantisation.

The robot is placed on the route itself (no lateral offset, heading along it), at the
altitude the frames fly where the route flies. Frames, their files and the random draws
behind them are unchanged: the route scans draw from their own generator.
"""
from __future__ import annotations

import numpy as np

from occnav.dataset.config import DatasetConfig
from occnav.dataset.poses import arc_lengths, flight_z, route_point
from occnav.dataset.routes import RouteMap
from occrwkv.data.accumulate import world_voxels


def make_route_lidar(config: DatasetConfig):
    """The trial's mapping LiDAR: the preset at `route_scan_h_res`, the whole revolution."""
    from occnav.dataset.frames import preset_lidar

    return preset_lidar(config, int(config.route_scan_h_res))


def route_scan_poses(rmap: RouteMap, route: np.ndarray, frame_arcs: np.ndarray, frame_ids: np.ndarray,
                     config: DatasetConfig) -> tuple[np.ndarray, np.ndarray]:
    """([K, 4] robot poses (x, y, z, yaw), [K] the frame each one precedes) every
    `route_scan_spacing_m` along `route`, from one spacing past its start up to its last frame."""
    if len(frame_arcs) == 0 or len(route) < 2:
        return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
    s = arc_lengths(route)
    step = float(config.route_scan_spacing_m)
    arcs = np.arange(step, float(frame_arcs[-1]) + 1e-9, step)
    alt = 0.5 * (config.fly_altitude_m[0] + config.fly_altitude_m[1])
    poses, owners = [], []
    for a in arcs:
        p, d = route_point(route, s, a)
        yaw = float(np.arctan2(d[1], d[0])) if np.hypot(*d) > 1e-6 else 0.0
        ij = rmap.cell(p)
        # the route flies here, as the frames do
        z = flight_z(rmap, ij, alt, config) if not rmap.drive_ok[ij] else 0.0
        poses.append((p[0], p[1], z, yaw))
        owners.append(int(frame_ids[int(np.searchsorted(frame_arcs, a - 1e-9))]))
    return np.array(poses, dtype=np.float64), np.array(owners, dtype=np.int64)


def world_cells(points_sensor: np.ndarray, sensor_pose: np.ndarray, voxel_m: float, z0_m: float) -> np.ndarray:
    """int [N, 3] world voxel indices of a scan's points (unique)."""
    P = np.asarray(sensor_pose, dtype=np.float64)
    w = np.asarray(points_sensor[:, :3], dtype=np.float64) @ P[:3, :3].T + P[:3, 3]
    return np.unique(world_voxels(w, voxel_m, z0_m), axis=0)


def scan_route_cells(client_id: int, lidar, body_class, poses: np.ndarray, owners: np.ndarray,
                     voxel_m: float, z0_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(cells [M, 3], frame [M]) of one chain's route scans: each cell once, with the first
    frame whose input holds it (poses come in route order, so their owners never decrease)."""
    cells, frames = [np.zeros((0, 3), np.int64)], [np.zeros(0, np.int64)]
    for pose, owner in zip(poses, owners):
        sensor_pose = lidar.config.sensor_pose(*(float(v) for v in pose))
        scan = lidar.scan(client_id, sensor_pose, rng, body_class, intensity=False)
        c = world_cells(np.asarray(scan.points, dtype=np.float32).reshape(-1, 4), sensor_pose, voxel_m, z0_m)
        cells.append(c)
        frames.append(np.full(len(c), owner, dtype=np.int64))
    c, f = np.concatenate(cells), np.concatenate(frames)
    # keep each cell's earliest owner: a stable sort by owner, then the first of each unique cell
    order = np.argsort(f, kind="stable")
    c, f = c[order], f[order]
    _, first = np.unique(c, axis=0, return_index=True)
    first.sort()
    return c[first], f[first]
