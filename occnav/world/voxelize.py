"""Ground-truth voxelizer: the class of every voxel of a grid placed anywhere in a world.

Rules (exact, so that tests can count voxels):
- A voxel takes an object's class when its *centre* lies inside the primitive or on its surface
  (1e-6 m tolerance). Later objects overwrite earlier ones.
- The ground plane is infinite: every voxel whose lower face is below world z = 0 gets
  `spec.ground` (in `NAV_GRID` posed at z = 0 that is layer 0, spanning -0.1..0.1 m).
- Ground-like objects (top <= 0.1 m: sidewalks, terrain patches) are too thin to contain a voxel
  centre, so they use *overlap* in z instead: a voxel whose centre is inside their footprint and
  whose z interval overlaps theirs takes their class. They are painted right after the ground
  and before all other objects, so a car parked on a sidewalk keeps its class in layer 0.
- Objects win over the ground.
- Thin primitives keep a *core* (so a 0.08 m pole between voxel centres is not lost): on top of
  the centre rule, a primitive that could miss every voxel centre also takes the voxels that
  contain its core, in the same paint order. Thin means: a cylinder of radius < voxel/sqrt(2),
  a sphere of radius < voxel*sqrt(3)/2, a box whose x or y extent (own axes) is < voxel*sqrt(2);
  plus any object whose centre-rule z range is empty (thinner than a voxel in z).
  Core in xy: a cylinder's or sphere's axis point; a box's mid-surface samples: coordinate 0
  along each thin own axis, and along each other own axis the midpoints of equal steps of at
  most voxel/4 over its extent. Core in z: the centre rule's layers, or where those are none,
  the layer containing the centre (a sphere's core is the voxel containing its centre).
  For thick primitives the centre rule already contains these voxels, so nothing changes there.

Speed: objects are culled against the grid by their grid-frame bounding boxes (all at once),
and each survivor is evaluated only on the sub-block of voxels inside its box. That index range
already decides z for boxes and cylinders, and decides everything for a box turned by a
multiple of 90 degrees against the grid (a slice assignment); other boxes and cylinders need a
2D xy test broadcast along z, spheres the 3D one. A thin object paints its core with one
fancy-indexed assignment; a thin cylinder whose axis voxel's centre already lies in its disc
(most trunks) skips it, since the centre rule painted that column.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from occnav.errors import ConfigError
from occnav.grid import GridSpec
from occnav.world.spec import WorldSpec

_EPS = 1e-6
MAX_GRID_VOXELS = 256_000_000  # uint8: 256 MB; the 200 m world limit at 0.2 m voxels needs 16 M
_BOX, _CYL, _SPH = 0, 1, 2
_SHAPE_CODE = {"box": _BOX, "cylinder": _CYL, "sphere": _SPH}
_THIN_CYL, _THIN_SPH, _THIN_BOX = 1 / math.sqrt(2), math.sqrt(3) / 2, math.sqrt(2)  # x voxel_m


@lru_cache(maxsize=16)
def _compiled(spec: WorldSpec) -> dict[str, np.ndarray]:
    """Per-object arrays in paint order (ground-like first), cached per spec."""
    order = [i for i, o in enumerate(spec.objects) if o.ground_like]
    order += [i for i, o in enumerate(spec.objects) if not o.ground_like]
    objs = [spec.objects[i] for i in order]
    n = len(objs)
    half = np.zeros((n, 3))
    for k, o in enumerate(objs):
        half[k] = np.asarray(o.size) / 2 if o.shape == "box" else (o.radius, o.radius, o.half_height)
    shape = np.array([_SHAPE_CODE[o.shape] for o in objs], dtype=np.int64)
    return {
        "shape": shape,
        "cls": np.array([o.class_id for o in objs], dtype=np.uint8),
        "center": np.array([o.center for o in objs], dtype=np.float64).reshape(n, 3),
        "half": half,
        "yaw": np.array([o.yaw if o.shape == "box" else 0.0 for o in objs], dtype=np.float64),
        "flat": np.array([o.ground_like for o in objs], dtype=bool),
    }


def _index_ranges(lo_g: np.ndarray, hi_g: np.ndarray, origin: np.ndarray, voxel_m: float,
                  dims: np.ndarray, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index ranges [a, b) [N, 3] of the voxels whose centres lie in grid-frame boxes (with the
    same tolerance as the shape tests, so that the range alone decides an axis when it can)."""
    tol = _EPS / voxel_m
    a = np.ceil((lo_g - origin) / voxel_m - 0.5 - tol).astype(np.int64)
    b = np.floor((hi_g - origin) / voxel_m - 0.5 + tol).astype(np.int64) + 1
    # ground-like objects overlap in z: any voxel whose interval meets theirs (strictly)
    a[flat, 2] = np.floor((lo_g[flat, 2] - origin[2]) / voxel_m).astype(np.int64)
    b[flat, 2] = np.ceil((hi_g[flat, 2] - origin[2]) / voxel_m).astype(np.int64)
    return a, b


