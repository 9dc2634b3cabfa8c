"""Accumulated input occupancy: what a moving robot's map holds, not what one scan saw.

A navigation trial can give a network the occupancy of every voxel its map has observed
(`occnav` `map.input_mode: accumulated`: the world map's occupied and ground voxels resampled
into the local grid) instead of the current scan's. A network trained on single scans sees a
denser input there than it learnt from; this module builds that input for training frames
from the scans of the frames before them on the same route.

For frame k of a sequence, the points of the frames j <= k of its chain (`chains`) are taken
to the world by their poses, quantised to a world-aligned grid of the local grid's voxel size
(as the trial's world map does), and the voxel centres are taken into frame k's grid frame:

    p_grid_k = inv(P_k . H_k) . c(P_j . p_velo_j)

P = the frame's world <- velodyne pose (poses.txt, through calib's Tr as SemanticKITTI does:
inv(Tr) . pose . Tr, the identity on synthetic data), H_k = the translation (0, 0, -h_k) by
the frame's sensor height (the grid frame sits on the ground below the sensor; h = 0 on real
SemanticKITTI) and c() the voxel centre. The world grid's z origin is the local grid's lower z
limit, so the ground layer stays the ground layer.

Chains: frames that follow one route, in order. `occnav dataset` writes a start frame, then
the frames along the start -> goal route, then those along one random route
(`occnav.dataset.poses.sequence_poses`: ceil(0.6 (n - 1)) route frames for n >= 4 frames);
`synthetic_chains` restates that layout (occrwkv never imports occnav; a test checks the two
agree). Sequences without a `generation.yaml` (real SemanticKITTI drives) are one chain.

Route scans: a trial scans every ~0.1 m, the frames of a chain lie metres apart. A sequence
generated with `occnav dataset --route-scan-spacing` also holds `route_cells.npz`, the world
voxels that the mapping scans along its routes hit (`cells` [M, 3] int32 world voxel indices
of `voxel_m` from (0, 0, `z0_m`), and `frame` [M] the first frame whose input holds each),
and frame k's input then holds the cells of its chain's frames up to k as well: as dense as
the map a trial's robot has when it reaches that pose.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import io


def synthetic_chains(n_frames: int) -> list[range]:
    """The route chains of an `occnav dataset` sequence of n_frames frames."""
    if n_frames < 4:
        return [range(n_frames)]
    n_main = math.ceil((n_frames - 1) * 0.6)
    return [range(0, 1 + n_main), range(1 + n_main, n_frames)]


def chain_of(frames: list[str], synthetic: bool) -> dict[str, list[str]]:
    """frame -> the frames of its chain up to and including it, in order."""
    ids = sorted(frames, key=int)
    if synthetic:
        groups = [[f for f in ids if int(f) in r] for r in synthetic_chains(len(ids))]
    else:
        groups = [ids]
    out: dict[str, list[str]] = {}
    for group in groups:
        for i, f in enumerate(group):
            out[f] = group[: i + 1]
    return out


ROUTE_CELLS = "route_cells.npz"   # written by `occnav dataset --route-scan-spacing` (write_route_cells)


def world_voxels(points_world: np.ndarray, voxel_m: float, z0_m: float) -> np.ndarray:
    """int64 [N, 3] world voxel indices of world points, as the trial's world map quantises:
    x, y from 0, z from the grid's floor `z0_m` (so the ground layer stays the ground layer)."""
    return np.floor((np.asarray(points_world, dtype=np.float64) - np.array([0.0, 0.0, z0_m])) / voxel_m).astype(np.int64)


def write_route_cells(seq_dir, cells: np.ndarray, frames: np.ndarray, voxel_m: float, z0_m: float) -> None:
    """A sequence's `route_cells.npz` (the format in the module doc; `_read_route_cells` reads it)."""
    np.savez_compressed(Path(seq_dir) / ROUTE_CELLS, cells=cells.astype(np.int32), frame=frames.astype(np.int32),
                        voxel_m=np.float64(voxel_m), z0_m=np.float64(z0_m))


