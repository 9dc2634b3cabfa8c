"""Ray and rotation helpers shared by the LiDAR, the map and the dataset generator.

Written out element by element on purpose: a trial's trajectory depends on every last bit of
these numbers, and the library routes (BLAS matmul for `@`, numpy's SIMD sin/cos/exp/arctan2)
pick different kernels on different CPUs (AVX-512 or not; OpenBLAS core types), which round
differently. IEEE +, -, *, / and sqrt are exactly rounded whatever the kernel, and the scalar
transcendentals come from Python's `math` (the C library), so these give the same bits on any
x86-64 machine.
"""
from __future__ import annotations

import math

import numpy as np


def rotate_rows(v: np.ndarray, R: np.ndarray) -> np.ndarray:
    """[N, 3] float64 `v @ R.T` as separate products and sums (no BLAS kernel choice)."""
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    out = np.empty((len(v), 3), dtype=np.float64)
    for i in range(3):
        out[:, i] = x * R[i, 0] + y * R[i, 1] + z * R[i, 2]
    return out


def row_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[N] dot products of the rows of two [N, 3] arrays, in a fixed order."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def libm(fn, x: np.ndarray) -> np.ndarray:
    """`fn` (from `math`) of every element, as float64: the C library's result, not a SIMD one."""
    x = np.asarray(x, dtype=np.float64)
    return np.fromiter(map(fn, x.ravel()), dtype=np.float64, count=x.size).reshape(x.shape)


def ray_box(origin: np.ndarray, dirs: np.ndarray, lo, hi, enter: bool = True):
    """(t_enter, t_exit) [R] of rays origin + t * dirs through the box [lo, hi] (slab method);
    `enter=False`: t_exit alone (t_enter is None).

    A direction component of 0 puts no limit on that axis when the origin lies within its
    slab, and makes the ray miss (t_exit = -inf) when it lies outside; a ray misses the box
    when t_exit < max(t_enter, 0).

    Axis by axis on [R] columns: the same IEEE operations as on the [R, 3] array, but numpy's
    where() and its reductions over a length-3 axis cost ~3x more than these column passes.
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    origin = np.asarray(origin, dtype=np.float64)
    near = far = None
    for a in range(3):
        d = dirs[:, a]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (lo[a] - origin[a]) * inv
            t2 = (hi[a] - origin[a]) * inv
        f = np.maximum(t1, t2)          # NaN (0 * inf) where either is NaN: no limit
        f[np.isnan(f)] = np.inf
        if not lo[a] <= origin[a] <= hi[a]:
            f[d == 0] = -np.inf
        far = f if far is None else np.minimum(far, f)
        if enter:
            n = np.minimum(t1, t2)
            n[np.isnan(n)] = -np.inf
            near = n if near is None else np.maximum(near, n)
    return near, far


def wrap_angle(a: float) -> float:
    """`a` in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
