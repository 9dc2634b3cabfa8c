"""Generators: deterministic per seed, start and goal free and connected, families as specified."""
from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from occnav.cli import main
from occnav.world.build import build_world
from occnav.world.connectivity import drive_route_exists, route_exists
from occnav.world.generate import FAMILIES, generate
from occnav.world.spec import ROBOT_RADIUS_M, dump_world, footprint_blocked, load_world, parse_world

SEEDS = (0, 1, 2, 7)


@pytest.mark.parametrize("family", FAMILIES)
def test_deterministic_per_seed(family):
    a, b, c = generate(family, 3), generate(family, 3), generate(family, 4)
    assert a == b and dump_world(a) == dump_world(b)
    assert a.objects != c.objects


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_start_goal_free_connected_and_valid(family, seed):
    spec = generate(family, seed)
    assert not footprint_blocked(spec, [spec.start, spec.goal], ROBOT_RADIUS_M).any()
    assert route_exists(spec)
    assert 15.0 <= math.dist(spec.start, spec.goal) <= 21.0
    parse_world(spec.to_dict(), "generated")  # passes validation
    tops = [o.top_z for o in spec.objects if not o.ground_like]
    assert min(tops) < 2.0  # something worth flying over
    if family != "wall-pillars":
        assert max(tops) > 2.6  # and something that is not


def test_wall_pillars_is_agrnavs_scene():
    spec = generate("wall-pillars", 5)
    wall, pillars = spec.objects[0], spec.objects[1:]
    assert spec.bounds == (-10, -10, 10, 10) and spec.start == (-8, 0) and spec.goal == (8, 0)
    assert wall.center[0] == 0 and wall.size == (0.2, 20.0, 1.0) and wall.top_z == 1.0
    assert len(pillars) == 70
    sides = np.array([o.size[:2] for o in pillars])
    heights = np.array([o.size[2] for o in pillars])
    assert np.all(sides[:, 0] == sides[:, 1]) and sides.min() >= 0.8 and sides.max() <= 1.2
    assert heights.min() >= 0.8 and heights.max() <= 1.25
    assert all(min(math.dist(o.center[:2], spec.start), math.dist(o.center[:2], spec.goal)) >= 2.0 for o in pillars)
    # the wall spans the map: driving cannot cross it, flying can
    assert not drive_route_exists(spec) and route_exists(spec)


def test_tall_wall_across_the_map_disconnects():
    spec = parse_world({"name": "blocked", "bounds": [-5, -5, 5, 5], "start": [-3, 0], "goal": [3, 0],
                        "objects": [{"shape": "box", "class": "building", "center": [0, 0, 2], "size": [0.3, 10, 4]}]})
    assert not route_exists(spec)
    low = parse_world({**spec.to_dict(), "objects": [{"shape": "box", "class": "fence", "center": [0, 0, 0.75],
                                                      "size": [0.3, 10, 1.5]}]})
    assert route_exists(low) and not drive_route_exists(low)


@pytest.mark.parametrize("merge", [True, False], ids=["merged", "per-object"])
def test_build_world_matches_spec_classes(merge):
    spec = generate("urban", 1)
    cid = p.connect(p.DIRECT)
    try:
        built = build_world(spec, cid, merge=merge)
        groups = {(o.class_id, o.ground_like) for o in spec.objects}
        assert len(built.body_class) == (len(groups) if merge else len(spec.objects)) + 1
        assert len(built.object_ids) == len(spec.objects)
        assert all(built.body_class[b] == o.class_id for b, o in zip(built.object_ids, spec.objects))
        # ground-like patches never share a body with blocking objects (the robot ignores them)
        flat = {b for b, o in zip(built.object_ids, spec.objects) if o.ground_like}
        assert flat and not flat & {b for b, o in zip(built.object_ids, spec.objects) if not o.ground_like}
        assert built.body_class[built.ground_id] == spec.ground_id
        # a ray straight down onto each of the first few objects' centre hits that object (or one above it)
        ids = []
        for body, obj in zip(built.object_ids, spec.objects):
            if obj.ground_like:
                continue
            hit = p.rayTest([*obj.center[:2], 50.0], [*obj.center[:2], -1.0], physicsClientId=cid)[0]
            ids.append((built.body_class[hit[0]], hit[3][2] >= obj.top_z - 1e-3))
        assert all(ok for _, ok in ids)
        far = p.rayTest([spec.bounds[2] + 50, 0, 5], [spec.bounds[2] + 50, 0, -5], physicsClientId=cid)[0]
        assert far[0] == built.ground_id and abs(far[3][2]) < 1e-6
    finally:
        p.disconnect(cid)


def test_merged_meshes_cast_like_exact_primitives():
    """Boxes mesh exactly; 24-gon prisms and icospheres stay within ~2 % of the radius."""
    from occnav.lidar import VLP16, Lidar
    spec = generate("forest", 2)
    cfg = VLP16.with_(h_res=360, num_threads=1)
    pose = cfg.sensor_pose(spec.start[0], spec.start[1], 0.0, 0.3)
    scans = []
    for merge in (True, False):
        cid = p.connect(p.DIRECT)
        try:
            built = build_world(spec, cid, merge=merge)
            scans.append(Lidar(cfg).scan(cid, pose, np.random.default_rng(0), built.body_class))
        finally:
            p.disconnect(cid)
    a, b = scans

    def by_dir(s):
        r = np.linalg.norm(s.points[:, :3], axis=1)
        keys = [tuple(k) for k in np.round(s.points[:, :3] / r[:, None], 4)]
        return dict(zip(keys, zip(r, s.labels)))
    da, db = by_dir(a), by_dir(b)
    common = sorted(set(da) & set(db))
    assert len(common) > 0.98 * max(len(da), len(db)) > 1000
    dr = np.array([da[k][0] - db[k][0] for k in common])
    same = np.array([da[k][1] == db[k][1] for k in common])
    assert same.mean() > 0.99
    assert np.median(np.abs(dr)) < 1e-3 and np.percentile(np.abs(dr), 95) < 0.03
    # circumscribed approximations: a merged hit is never much farther than the exact one
    assert np.all(dr[same] < 0.01)


def test_cli_generate_writes_a_valid_world(tmp_path, capsys):
    out = tmp_path / "c.yaml"
    assert main(["world", "generate", "corridor", "--seed", "2", "--out", str(out)]) == 0
    assert load_world(out) == generate("corridor", 2)
    png = tmp_path / "c.png"
    assert main(["world", "render", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000