def _core_xy(shape: int, half: np.ndarray, d: float, v: float) -> np.ndarray:
    """[S, 2] core sample points of one thin object relative to its centre, grid-frame xy."""
    if shape != _BOX:
        return np.zeros((1, 2))
    axes = []
    for h in half[:2]:
        if 2 * h < _THIN_BOX * v:
            axes.append(np.zeros(1))
        else:
            n = int(math.ceil(2 * h / (v / 4)))
            axes.append(-h + (np.arange(n) + 0.5) * (2 * h / n))
    lx, ly = (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))
    c, s = math.cos(d), math.sin(d)
    return np.stack([c * lx - s * ly, s * lx + c * ly], 1)


def voxelize(spec: WorldSpec, grid: GridSpec, pose=(0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """uint8 [X, Y, Z] learning ids of `grid` placed at `pose` = (x, y, z, yaw) in the world
    (world <- grid: turn by yaw about z, then translate); 0 = empty."""
    tx, ty, tz, yaw = (float(p) for p in pose)
    dims = np.array(grid.dims, dtype=np.int64)
    origin, v = grid.origin, grid.voxel_m
    labels = np.zeros(tuple(dims), dtype=np.uint8)
    ground_layers = origin[2] + np.arange(dims[2]) * v + tz < -1e-9
    labels[:, :, ground_layers] = spec.ground_id
    if not spec.objects:
        return labels
    t = _compiled(spec)
    c, s = math.cos(yaw), math.sin(yaw)
    # objects in the grid frame: centre, yaw relative to the grid, grid-axis-aligned half extents
    rel = t["center"][:, :2] - (tx, ty)
    gc = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], t["center"][:, 2] - tz], 1)
    d = t["yaw"] - yaw
    cd, sd = np.cos(d), np.sin(d)
    half = t["half"]
    ext = np.stack([np.abs(cd) * half[:, 0] + np.abs(sd) * half[:, 1],
                    np.abs(sd) * half[:, 0] + np.abs(cd) * half[:, 1], half[:, 2]], 1)
    a_raw, b_raw = _index_ranges(gc - ext, gc + ext, origin, v, dims, t["flat"])
    a, b = np.clip(a_raw, 0, dims), np.clip(b_raw, 0, dims)
    # thin objects (see the module docstring) also paint their core
    shp = t["shape"]
    thin_z = b_raw[:, 2] <= a_raw[:, 2]
    thin = thin_z | np.where(shp == _CYL, half[:, 0] < _THIN_CYL * v,
                             np.where(shp == _SPH, half[:, 0] < _THIN_SPH * v,
                                      2 * np.minimum(half[:, 0], half[:, 1]) < _THIN_BOX * v))
    # core z layers: the centre rule's, else (and always for spheres) the one holding the centre
    kc = np.floor((gc[:, 2] - origin[2]) / v).astype(np.int64)
    use_c = thin_z | (shp == _SPH)
    za = np.clip(np.where(use_c, kc, a_raw[:, 2]), 0, dims[2])
    zb = np.clip(np.where(use_c, kc + 1, b_raw[:, 2]), 0, dims[2])
    lo_ov = np.floor((gc - ext - origin) / v).astype(np.int64)
    hi_ov = np.floor((gc + ext - origin) / v).astype(np.int64)
    core = thin & (zb > za) & np.all((hi_ov[:, :2] >= 0) & (lo_ov[:, :2] < dims[:2]), axis=1)
    # a cylinder whose axis voxel's centre lies in its disc already has its core: skip it
    axis_c = origin[:2] + (np.floor((gc[:, :2] - origin[:2]) / v) + 0.5) * v
    covered = (shp == _CYL) & ~thin_z & (((axis_c - gc[:, :2]) ** 2).sum(1) <= half[:, 0] ** 2)
    core &= ~covered
    has_block = np.all(b > a, axis=1)
    # a box turned by a multiple of 90 degrees against the grid is exactly its index range
    aligned = (np.minimum(np.abs(cd), np.abs(sd)) < 1e-9) & (t["shape"] == _BOX)
    gx_all = origin[0] + (np.arange(dims[0]) + 0.5) * v
    gy_all = origin[1] + (np.arange(dims[1]) + 0.5) * v
    gz_all = origin[2] + (np.arange(dims[2]) + 0.5) * v
    for k in np.flatnonzero(has_block | core):
        cls = t["cls"][k]
        if has_block[k]:
            _paint_centre_rule(labels, k, a[k], b[k], t, gc, half, cd, sd, aligned, gx_all, gy_all, gz_all, cls)
        if core[k]:
            pts = gc[k, :2] + _core_xy(int(shp[k]), half[k], float(d[k]), v)
            ij = np.floor((pts - origin[:2]) / v).astype(np.int64)
            ij = ij[np.all((ij >= 0) & (ij < dims[:2]), axis=1)]
            labels[ij[:, 0, None], ij[:, 1, None], np.arange(za[k], zb[k])[None, :]] = cls
    return labels