def _read_route_cells(path: Path):
    """(cells [M, 3] int64, frame [M] int64, voxel_m, z0_m) of a sequence's route scans, or None."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as z:
            cells = z["cells"].astype(np.int64).reshape(-1, 3)
            owner = z["frame"].astype(np.int64).reshape(-1)
            voxel_m, z0_m = float(z["voxel_m"]), float(z["z0_m"])
    except (OSError, ValueError, KeyError) as err:
        raise io.SSCDataError(path, None, f"unreadable route cells ({err})") from None
    if len(cells) != len(owner) or not voxel_m > 0:
        raise io.SSCDataError(path, None, f"{len(cells)} cells but {len(owner)} frame ids, voxel_m {voxel_m}")
    return cells, owner, voxel_m, z0_m


class Accumulator:
    """Accumulated occupancy of a sequence's frames (one per sequence, cached poses)."""

    def __init__(self, root, sequence: str, grid):
        self.root, self.sequence, self.grid = Path(root), sequence, grid
        seq_dir = io.sequence_dir(self.root, sequence)
        poses = io.read_poses(seq_dir / "poses.txt")
        calib_path = seq_dir / "calib.txt"
        tr = io.read_calib(calib_path).get("Tr", np.eye(4)) if calib_path.is_file() else np.eye(4)
        self.poses = np.linalg.inv(tr) @ poses @ tr            # world <- velodyne
        heights = seq_dir / "sensor_height.txt"
        self.heights = io.read_sensor_heights(heights) if heights.is_file() else np.zeros(len(poses))
        frames = io.list_frames(self.root, sequence, "voxels", ".bin")
        self.chains = chain_of(frames, synthetic=(seq_dir / "generation.yaml").is_file())
        self.route = _read_route_cells(seq_dir / ROUTE_CELLS)

    def _pose(self, frame: str) -> np.ndarray:
        i = int(frame)
        if i >= len(self.poses):
            raise io.SSCDataError(io.sequence_dir(self.root, self.sequence) / "poses.txt", None,
                                  f"no pose for frame {frame} ({len(self.poses)} lines)")
        return self.poses[i]

    def occupancy(self, frame: str) -> np.ndarray:
        """bool [X, Y, Z]: the voxels of frame's grid that the chain's scans up to it hit."""
        g = self.grid
        v = float(g.voxel_m)
        lo = np.array([a[0] for a in g.lims], dtype=np.float64)
        world = []
        for f in self.chains[frame]:
            pts = io.read_points(io.frame_path(self.root, self.sequence, "velodyne", f, ".bin"))[:, :3]
            P = self._pose(f)
            world.append(pts.astype(np.float64) @ P[:3, :3].T + P[:3, 3])
        if self.route is not None:
            cells, owner, rv, z0 = self.route
            mine = np.isin(owner, np.array([int(f) for f in self.chains[frame]], dtype=np.int64))
            world.append((cells[mine] + 0.5) * rv + np.array([0.0, 0.0, z0]))
        pts_w = np.concatenate(world) if world else np.zeros((0, 3))
        origin = np.array([0.0, 0.0, lo[2]])
        cells = np.unique(world_voxels(pts_w, v, lo[2]), axis=0)
        centres = origin + (cells + 0.5) * v
        grid_k = self._pose(frame).copy()
        grid_k[:3, 3] -= grid_k[:3, 2] * float(self.heights[int(frame)])   # down to the ground
        inv = np.linalg.inv(grid_k)
        local = centres @ inv[:3, :3].T + inv[:3, 3]
        idx = np.floor((local - lo) / v).astype(np.int64)
        dims = np.asarray(g.sizes)
        inside = np.all((idx >= 0) & (idx < dims), axis=1)
        occ = np.zeros(tuple(g.sizes), dtype=bool)
        idx = idx[inside]
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        return occ
