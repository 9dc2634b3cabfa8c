import math

import numpy as np
import pybullet as p
import pytest

from occnav.lidar import HDL64, MAX_RAYS_PER_BATCH, VLP16, Lidar, LidarConfig, ray_directions
from occnav.world.build import build_world
from occnav.world.generate import generate
from occnav.world.spec import ObjectSpec, WorldSpec
from occnav.world.voxelize import world_grid
from occrwkv.data.labels import CLASS_ID

BUILDING, ROAD, CAR = CLASS_ID["building"], CLASS_ID["road"], CLASS_ID["car"]


def wall(x, cls="building", size=(0.2, 20.0, 3.0), y=0.0):
    return ObjectSpec(shape="box", class_name=cls, center=(x, y, size[2] / 2), size=size)


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def world(objects, bounds=(-10, -10, 10, 10)):
    return WorldSpec(name="t", bounds=bounds, start=(-1.0, 0.0), goal=(1.0, 0.0), objects=tuple(objects))


def test_range_to_a_known_wall_is_exact(client):
    built = build_world(world([wall(5.0)]), client)  # near face at x = 4.9
    cfg = VLP16.with_(h_res=360)
    scan = Lidar(cfg).scan(client, cfg.sensor_pose(0.0, 0.0, 0.0, 0.0), np.random.default_rng(0), built.body_class)
    on_wall = scan.labels == BUILDING
    assert on_wall.sum() > 100
    # every wall hit lies on the face x = 4.9 (sensor frame = world here, shifted by the mount)
    np.testing.assert_allclose(scan.points[on_wall, 0], 4.9, atol=2e-3)
    # the straight-ahead rays of the lowest beam that reach the wall: range 4.9 / cos(el)
    d = ray_directions(cfg)
    ahead = np.flatnonzero((np.abs(d[:, 1]) < 1e-9) & (d[:, 0] > 0))
    r = np.linalg.norm(scan.points[:, :3], axis=1)
    dirs = scan.points[:, :3] / r[:, None]
    for i in ahead:
        j = np.argmax(dirs @ d[i])
        if scan.labels[j] == BUILDING:
            assert r[j] == pytest.approx(4.9 / d[i, 0], abs=2e-3)


def test_hits_carry_their_body_class_and_ground_hits_lie_on_the_ground(client):
    built = build_world(world([wall(4.0), wall(-4.0, cls="car", size=(0.2, 20.0, 1.0))]), client)
    cfg = VLP16.with_(h_res=360)
    scan = Lidar(cfg).scan(client, cfg.sensor_pose(0.0, 0.0, 0.0, 0.0), np.random.default_rng(0), built.body_class)
    pw = scan.points_world()
    assert set(np.unique(scan.labels)) == {ROAD, BUILDING, CAR}
    np.testing.assert_allclose(pw[scan.labels == ROAD, 2], 0.0, atol=2e-3)
    np.testing.assert_allclose(pw[scan.labels == BUILDING, 0], 3.9, atol=2e-3)
    np.testing.assert_allclose(pw[scan.labels == CAR, 0], -3.9, atol=2e-3)
    assert np.all(pw[scan.labels == CAR, 2] <= 1.0 + 2e-3)
    # rays over the 1 m car wall and upwards into open sky are misses, as unit vectors
    assert len(scan.miss_dirs) > 0
    np.testing.assert_allclose(np.linalg.norm(scan.miss_dirs, axis=1), 1.0, atol=1e-5)
    assert len(scan.points) + len(scan.miss_dirs) == cfg.n_rays
    assert scan.points.dtype == np.float32 and scan.labels.dtype == np.uint8
    assert np.all((scan.points[:, 3] >= 0) & (scan.points[:, 3] <= 1))


