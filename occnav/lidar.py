"""A spinning multi-beam LiDAR on pybullet's `rayTestBatch`.

Frames: the *sensor frame* is the robot frame translated by the mount offset (the robot
never rolls or pitches, so it is gravity-aligned, x along the heading). `Scan.pose` is the
4x4 world <- sensor transform; points are in the sensor frame.

Each ray starts at the minimum range, so the robot's own body (inside that radius) is
never hit; ids in `exclude_ids` are filtered as well, as neither hits nor misses.

`scan(..., intensity=False)` leaves the intensity column NaN and skips reading the hit normals
from pybullet's results: a trial's 10 Hz mapping scans feed only the map, which reads the
points' xyz, and the normals' parsing and the intensity model are 10-25 % of a scan's time.

Intensity model (documented, not physical calibration): a Lambertian return attenuated with
range, `intensity = |cos(incidence)| * exp(-ATTENUATION_PER_M * range_m)`, in [0, 1]; the
incidence angle is between the ray and the hit surface's normal.

pybullet facts this relies on (reference notes section 3, bullet3#4215): a numpy batch of
16384 rays silently returns nothing, so rays go in chunks of at most 16383; `numThreads`
speeds a batch 1.3-1.8x with 2 threads (use 1 inside a process pool).
"""
from __future__ import annotations

import gc
import math
from dataclasses import dataclass, field, replace
from itertools import chain
from operator import itemgetter

import numpy as np
import pybullet as p

from occnav.errors import ConfigError
from occnav.grid import pose_matrix, transform_points
from occnav.rays import libm, ray_box, rotate_rows, row_dot

MAX_RAYS_PER_BATCH = 16383
_ID, _FRAC, _NORMAL = itemgetter(0), itemgetter(2), itemgetter(4)  # fields of a rayTestBatch result
ATTENUATION_PER_M = 0.04  # intensity falls to ~0.3 at 30 m
AABB_PAD_M = 0.05  # beyond Bullet's collision margin, so surfaces on the box's boundary are hit