def _paint_centre_rule(labels, k, a, b, t, gc, half, cd, sd, aligned, gx_all, gy_all, gz_all, cls) -> None:
    """Paint object k on the voxels whose centres lie inside it (index block [a, b))."""
    (i0, j0, k0), (i1, j1, k1) = a, b
    block = labels[i0:i1, j0:j1, k0:k1]
    if aligned[k]:
        block[...] = cls
        return
    # the z range is exact for boxes and cylinders (and ground-like overlap); xy needs a test
    ux = gx_all[i0:i1, None] - gc[k, 0]
    uy = gy_all[None, j0:j1] - gc[k, 1]
    hx, hy, hz = half[k]
    shape = t["shape"][k]
    if shape == _BOX:
        m2 = (np.abs(cd[k] * ux + sd[k] * uy) <= hx + _EPS) & (np.abs(cd[k] * uy - sd[k] * ux) <= hy + _EPS)
        mask = np.broadcast_to(m2[:, :, None], block.shape)
    elif shape == _CYL:
        m2 = ux * ux + uy * uy <= (hx + _EPS) ** 2
        mask = np.broadcast_to(m2[:, :, None], block.shape)
    else:
        uz = gz_all[k0:k1] - gc[k, 2]
        mask = (ux * ux + uy * uy)[:, :, None] + (uz * uz)[None, None, :] <= (hx + _EPS) ** 2
    np.copyto(block, cls, where=mask)


def world_grid_spec(spec: WorldSpec, voxel_m: float = 0.2, ceiling_m: float = 3.1) -> GridSpec:
    """World-aligned grid over the bounds (grown to whole voxels), z from -voxel_m/2 (so the
    ground surface is the middle of layer 0; -0.1 m at 0.2 m voxels) to at least `ceiling_m`."""
    x0, y0, x1, y1 = spec.bounds
    z0 = -voxel_m / 2
    n = [max(1, math.ceil((hi - lo) / voxel_m - 1e-6)) for lo, hi in ((x0, x1), (y0, y1), (z0, ceiling_m))]
    if math.prod(n) > MAX_GRID_VOXELS:  # a spec built in code skips the world file's extent limit
        raise ConfigError(spec.source or spec.name, "bounds", f"a {n[0]} x {n[1]} x {n[2]} grid of {voxel_m} m "
                          f"voxels is beyond the limit of {MAX_GRID_VOXELS:.0e} voxels")
    lims = tuple((lo, lo + k * voxel_m) for lo, k in zip((x0, y0, z0), n))
    return GridSpec(lims=lims, voxel_m=voxel_m)  # type: ignore[arg-type]


def world_grid(spec: WorldSpec, voxel_m: float = 0.2, ceiling_m: float = 3.1) -> tuple[np.ndarray, GridSpec]:
    """Labels of the world-aligned grid over the bounds; its lims are world coordinates."""
    grid = world_grid_spec(spec, voxel_m, ceiling_m)
    return voxelize(spec, grid), grid