@pytest.mark.parametrize("clip", [True, False])
def test_more_than_one_batch_of_rays_all_return_in_a_closed_room(client, clip):
    room = [wall(5.0, size=(0.2, 12, 4)), wall(-5.0, size=(0.2, 12, 4)),
            ObjectSpec("box", "fence", (0, 5.0, 2.0), size=(12, 0.2, 4)),
            ObjectSpec("box", "fence", (0, -5.0, 2.0), size=(12, 0.2, 4)),
            ObjectSpec("box", "vegetation", (0, 0, 4.1), size=(12, 12, 0.2))]
    built = build_world(world(room), client)
    cfg = VLP16.with_(clip_to_scene=clip)
    assert cfg.n_rays == 28800 > MAX_RAYS_PER_BATCH
    scan = Lidar(cfg).scan(client, cfg.sensor_pose(0.3, -0.2, 0.0, 0.7), np.random.default_rng(0), built.body_class)
    assert len(scan.points) == 28800 and len(scan.miss_dirs) == 0
    assert np.all(scan.labels > 0)
    assert np.all(np.abs(scan.points_world()[:, :2]) <= 4.9 + 2e-3)


def test_noise_and_dropout_come_from_the_rng(client):
    built = build_world(world([wall(5.0)]), client)
    exact = Lidar(VLP16.with_(h_res=360))
    noisy = Lidar(VLP16.with_(h_res=360, range_noise_std_m=0.05, dropout_prob=0.3))
    pose = VLP16.sensor_pose(0.0, 0.0, 0.0, 0.0)
    a = exact.scan(client, pose, np.random.default_rng(1), built.body_class)
    b = noisy.scan(client, pose, np.random.default_rng(1), built.body_class)
    c = noisy.scan(client, pose, np.random.default_rng(1), built.body_class)
    np.testing.assert_array_equal(b.points, c.points)
    assert 0.6 < len(b.points) / len(a.points) < 0.8
    # a dropped ray is neither a hit nor a miss
    assert len(b.points) + len(b.miss_dirs) < noisy.config.n_rays
    wall_b = b.points[b.labels == BUILDING]
    residual = np.linalg.norm(wall_b[:, :3], axis=1) * 0 + wall_b[:, 0] - 4.9
    # range noise moves a point along its ray: the x residual is noise * cos(angle to the ray)
    assert 0.02 < residual.std() < 0.06


def test_excluded_bodies_are_neither_hits_nor_misses(client):
    built = build_world(world([wall(5.0)]), client)
    own = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1, 1.0, 1.0], physicsClientId=client),
                            basePosition=[2.0, 0, 0.5], physicsClientId=client)
    cfg = VLP16.with_(h_res=360)
    bc = {**built.body_class, own: CAR}
    pose = cfg.sensor_pose(0, 0, 0, 0)
    seen = Lidar(cfg).scan(client, pose, np.random.default_rng(0), bc)
    n_own = int((seen.labels == CAR).sum())
    assert n_own > 20
    hidden = Lidar(cfg).scan(client, pose, np.random.default_rng(0), bc, exclude_ids=(own,))
    assert not np.any(hidden.labels == CAR)
    assert len(hidden.points) + len(hidden.miss_dirs) == cfg.n_rays - n_own


def test_bad_config_names_the_field():
    from occnav.errors import ConfigError
    with pytest.raises(ConfigError, match="lidar.dropout_prob"):
        LidarConfig(dropout_prob=1.5)
    with pytest.raises(ConfigError, match="lidar.range_m"):
        LidarConfig(range_m=(5.0, 1.0))


def test_presets_match_the_real_sensors():
    assert (VLP16.beams, VLP16.vfov) == (16, (-15.0, 15.0))
    assert (HDL64.beams, HDL64.vfov) == (64, (-24.8, 2.0))
    el = np.degrees(np.arcsin(ray_directions(HDL64)[:, 2]))
    assert el.min() == pytest.approx(-24.8) and el.max() == pytest.approx(2.0)