@dataclass(frozen=True)
class LidarConfig:
    beams: int = 16
    vfov: tuple[float, float] = (-15.0, 15.0)     # elevation of the lowest and highest beam, degrees
    h_res: int = 1800                             # azimuth steps per revolution
    range_m: tuple[float, float] = (0.5, 30.0)    # min, max
    mount: tuple[float, float, float] = (0.0, 0.0, 0.4)  # sensor offset in the robot frame, m
    range_noise_std_m: float = 0.0
    dropout_prob: float = 0.0
    num_threads: int = 2
    clip_to_scene: bool = True  # cut rays at the scene's bounding box (same result, faster)

    def __post_init__(self):
        checks = {
            "beams": self.beams >= 1,
            "h_res": self.h_res >= 1,
            "vfov": len(self.vfov) == 2 and -90.0 <= self.vfov[0] <= self.vfov[1] <= 90.0,
            "range_m": len(self.range_m) == 2 and 0.0 <= self.range_m[0] < self.range_m[1],
            "mount": len(self.mount) == 3,
            "range_noise_std_m": self.range_noise_std_m >= 0.0,
            "dropout_prob": 0.0 <= self.dropout_prob < 1.0,
            "num_threads": self.num_threads >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(None, f"lidar.{name}", f"invalid value {getattr(self, name)!r}")

    @property
    def n_rays(self) -> int:
        return self.beams * self.h_res

    @property
    def min_range_m(self) -> float:
        return float(self.range_m[0])

    @property
    def max_range_m(self) -> float:
        return float(self.range_m[1])

    def with_(self, **changes) -> "LidarConfig":
        return replace(self, **changes)

    def sensor_pose(self, x: float, y: float, z: float, yaw: float) -> np.ndarray:
        """world <- sensor for a robot whose bottom centre is at (x, y, z) with heading yaw."""
        T = pose_matrix(x, y, z, yaw)
        T[:3, 3] = T[:3, 3] + rotate_rows(np.asarray(self.mount, dtype=np.float64)[None], T)[0]
        return T


# Velodyne VLP-16: 16 beams over +-15 deg; its real 100 m range is capped at 30 m, beyond
# the largest generated world's half-diagonal that matters for a 25.6 m local grid.
VLP16 = LidarConfig(beams=16, vfov=(-15.0, 15.0), h_res=1800, range_m=(0.5, 30.0))
# Velodyne HDL-64E (SemanticKITTI's sensor): 64 beams from +2 to -24.8 deg, ~0.17 deg azimuth.
HDL64 = LidarConfig(beams=64, vfov=(-24.8, 2.0), h_res=2048, range_m=(0.5, 50.0))


def ray_directions(config: LidarConfig) -> np.ndarray:
    """[beams * h_res, 3] unit vectors in the sensor frame, beam-major (row b, azimuth a)."""
    elev = np.deg2rad(np.linspace(config.vfov[0], config.vfov[1], config.beams))
    azim = np.arange(config.h_res) * (2.0 * np.pi / config.h_res)
    el, az = np.meshgrid(elev, azim, indexing="ij")
    cos_el, cos_az = libm(math.cos, el), libm(math.cos, az)   # libm: the same bits on any CPU
    d = np.stack([cos_el * cos_az, cos_el * libm(math.sin, az), libm(math.sin, el)], axis=-1)
    return d.reshape(-1, 3)


@dataclass
class Scan:
    points: np.ndarray      # [N, 4] float32, sensor frame: x, y, z, intensity
    labels: np.ndarray      # [N] uint8 learning ids (0 for bodies without a class)
    pose: np.ndarray        # [4, 4] world <- sensor
    miss_dirs: np.ndarray   # [M, 3] float32 sensor-frame unit vectors of rays without a return
    max_range_m: float
    body_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # [N] pybullet id of each hit

    def points_world(self) -> np.ndarray:
        """[N, 3] float64 hit positions in the world frame."""
        return transform_points(self.pose, self.points[:, :3])

    @property
    def origin(self) -> np.ndarray:
        return self.pose[:3, 3].copy()


class Lidar:
    def __init__(self, config: LidarConfig = VLP16):
        self.config = config
        self.directions = ray_directions(config)  # once per config: scans only rotate them
        self._aabb_key = self._aabb = None

    def _scene_box(self, client_id: int, body_class: dict[int, int], exclude_ids):
        """The scene AABB, cached per (client, body_class mapping, exclusions): the world's
        bodies are static during a trial. The cache holds the mapping itself and compares it by
        identity and content, so a world rebuilt into a new BuiltWorld is never served a stale box."""
        key = (client_id, tuple(sorted(body_class.items())), tuple(sorted(exclude_ids)))
        if self._aabb_key is None or self._aabb_key[0] is not body_class or self._aabb_key[1] != key:
            self._aabb = _scene_aabb(client_id, body_class, exclude_ids)
            self._aabb_key = (body_class, key)
        return self._aabb

    def scan(self, client_id: int, sensor_pose_4x4: np.ndarray, rng: np.random.Generator,
             body_class: dict[int, int], exclude_ids=(), intensity: bool = True) -> Scan:
        cfg = self.config
        T = np.asarray(sensor_pose_4x4, dtype=np.float64)
        dirs_w = rotate_rows(self.directions, T)
        origin = T[:3, 3]
        # Bullet narrow-phases every box a ray's AABB path crosses, closest hit or not, so
        # rays are cut where they leave the scene's bounding box and rays that cannot meet
        # it are misses without casting (a 2x saving for the upper beams in typical worlds).
        if cfg.clip_to_scene:
            far_m = _exit_range(origin, dirs_w, self._scene_box(client_id, body_class, exclude_ids),
                                cfg.min_range_m, cfg.max_range_m)
        else:
            far_m = np.full(len(dirs_w), cfg.max_range_m)
        cast = far_m > cfg.min_range_m
        ids = np.full(len(dirs_w), -1, dtype=np.int64)
        fracs = np.ones(len(dirs_w))
        starts = origin + dirs_w[cast] * cfg.min_range_m
        ends = origin + dirs_w[cast] * far_m[cast, None]
        ids[cast], fracs[cast], cast_normals = cast_rays(client_id, starts, ends, cfg.num_threads, intensity)
        ranges = cfg.min_range_m + fracs * (far_m - cfg.min_range_m)

        hit = ids >= 0
        excluded = np.isin(ids, np.asarray(list(exclude_ids), dtype=np.int64)) if len(exclude_ids) else np.zeros_like(hit)
        # A dropped return says nothing about free space, so it is neither a hit nor a miss.
        dropped = rng.random(len(ids)) < cfg.dropout_prob if cfg.dropout_prob > 0 else np.zeros_like(hit)
        keep_hit = hit & ~excluded & ~dropped
        miss = ~hit & ~dropped

        r = ranges[keep_hit]
        if cfg.range_noise_std_m > 0:
            r = np.clip(r + rng.normal(0.0, cfg.range_noise_std_m, size=r.shape), cfg.min_range_m, cfg.max_range_m)
        d = self.directions[keep_hit]
        if intensity:
            normals = np.zeros((len(dirs_w), 3))
            normals[cast] = cast_normals
            cos_inc = np.abs(row_dot(dirs_w[keep_hit], normals[keep_hit]))
            value = np.clip(cos_inc, 0.0, 1.0) * libm(math.exp, -ATTENUATION_PER_M * r)
        else:
            value = np.full(len(r), np.nan)
        points = np.concatenate([d * r[:, None], value[:, None]], axis=1).astype(np.float32)

        hit_ids = ids[keep_hit]
        labels = _class_lut(body_class, hit_ids)
        return Scan(points=points, labels=labels, pose=T.copy(),
                    miss_dirs=self.directions[miss].astype(np.float32),
                    max_range_m=cfg.max_range_m, body_ids=hit_ids.astype(np.int32))


def cast_rays(client_id: int, starts: np.ndarray, ends: np.ndarray, num_threads: int = 2,
              with_normals: bool = True):
    """rayTestBatch in chunks; returns body ids [R] (-1 = miss), hit fractions [R], world
    normals [R, 3] (None without `with_normals`)."""
    n = len(starts)
    ids = np.empty(n, dtype=np.int64)
    fracs = np.empty(n, dtype=np.float64)
    normals = np.empty((n, 3), dtype=np.float64) if with_normals else None
    # pybullet answers with a few Python tuples per ray, ~30k tracked allocations a scan that
    # set off dozens of garbage collections over the process's ~200k objects (torch's among
    # them); none can free anything here, so the collector waits until the results are parsed
    # (10-15 % of a mapping scan's time)
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        _cast_chunks(client_id, starts, ends, num_threads, ids, fracs, normals)
    finally:
        if was_enabled:
            gc.enable()
    return ids, fracs, normals


def _cast_chunks(client_id, starts, ends, num_threads, ids, fracs, normals) -> None:
    n = len(starts)
    for lo in range(0, n, MAX_RAYS_PER_BATCH):
        hi = min(lo + MAX_RAYS_PER_BATCH, n)
        res = p.rayTestBatch(np.ascontiguousarray(starts[lo:hi]), np.ascontiguousarray(ends[lo:hi]),
                             numThreads=num_threads, physicsClientId=client_id)
        if len(res) != hi - lo:  # the silent-empty failure mode must never pass unnoticed
            raise RuntimeError(f"rayTestBatch returned {len(res)} results for {hi - lo} rays")
        # fromiter over itemgetters parses the result tuples ~2x faster than zip(*res)
        m = hi - lo
        ids[lo:hi] = np.fromiter(map(_ID, res), np.int64, m)
        fracs[lo:hi] = np.fromiter(map(_FRAC, res), np.float64, m)
        if normals is not None:
            normals[lo:hi] = np.fromiter(chain.from_iterable(map(_NORMAL, res)), np.float64, 3 * m).reshape(m, 3)


def _class_lut(body_class: dict[int, int], ids: np.ndarray) -> np.ndarray:
    if len(ids) == 0:
        return np.zeros(0, np.uint8)
    size = max(int(ids.max()), max(body_class, default=0)) + 1
    lut = np.zeros(size, dtype=np.uint8)
    for bid, cls in body_class.items():
        if bid >= 0:
            lut[bid] = cls
    return lut[ids]


def _scene_aabb(client_id: int, body_class: dict[int, int], exclude_ids) -> tuple[np.ndarray, np.ndarray]:
    """Union of the world bodies' AABBs; a level plane spans only its height in z, and its
    +-1e30 extent in x and y becomes +-inf.

    `Lidar` caches it per world (`Lidar._scene_box`).
    """
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    skip = set(exclude_ids)
    for bid in body_class:
        if bid in skip:
            continue
        a, b = p.getAABB(bid, physicsClientId=client_id)
        if a[2] < -1e20:
            a, b = _plane_box(client_id, bid, a, b)
        lo = np.minimum(lo, a)
        hi = np.maximum(hi, b)
    lo = np.where(lo < -1e20, -np.inf, lo - AABB_PAD_M)
    hi = np.where(hi > 1e20, np.inf, hi + AABB_PAD_M)
    return lo, hi


def _plane_box(client_id: int, bid: int, a, b):
    """A level GEOM_PLANE's AABB is +-1e30 on every axis, which would switch clipping off;
    as a surface it only spans its own height in z (a ray from above hits it there)."""
    shapes = p.getCollisionShapeData(bid, -1, physicsClientId=client_id)
    pos, orn = p.getBasePositionAndOrientation(bid, physicsClientId=client_id)
    if len(shapes) == 1 and shapes[0][2] == p.GEOM_PLANE and np.allclose(shapes[0][3], (0, 0, 1)) \
            and np.allclose(shapes[0][6], (0, 0, 0, 1)) and np.allclose(orn, (0, 0, 0, 1)):
        z = pos[2] + shapes[0][5][2]
        return (a[0], a[1], z), (b[0], b[1], z)
    return a, b


def _exit_range(origin: np.ndarray, dirs: np.ndarray, aabb, min_m: float, max_m: float) -> np.ndarray:
    """[R] distance at which each ray leaves the AABB (slab method), capped at max_m;
    min_m where the ray never meets it beyond min_m (nothing to cast)."""
    lo, hi = aabb
    if not np.all(lo <= hi):  # no bodies
        return np.full(len(dirs), min_m)
    t_enter, t_exit = ray_box(origin, dirs, lo, hi)
    t_exit = np.minimum(t_exit, max_m)
    usable = t_exit > np.maximum(t_enter, min_m)
    return np.where(usable, t_exit, min_m)
