"""The robot's world-frame voxel map: observed free / occupied / unknown plus a predicted layer.

Observed layer (log-odds, per voxel, float32):
    Each scan is inserted the way OctoMap's `computeUpdate` does it: every ray is sampled at
    half-voxel steps from the sensor to its return (or, for rays without a return, to the
    LiDAR's max range, clipped to the map box); the set of voxels the scan traversed gets ONE
    miss update (`miss_log_odds`) and the set of voxels holding a return gets ONE hit update
    (`hit_log_odds`); a voxel in both sets in the same scan counts as a hit (occupied wins
    within a scan). Log-odds are clamped to [`min_log_odds`, `max_log_odds`] so that the map
    can change its mind in a few scans. `carve_stride` k > 1 carves free space along every
    k-th ray only (the offset rotates scan by scan, so k consecutive scans cover all rays;
    returns are always inserted): a k-fold cheaper update. A voxel is OCCUPIED when its log-odds > 0, FREE when it
    has been observed and is not occupied, UNKNOWN when no ray ever touched it.
    Returns stay (`keep_after_hits` k, default 1): a voxel that has held k returns in total
    takes no more miss updates. The worlds are static and the default LiDAR is noise-free, so a
    return is a surface; but a 0.2 m voxel that a trunk or pole only partly fills is also crossed
    by grazing rays that return behind it, and seen from afar those misses outnumber its hits.
    Pure log-odds carved such voxels free within a second or two; measured on forest:100
    without perception, the route past a trunk opened and closed as its edge voxels flickered,
    and the robot shuttled between that route and the long way round until the 120 s timeout.
    Raise k for noisy scans (`lidar_noise_std_m`); 0 restores pure log-odds.
    Ground: returns below `ground_z_m` (world z) are the ground, not obstacles (flat ground at
    z = 0 is assumed, as by the planner): their voxel is observed but never occupied, so the
    planner map holds obstacles only.

Predicted layer (bool): voxels the perception module says are occupied, transformed from its
local grid into the world map. The policy (`MapConfig`):
    - `prediction_policy="window"` (default): each perception cycle replaces the previous
      prediction inside the horizontal footprint of its local grid (the region it looked at)
      and leaves older predictions outside it; "replace" (AGRNav's literal policy) drops the
      whole previous prediction; "accumulate" ORs them. Why not "replace": the local grid
      only covers 25.6 m ahead of the robot, so when the robot turns (e.g. to reach a take-off
      point) a global replace forgets the obstacles behind its new heading, they become
      UNKNOWN (free under the optimistic policy) and the next replan routes through them;
      measured on wall-pillars:101 with the oracle: the robot turned back and drove to the map
      edge around a "gap" in the forgotten wall, timing out, while "window" reaches the goal.
    - `observed_wins=True` (default): a voxel the robot has observed keeps its observed state;
      predictions only fill UNKNOWN voxels. False lets a prediction override observed free
      space (what AGRNav's planner map effectively does).
    - `prediction_keep_classes` (empty by default: off): classes whose predicted voxels stay
      until the scans observe them, whatever the policy. Why: a wall that one cycle completes
      behind occluders and the next does not reopens a gap, and the planner drives to it
      (traced on wall-pillars, rule 33); keeping every class (`accumulate`) also keeps wrong
      guesses in woods the scans never see into, and cost energy there. Screened as
      `[building, fence]` (rule 34): no better than the window; off.
    - `prediction_hold_cycles` h (1 by default: off): a predicted voxel leaves the layer only at
      the h-th consecutive insertion that covers it without marking it (entering still takes
      `persistence` in a row): the other side of persistence, so that a wall part one cycle
      leaves out does not reopen a gap for the planner at once. Screened at h = 4 (rule 35): no
      better than the window; off.
    - `predicted_exclude_classes`: classes never added as obstacles (by default the drivable
      ground classes road, parking, sidewalk, other-ground, terrain); predictions below
      `ground_z_m` are dropped too (the planner assumes flat ground).

Local input grid for perception (`local_input`): with `input_mode="scan"` the occupancy of the
CURRENT scan's returns in the local nav grid (`occnav.grid.NAV_GRID`, the robot's footprint
frame), ground returns included: what a SemanticKITTI-style single-scan input is;
`"accumulated"` resamples every observed occupied (and ground) voxel of the world map into the
local grid (what the robot has seen so far). `"auto"` (default) gives each network the input
its checkpoint was trained on (`input_mode` in its metadata, `occnav train --input-mode`;
"scan" for checkpoints without one), so a trial never feeds a network the other kind.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from occnav.configio import check_types, load_dataclass
from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec, pose_matrix, transform_points
from occnav.rays import ray_box, rotate_rows
from occrwkv.data.labels import CLASS_ID, DRIVABLE_CLASSES
from planners.api import FREE, OCCUPIED, UNKNOWN

GROUND_CLASSES = DRIVABLE_CLASSES   # predictions of these never become obstacles


# the inputs a network can be trained on (occrwkv.data.dataset.INPUT_MODES, which cannot import
# this module; a test checks they agree) and "auto": each network the one its checkpoint names
TRAINED_INPUT_MODES = ("scan", "accumulated")
INPUT_MODES = ("auto", *TRAINED_INPUT_MODES)


@dataclass(frozen=True)
class MapConfig:
    voxel_m: float = 0.2
    floor_m: float = -0.1            # bottom of layer 0 (the ground layer)
    ceiling_m: float = 3.1
    ground_z_m: float = 0.1          # world z below which a return is ground
    hit_log_odds: float = 0.85       # OctoMap's defaults (p_hit 0.7, p_miss 0.4)
    miss_log_odds: float = -0.4
    min_log_odds: float = -2.0
    max_log_odds: float = 3.5
    step_fraction: float = 0.5       # ray sample step as a fraction of voxel_m
    free_range_m: float | None = None  # carve free space only this far along each ray (None: all)
    carve_misses: bool = True        # rays without a return carve free space up to max range
    carve_stride: int = 1            # carve free space along every k-th ray, offset rotating per scan
    keep_after_hits: int = 1         # a voxel with this many returns is never carved again (0: off)
    prediction_policy: str = "window"   # "window" (default), "replace" (AGRNav, global) or "accumulate"
    observed_wins: bool = True
    predicted_exclude_classes: tuple[int, ...] = GROUND_CLASSES
    prediction_keep_classes: tuple[str, ...] = ()   # class names kept until observed (rule 34)
    prediction_hold_cycles: int = 1  # a predicted voxel leaves at the h-th covering cycle in a row without it
    input_mode: str = "auto"         # "auto" (what the network's checkpoint was trained on), "scan" or "accumulated"

    def __post_init__(self):
        check_types(self, "map")
        if self.prediction_policy not in ("replace", "window", "accumulate"):
            raise ConfigError(None, "map.prediction_policy",
                              f"must be replace, window or accumulate, got {self.prediction_policy!r}")
        for name in self.prediction_keep_classes:
            if CLASS_ID.get(name, 0) == 0 or CLASS_ID[name] in GROUND_CLASSES:
                raise ConfigError(None, "map.prediction_keep_classes",
                                  f"{name!r} is not an obstacle class (one of building, fence, vegetation, ...)")
        if not 1 <= self.prediction_hold_cycles <= 255:
            raise ConfigError(None, "map.prediction_hold_cycles", f"must be in 1..255, got {self.prediction_hold_cycles!r}")
        if self.input_mode not in INPUT_MODES:
            raise ConfigError(None, "map.input_mode", f"must be auto, scan or accumulated, got {self.input_mode!r}")
        if self.keep_after_hits < 0 or self.keep_after_hits > 255:
            raise ConfigError(None, "map.keep_after_hits", "must be in 0..255")
        if self.carve_stride < 1:
            raise ConfigError(None, "map.carve_stride", "must be >= 1")
        if self.voxel_m <= 0 or not 0 < self.step_fraction <= 1:
            raise ConfigError(None, "map.voxel_m", "voxel_m must be > 0 and step_fraction in (0, 1]")

    @classmethod
    def from_dict(cls, data: dict | None, file: str | None = None, prefix: str = "map") -> "MapConfig":
        """From a YAML mapping: unknown fields and wrong types name `prefix.field` and the file."""
        return load_dataclass(cls, data, file, prefix)


def grid_pose_of(sensor_pose: np.ndarray) -> tuple[float, float, float, float]:
    """Footprint-frame pose (x, y, 0, yaw) of the local grid below a sensor (world <- sensor)."""
    yaw = math.atan2(sensor_pose[1, 0], sensor_pose[0, 0])
    return float(sensor_pose[0, 3]), float(sensor_pose[1, 3]), 0.0, yaw


class VoxelMap:
    """World-aligned map over `bounds` = (x_min, y_min, x_max, y_max); arrays [x][y][z]."""

    def __init__(self, bounds, config: MapConfig = MapConfig()):
        self.config = c = config
        x0, y0, x1, y1 = (float(b) for b in bounds)
        nx, ny = math.ceil((x1 - x0) / c.voxel_m - 1e-9), math.ceil((y1 - y0) / c.voxel_m - 1e-9)
        nz = math.ceil((c.ceiling_m - c.floor_m) / c.voxel_m - 1e-9)
        self.grid = GridSpec(lims=((x0, x0 + nx * c.voxel_m), (y0, y0 + ny * c.voxel_m),
                                   (c.floor_m, c.floor_m + nz * c.voxel_m)), voxel_m=c.voxel_m)
        self.dims = (nx, ny, nz)
        self.log_odds = np.zeros(self.dims, dtype=np.float32)
        self.observed = np.zeros(self.dims, dtype=bool)
        self.ground = np.zeros(self.dims, dtype=bool)      # observed ground returns
        self.predicted = np.zeros(self.dims, dtype=bool)
        self.kept_predicted = np.zeros(self.dims, dtype=bool)  # of `prediction_keep_classes`
        self.miss_streak = np.zeros(self.dims, dtype=np.uint8)  # covering insertions in a row without a voxel
        self.streak = np.zeros(self.dims, dtype=np.uint8)  # consecutive insertions that marked each voxel
        self.hit_count = np.zeros(self.dims, dtype=np.uint8)  # returns per voxel (saturating)
        # p(obstacle) of voxels a network found likely but not sure enough for its gate (0: none):
        # a price on driving there (`TrialConfig.prediction_risk_j_per_m`), never an obstacle
        self.likely = np.zeros(self.dims, dtype=np.float32)
        self.likely_streak = np.zeros(self.dims, dtype=np.uint8)
        # voxels a network is confident hold no obstacle: a landing may count them as seen free
        # (`TrialConfig.landing_clear_max_p`), nothing else reads them
        self.clear = np.zeros(self.dims, dtype=bool)
        self.clear_streak = np.zeros(self.dims, dtype=np.uint8)
        self._box_lo = self.grid.origin
        self._box_hi = self.grid.origin + np.array(self.dims) * c.voxel_m
        self.n_scans = 0

    # ---- observed layer -------------------------------------------------------------
    @property
    def kept(self) -> np.ndarray:
        """bool [X,Y,Z]: voxels that no miss can carve any more (`keep_after_hits`)."""
        k = self.config.keep_after_hits
        return self.hit_count >= k if k else np.zeros(self.dims, dtype=bool)

    @property
    def occupied(self) -> np.ndarray:
        return self.log_odds > 0

    def _flat(self, xyz: np.ndarray) -> np.ndarray:
        """Flat indices of world points inside the map (outside ones dropped)."""
        idx, inside = self.grid.index(xyz)
        idx = idx[inside]
        return np.ravel_multi_index((idx[:, 0], idx[:, 1], idx[:, 2]), self.dims)

    def _ray_exit_t(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Distance along each unit ray until it leaves the map box (slab method)."""
        return np.maximum(ray_box(origin, dirs, self._box_lo, self._box_hi, enter=False)[1], 0.0)

    def _traversed(self, origin: np.ndarray, dirs: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Flat indices of voxels sampled along rays origin + t * dirs, 0 < t < length."""
        step = self.config.step_fraction * self.config.voxel_m
        n = np.maximum(np.floor(lengths / step).astype(np.int64), 0)
        total = int(n.sum())
        if total == 0:
            return np.zeros(0, dtype=np.int64)
        # sample distances in voxel units, then per-axis voxel coordinates in float32 (the
        # integers involved stay below 2**24, so the float32 arithmetic is exact where it matters)
        ft = np.float32 if total < 2 ** 24 else np.float64
        first = np.repeat((np.cumsum(n) - n).astype(ft), n)
        t = np.arange(total, dtype=ft)
        t -= first
        t += ft(0.5)
        t *= ft(step / self.config.voxel_m)
        o = ((origin - self._box_lo) / self.config.voxel_m).astype(np.float32)
        itype = np.int32 if self.log_odds.size < 2 ** 31 else np.int64
        flat = inside = None
        for a, size in enumerate(self.dims):
            c = np.repeat(dirs[:, a].astype(np.float32), n)
            c *= t
            c += o[a]
            ok = c >= 0
            ok &= c < size
            inside = ok if inside is None else inside & ok
            if flat is None:
                flat = c.astype(itype)   # truncation is the floor for the c >= 0 that are kept
            else:
                flat *= size
                flat += c.astype(itype)
        return flat[inside]

    def update(self, scan) -> None:
        """Insert one `occnav.lidar.Scan` (points in the sensor frame, pose world <- sensor)."""
        c = self.config
        T = np.asarray(scan.pose, dtype=np.float64)
        origin = T[:3, 3]
        pts_s = np.asarray(scan.points, dtype=np.float64)[:, :3]
        hits_w = transform_points(T, pts_s)
        rng = np.linalg.norm(pts_s, axis=1)
        ok = rng > 1e-6
        dirs = rotate_rows(pts_s[ok] / rng[ok, None], T)
        lengths = np.minimum(rng[ok], self._ray_exit_t(origin, dirs))
        if c.free_range_m is not None:
            lengths = np.minimum(lengths, c.free_range_m)
        # stop half a voxel short of the return so the return's own voxel is not carved
        k, off = c.carve_stride, self.n_scans % c.carve_stride
        self.n_scans += 1
        free_parts = [self._traversed(origin, dirs[off::k], np.maximum(lengths[off::k] - 0.5 * c.voxel_m, 0.0))]
        miss = np.asarray(getattr(scan, "miss_dirs", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)[off::k]
        if c.carve_misses and len(miss):
            mdirs = rotate_rows(miss, T)
            mlen = np.minimum(float(scan.max_range_m), self._ray_exit_t(origin, mdirs))
            if c.free_range_m is not None:
                mlen = np.minimum(mlen, c.free_range_m)
            free_parts.append(self._traversed(origin, mdirs, mlen))
        is_ground = hits_w[:, 2] < c.ground_z_m
        n_vox = self.log_odds.size
        free = np.zeros(n_vox, dtype=bool)
        for part in free_parts:
            free[part] = True
        hit = np.zeros(n_vox, dtype=bool)
        hit[self._flat(hits_w[~is_ground])] = True
        ground_idx = self._flat(hits_w[is_ground])
        free &= ~hit
        if c.keep_after_hits:
            free &= self.hit_count.reshape(-1) < c.keep_after_hits
        # the sets as index lists, once: each boolean-mask read or write scans the whole map
        free_idx, hit_idx = np.flatnonzero(free), np.flatnonzero(hit)
        lo = self.log_odds.reshape(-1)
        lo[free_idx] = np.maximum(lo[free_idx] + c.miss_log_odds, c.min_log_odds)
        lo[hit_idx] = np.minimum(lo[hit_idx] + c.hit_log_odds, c.max_log_odds)
        hc = self.hit_count.reshape(-1)
        hc[hit_idx] = np.minimum(hc[hit_idx].astype(np.int16) + 1, 255).astype(np.uint8)
        obs = self.observed.reshape(-1)
        obs[free_idx] = True
        obs[hit_idx] = True
        obs[ground_idx] = True
        self.ground.reshape(-1)[ground_idx] = True

    # ---- predicted layer ------------------------------------------------------------
    def insert_prediction(self, labels: np.ndarray, grid: GridSpec = NAV_GRID, pose=(0.0, 0.0, 0.0, 0.0),
                          persistence: int = 1) -> int:
        """Add a local semantic grid (labels [X,Y,Z], grid frame at `pose`) to the predicted layer.

        A voxel is predicted once `persistence` consecutive insertions covering it marked it (1:
        at once; more: a voxel the network flickers on between cycles does not reach the planner).
        Returns the number of world voxels predicted occupied after the insertion.
        """
        c = self.config
        labels = np.asarray(labels)
        keep = labels > 0
        if c.predicted_exclude_classes:
            keep &= ~np.isin(labels, np.asarray(c.predicted_exclude_classes))
        idx = np.argwhere(keep)
        now = np.zeros(self.dims, dtype=bool)
        # of the classes kept until observed; None when none are (the default: no work per cycle)
        keep_now = np.zeros(self.dims, dtype=bool) if c.prediction_keep_classes else None
        if len(idx):
            centres = grid.origin + (idx + 0.5) * grid.voxel_m
            world = transform_points(pose_matrix(*pose), centres)
            above = world[:, 2] >= c.ground_z_m
            now.reshape(-1)[self._flat(world[above])] = True
            if keep_now is not None:
                kept_cls = np.isin(labels[keep], [CLASS_ID[n] for n in c.prediction_keep_classes])
                keep_now.reshape(-1)[self._flat(world[above & kept_cls])] = True
        # the voxels this insertion speaks for: a streak breaks only where it saw nothing there
        covered = self._covered(grid, pose, now)
        hold = c.prediction_hold_cycles
        if hold > 1:
            missed = covered & ~now
            self.miss_streak[now] = 0
            self.miss_streak[missed] = np.minimum(self.miss_streak[missed].astype(np.int16) + 1, 255)
            # in the layer, marked again or not yet missed `hold` times in a row: it stays
            stays = self.predicted & (now | (missed & (self.miss_streak < hold)))
        self.streak[covered & ~now] = 0
        self.streak[now] = np.minimum(self.streak[now].astype(np.int16) + 1, 255)
        self.predicted[covered] = self.streak[covered] >= persistence
        if hold > 1:
            self.predicted |= stays
        if keep_now is not None:
            self.kept_predicted |= self.predicted & keep_now
            self.predicted |= self.kept_predicted
        return int(self.predicted.sum())

    def _covered(self, grid: GridSpec, pose, now: np.ndarray) -> np.ndarray:
        """bool [X,Y,Z]: the voxels one insertion speaks for under the prediction policy."""
        policy = self.config.prediction_policy
        if policy == "replace":
            return np.ones(self.dims, dtype=bool)
        if policy == "window":
            return np.broadcast_to(self.window_columns(grid, pose)[:, :, None], self.dims) | now
        return now   # accumulate: nothing is ever taken back

    def insert_likely(self, p: np.ndarray, grid: GridSpec = NAV_GRID, pose=(0.0, 0.0, 0.0, 0.0),
                      persistence: int = 1) -> int:
        """Add a local grid of p(obstacle) [X,Y,Z] (0 where a voxel is not likely) to the likely
        layer. A voxel enters once `persistence` consecutive insertions marked it, and then stays,
        at the largest p it was given, until the scans observe it (`likely_obstacles`) or the robot
        or goal clears it: unlike the predicted layer it is never replaced by the next window. Its
        price decides which route the robot tracks, and a price that comes and goes with each
        cycle's guesses (p near the floor, a window that turns with the robot) made it turn back
        and forth between routes. Where several local voxels fall in one map voxel the largest p
        counts. Returns the number of likely map voxels."""
        p = np.asarray(p, dtype=np.float32)
        idx = np.argwhere(p > 0)
        now = np.zeros(self.dims, dtype=np.float32)
        if len(idx):
            world = transform_points(pose_matrix(*pose), grid.origin + (idx + 0.5) * grid.voxel_m)
            keep = world[:, 2] >= self.config.ground_z_m
            vals = p[tuple(idx[keep].T)]
            cells, inside = self.grid.index(world[keep])
            flat = np.ravel_multi_index(tuple(cells[inside].T), self.dims)
            np.maximum.at(now.reshape(-1), flat, vals[inside])
        marked = now > 0
        covered = self._covered(grid, pose, marked)
        self.likely_streak[covered & ~marked] = 0
        self.likely_streak[marked] = np.minimum(self.likely_streak[marked].astype(np.int16) + 1, 255)
        enter = marked & (self.likely_streak >= persistence)
        self.likely[enter] = np.maximum(self.likely[enter], now[enter])
        return int((self.likely > 0).sum())

    def insert_clear(self, clear: np.ndarray, grid: GridSpec = NAV_GRID, pose=(0.0, 0.0, 0.0, 0.0),
                     persistence: int = 1) -> int:
        """Add a local bool grid [X,Y,Z] of voxels a network called clear (p(obstacle) below
        `TrialConfig.landing_clear_max_p`) to the clear layer, the ground layer included (a
        landing stands on it). A map voxel is marked only if every local voxel falling in it was
        called clear; it enters after `persistence` consecutive insertions marked it and leaves
        as soon as one covering it does not, as the predicted layer does (a word about free space
        that the next cycle withdraws is not kept). Returns the number of clear map voxels."""
        clear = np.asarray(clear, dtype=bool)
        idx = np.argwhere(np.ones(clear.shape, dtype=bool))
        world = transform_points(pose_matrix(*pose), grid.origin + (idx + 0.5) * grid.voxel_m)
        cells, inside = self.grid.index(world)
        flat = np.ravel_multi_index(tuple(cells[inside].T), self.dims)
        said = clear.reshape(-1)[inside]
        yes = np.zeros(self.dims, dtype=bool)
        no = np.zeros(self.dims, dtype=bool)
        yes.reshape(-1)[flat[said]] = True
        no.reshape(-1)[flat[~said]] = True
        now = yes & ~no
        covered = self._covered(grid, pose, now)
        self.clear_streak[covered & ~now] = 0
        self.clear_streak[now] = np.minimum(self.clear_streak[now].astype(np.int16) + 1, 255)
        self.clear[covered] = self.clear_streak[covered] >= persistence
        return int(self.clear.sum())

    def clear_unknown(self) -> np.ndarray:
        """bool [X,Y,Z]: the clear layer where the map knows nothing (no observation, no
        predicted obstacle): the only voxels its word can change."""
        return self.clear & ~self.observed & ~self.occupied & ~self.predicted

    def likely_obstacles(self) -> np.ndarray:
        """float [X,Y,Z]: the likely layer where no obstacle is predicted and, as for predictions
        (`observed_wins`), nothing was observed: there the map itself decides."""
        decided = self.predicted | self.observed if self.config.observed_wins else self.predicted | self.occupied
        return np.where(decided, np.float32(0), self.likely)

    def window_columns(self, grid: GridSpec = NAV_GRID, pose=(0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
        """bool [X, Y]: map columns whose centre lies inside the local grid's horizontal
        footprint at `pose` (the region one perception cycle covers)."""
        x, y, _, yaw = pose
        (lx0, lx1), (ly0, ly1) = grid.lims[0], grid.lims[1]
        corners = np.array([[lx0, ly0], [lx0, ly1], [lx1, ly0], [lx1, ly1]])
        cy, sy = math.cos(yaw), math.sin(yaw)
        wx = x + cy * corners[:, 0] - sy * corners[:, 1]
        wy = y + sy * corners[:, 0] + cy * corners[:, 1]
        g, v = self.grid, self.config.voxel_m
        out = np.zeros(self.dims[:2], dtype=bool)
        i0, i1 = (np.clip(np.floor((np.array([wx.min(), wx.max()]) - g.origin[0]) / v).astype(int) + [0, 1], 0, self.dims[0]))
        j0, j1 = (np.clip(np.floor((np.array([wy.min(), wy.max()]) - g.origin[1]) / v).astype(int) + [0, 1], 0, self.dims[1]))
        if i1 <= i0 or j1 <= j0:
            return out
        cx = g.origin[0] + (np.arange(i0, i1) + 0.5) * v - x
        cyy = g.origin[1] + (np.arange(j0, j1) + 0.5) * v - y
        u = cy * cx[:, None] + sy * cyy[None, :]       # local x of each column centre
        w = -sy * cx[:, None] + cy * cyy[None, :]      # local y
        out[i0:i1, j0:j1] = (u >= lx0) & (u < lx1) & (w >= ly0) & (w < ly1)
        return out

    def clear_predicted_near(self, xy, radius_m: float) -> None:
        """Drop predicted voxels whose column centre lies within `radius_m` (horizontally) of
        `xy`: where the robot stands and the goal, which a prediction must never cover (likely
        voxels too: they would price the goal's own column)."""
        if radius_m <= 0:
            return
        g, v = self.grid, self.config.voxel_m
        xy = np.asarray(xy, dtype=np.float64)[:2]
        lo = np.maximum(np.floor((xy - radius_m - g.origin[:2]) / v).astype(int), 0)
        hi = np.minimum(np.ceil((xy + radius_m - g.origin[:2]) / v).astype(int), self.dims[:2])
        if np.any(hi <= lo):
            return
        xs = g.origin[0] + (np.arange(lo[0], hi[0]) + 0.5) * v
        ys = g.origin[1] + (np.arange(lo[1], hi[1]) + 0.5) * v
        near = (xs[:, None] - xy[0]) ** 2 + (ys[None, :] - xy[1]) ** 2 < radius_m ** 2
        self.predicted[lo[0]:hi[0], lo[1]:hi[1], :] &= ~near[:, :, None]
        self.kept_predicted[lo[0]:hi[0], lo[1]:hi[1], :] &= ~near[:, :, None]
        self.likely[lo[0]:hi[0], lo[1]:hi[1], :] *= ~near[:, :, None]

    def obstacles_near(self, xyz, radius_m: float, height_m: float) -> tuple[int, int]:
        """(observed, predicted) obstacle voxels whose centres lie within `radius_m` horizontally
        of `xyz` and whose layers overlap [z, z + `height_m`): what blocks a body standing there
        (the planning log says which of the two invalidated a path)."""
        g, v = self.grid, self.config.voxel_m
        p = np.asarray(xyz, dtype=np.float64)[:3]
        lo = np.maximum(np.floor((p - [radius_m, radius_m, 0.0] - g.origin) / v).astype(int), 0)
        hi = np.minimum(np.ceil((p + [radius_m, radius_m, height_m] - g.origin) / v).astype(int), self.dims)
        if np.any(hi <= lo):
            return 0, 0
        xs = g.origin[0] + (np.arange(lo[0], hi[0]) + 0.5) * v
        ys = g.origin[1] + (np.arange(lo[1], hi[1]) + 0.5) * v
        zs = g.origin[2] + (np.arange(lo[2], hi[2]) + 0.5) * v
        near = ((xs[:, None] - p[0]) ** 2 + (ys[None, :] - p[1]) ** 2 < radius_m ** 2)[:, :, None] \
            & ((zs + 0.5 * v > p[2] + 1e-9) & (zs - 0.5 * v < p[2] + height_m - 1e-9))[None, None, :]
        box = tuple(slice(a, b) for a, b in zip(lo, hi))
        return int((self.occupied[box] & near).sum()), int((self.predicted_obstacles()[box] & near).sum())

    # ---- outputs --------------------------------------------------------------------
    def predicted_obstacles(self) -> np.ndarray:
        """bool [X,Y,Z]: the predicted voxels the planner's map takes as obstacles."""
        return self.predicted & ~self.observed if self.config.observed_wins else self.predicted

    def planner_grid(self, unknown_policy: str = "keep",
                     with_predictions: bool = True) -> tuple[np.ndarray, tuple[float, float, float], float]:
        """int8 [X,Y,Z] FREE/OCCUPIED/UNKNOWN for `planners.PlanRequest`, its origin and voxel_m.

        `unknown_policy`: "keep" leaves UNKNOWN for the planner's own policy; "free" or
        "occupied" resolve it here. `with_predictions=False`: the observed map alone.
        """
        g = np.full(self.dims, UNKNOWN, dtype=np.int8)
        g[self.observed] = FREE
        g[self.occupied] = OCCUPIED
        if with_predictions:
            g[self.predicted_obstacles()] = OCCUPIED
        if unknown_policy == "free":
            g[g == UNKNOWN] = FREE
        elif unknown_policy == "occupied":
            g[g == UNKNOWN] = OCCUPIED
        elif unknown_policy != "keep":
            raise ConfigError(None, "unknown_policy", f"must be keep, free or occupied, got {unknown_policy!r}")
        return g, tuple(float(v) for v in self.grid.origin), self.config.voxel_m

    def local_input(self, scan, grid: GridSpec = NAV_GRID,
                    input_mode: str | None = None) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Perception input in the local grid below the sensor; `input_mode` (scan or
        accumulated) overrides the config's ("auto" and None: the config's, auto = scan).

        Returns (points_grid [N,4] float32 in the grid frame, occupancy bool [X,Y,Z], grid pose).
        """
        mode = input_mode if input_mode not in (None, "auto") else self.config.input_mode
        T = np.asarray(scan.pose, dtype=np.float64)
        pose = grid_pose_of(T)
        h = T[2, 3]  # sensor height above the grid origin (flat ground at z = 0)
        pts = np.asarray(scan.points, dtype=np.float32).copy()
        pts[:, 2] += np.float32(h)
        occ = np.zeros(grid.dims, dtype=bool)
        if mode in ("scan", "auto"):
            idx, inside = grid.index(pts[:, :3])
        else:
            src = np.argwhere(self.occupied | self.ground)
            world = self.grid.origin + (src + 0.5) * self.config.voxel_m
            local = transform_points(np.linalg.inv(pose_matrix(*pose)), world)
            idx, inside = grid.index(local)
        idx = idx[inside]
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        return pts, occ, pose