@pytest.mark.parametrize("family", [
    "forest",
    # urban seed 3 has a 0.08 m pole whose axis misses every 0.2 m voxel centre: the
    # voxelizer's core rule must keep it (42 LiDAR hits)
    "urban",
])
def test_every_hit_lies_in_a_voxel_of_its_class(client, family):
    """Cross-check of two independent ground truths: pybullet's ray hits and the voxelizer."""
    spec = generate(family, 3)
    built = build_world(spec, client)
    labels, grid = world_grid(spec, voxel_m=0.2, ceiling_m=6.1)
    cfg = HDL64.with_(h_res=256, range_m=(0.5, 30.0))
    (sx, sy), (gx, gy) = spec.start, spec.goal
    scan = Lidar(cfg).scan(client, cfg.sensor_pose(sx, sy, 0.0, math.atan2(gy - sy, gx - sx)),
                           np.random.default_rng(0), built.body_class)
    pw = scan.points_world()
    idx, inside = grid.index(pw)
    assert inside.mean() > 0.8 and len(np.unique(scan.labels)) >= 3
    idx, lab = idx[inside], scan.labels[inside]
    padded = np.pad(labels, 1, constant_values=0)
    ok = np.zeros(len(idx), dtype=bool)
    for off in np.ndindex(3, 3, 3):  # the hit's voxel or one of its 26 neighbours
        n = idx + np.array(off)
        ok |= padded[n[:, 0], n[:, 1], n[:, 2]] == lab
    assert ok.all(), f"{(~ok).sum()} of {len(ok)} hits off their class, e.g. {pw[inside][~ok][:3]}"


@pytest.mark.parametrize("height_m", [0.0, 8.0])
def test_clipping_rays_to_the_scene_box_changes_no_return(client, height_m):
    """From inside the scene's bounding box and from above it (rays that start outside)."""
    spec = generate("forest", 1)
    built = build_world(spec, client)
    cfg = VLP16.with_(h_res=180, vfov=(-60.0, 30.0), beams=24)
    pose = cfg.sensor_pose(spec.start[0], spec.start[1], height_m, 0.4)
    a = Lidar(cfg).scan(client, pose, np.random.default_rng(0), built.body_class)
    b = Lidar(cfg.with_(clip_to_scene=False)).scan(client, pose, np.random.default_rng(0), built.body_class)
    np.testing.assert_array_equal(a.labels, b.labels)
    # Bullet's convex ray cast (spheres, cylinders) is precise to ~1e-3 of the ray's length
    np.testing.assert_allclose(a.points[:, :3], b.points[:, :3], atol=5e-3)
    np.testing.assert_allclose(a.points[:, 3], b.points[:, 3], atol=1e-2)
    np.testing.assert_array_equal(a.miss_dirs, b.miss_dirs)
    assert len(a.points) > 1000 and len(a.miss_dirs) > 100


def test_a_scan_without_intensity_has_the_same_returns_and_nan_intensities(client):
    """What a trial's mapping scans skip (normals, intensity) changes no return, bit for bit."""
    spec = generate("forest", 1)
    built = build_world(spec, client)
    cfg = VLP16.with_(h_res=180)
    pose = cfg.sensor_pose(spec.start[0], spec.start[1], 0.0, 0.4)
    lidar = Lidar(cfg)
    a = lidar.scan(client, pose, np.random.default_rng(0), built.body_class)
    b = lidar.scan(client, pose, np.random.default_rng(0), built.body_class, intensity=False)
    np.testing.assert_array_equal(a.points[:, :3], b.points[:, :3])
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.body_ids, b.body_ids)
    np.testing.assert_array_equal(a.miss_dirs, b.miss_dirs)
    assert len(a.points) > 500 and np.isfinite(a.points[:, 3]).all() and np.isnan(b.points[:, 3]).all()


def test_casting_leaves_the_garbage_collector_as_it_found_it(client):
    import gc

    from occnav.lidar import cast_rays

    build_world(world([wall(5.0)]), client)
    starts = np.array([[0.0, y, 1.0] for y in np.linspace(-2, 2, 9)])
    ends = starts + [10.0, 0.0, 0.0]
    assert gc.isenabled()
    ids, fracs, normals = cast_rays(client, starts, ends, 1)
    assert gc.isenabled() and (ids >= 0).all()
    np.testing.assert_allclose(starts[:, 0] + 10.0 * fracs, 4.9, atol=1e-3)
    np.testing.assert_allclose(normals, [[-1.0, 0.0, 0.0]] * len(ids), atol=1e-6)
    assert cast_rays(client, starts, ends, 1, with_normals=False)[2] is None
    gc.disable()
    try:
        cast_rays(client, starts, ends, 1)
        assert not gc.isenabled()       # a caller's own choice stays
    finally:
        gc.enable()
