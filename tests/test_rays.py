"""`occnav.rays.ray_box` against the slab method written out on the [R, 3] array, bit for bit."""
import numpy as np

from occnav.rays import ray_box


def slab_reference(origin, dirs, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1 = (lo - origin) * inv
        t2 = (hi - origin) * inv
    nan = np.isnan(t1) | np.isnan(t2)
    near = np.where(nan, -np.inf, np.minimum(t1, t2))
    far = np.where(nan, np.inf, np.maximum(t1, t2))
    inside = (origin >= lo) & (origin <= hi)
    far = np.where((dirs == 0) & ~inside, -np.inf, far)
    return near.max(axis=1), far.min(axis=1)


def test_ray_box_equals_the_array_slab_method_bitwise():
    rng = np.random.default_rng(3)
    lo, hi = np.array([-2.0, -1.0, 0.0]), np.array([3.0, 2.0, 1.5])
    dirs = rng.normal(size=(4000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs[::7, 2] = 0.0           # level rays
    dirs[::11, 0] = 0.0
    dirs[::13] = [0.0, 1.0, 0.0]
    for origin in (np.array([0.1, 0.2, 0.4]),      # inside
                   np.array([-2.0, 0.5, 1.5]),     # on two faces: 0 * inf = NaN slabs
                   np.array([5.0, 0.0, 2.0]),      # outside, level rays miss in z
                   np.array([0.0, -1.0, 0.0])):
        near, far = ray_box(origin, dirs, lo, hi)
        ref_near, ref_far = slab_reference(origin, dirs, lo, hi)
        assert np.array_equal(near, ref_near) and np.array_equal(far, ref_far)
        assert np.array_equal(np.signbit(far), np.signbit(ref_far))
        _, far_only = ray_box(origin, dirs, lo, hi, enter=False)
        assert np.array_equal(far_only, ref_far)
