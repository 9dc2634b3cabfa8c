"""Issue 12, worlds: limits the check enforces, YAML duplicates, start = goal, empty worlds,
meshes pybullet cannot take in one piece, and negative pybullet ids."""
from __future__ import annotations

import pybullet as p
import pytest

from occnav.cli import main
from occnav.errors import ConfigError
from occnav.world import build
from occnav.world.spec import MAX_OBJECTS, ObjectSpec, WorldSpec, load_world

HEAD = "name: t\nbounds: [-10, -10, 10, 10]\nstart: [-8.0, 0.0]\ngoal: [8.0, 0.0]\n"
TREE = "  - {shape: sphere, class: vegetation, center: [0, 5, 2], radius: 1.0}\n"


def _check(tmp_path, text):
    f = tmp_path / "w.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_world(f)
    assert info.value.file == str(f) and "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize("text,field,words", [
    (HEAD + "objects:\n" + TREE * (MAX_OBJECTS + 1), "objects", f"limit of {MAX_OBJECTS}"),
    (HEAD.replace("[-10, -10, 10, 10]", "[-1.0e+6, -1.0e+6, 1.0e+6, 1.0e+6]") + "objects: []\n", "bounds",
     "beyond the limit"),
    (HEAD.replace("[-10, -10, 10, 10]", "[-150, -10, 150, 10]") + "objects: []\n", "bounds", "x extent 300"),
    (HEAD + "objects:\n" + TREE.replace("radius: 1.0", "radius: 1.0e+300"), "objects[0].radius", "beyond the limit"),
    (HEAD + "objects:\n" + TREE.replace("radius: 1.0", "radius: 101.0"), "objects[0].radius", "limit of +-100"),
    (HEAD + "objects:\n  - {shape: box, class: building, center: [0, 5, 1], size: [1, 500, 2]}\n",
     "objects[0].size", "beyond the limit"),
    (HEAD + "objects:\n  - {shape: box, class: building, center: [1.0e+200, 5, 1], size: [1, 1, 2]}\n",
     "objects[0].center", "beyond the limit"),
    (HEAD + "objects:\n  - {shape: cylinder, class: trunk, center: [0, 5, 1], radius: .inf, height: 2}\n",
     "objects[0].radius", "expected a number"),
    (HEAD + "name: u\nobjects: []\n", "name", "duplicate key at line 5"),
    (HEAD + "objects:\n  - {shape: sphere, class: vegetation, center: [0, 5, 2], radius: 1.0, radius: 2.0}\n",
     "radius", "duplicate key at line 6"),
    (HEAD.replace("goal: [8.0, 0.0]", "goal: [-8.0, 0.0]") + "objects: []\n", "goal", "equals the start"),
])
def test_world_check_rejects_with_one_line(tmp_path, text, field, words):
    err = _check(tmp_path, text)
    assert err.field == field and words in err.message, str(err)


def test_overflowing_radius_is_one_line_in_the_cli(tmp_path, capsys):
    f = tmp_path / "big.yaml"
    f.write_text(HEAD + "objects:\n" + TREE.replace("radius: 1.0", "radius: 1.0e+300"))
    assert main(["world", "check", str(f)]) == 2  # was an OverflowError traceback
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "objects[0].radius" in err and str(f) in err


def test_an_empty_world_passes_with_a_warning(tmp_path, capsys):
    f = tmp_path / "empty.yaml"
    f.write_text(HEAD + "objects: []\n")
    assert main(["world", "check", str(f)]) == 0
    out, err = capsys.readouterr()
    assert "OK" in out and "warning: no objects" in out and not err
    f.write_text(HEAD + "objects:\n" + TREE)
    assert main(["world", "check", str(f)]) == 0
    assert "warning" not in capsys.readouterr().out


def _spheres(n: int) -> WorldSpec:
    objs = tuple(ObjectSpec("sphere", "vegetation", (float(i % 40) - 20, float(i // 40) - 20, 2.0), radius=0.3)
                 for i in range(n))
    return WorldSpec(name="many", bounds=(-25, -25, 25, 25), start=(-24, -24), goal=(24, 24), objects=objs)


@pytest.fixture()
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def test_a_class_over_pybullets_mesh_limits_is_split_into_several_bodies(client, monkeypatch):
    # 560 spheres: 90720 vertices (under the vertex cap) but 537600 indices, over pybullet's 524288
    spec = _spheres(560)
    # without the builder's own caps pybullet refuses the one mesh; the builder halves it
    monkeypatch.setattr(build, "MAX_MESH_VERTICES", 10 ** 9)
    monkeypatch.setattr(build, "MAX_MESH_INDICES", 10 ** 9)
    built = build.build_world(spec, client)
    assert len(built.body_ids) >= 2 and all(b >= 0 for b in built.object_ids)
    assert set(built.object_ids) == set(built.body_ids)
    # every sphere is in the scene: a ray straight down onto the last one hits its body
    x, y, _ = spec.objects[-1].center
    hit = p.rayTest([x, y, 5.0], [x, y, 0.5], physicsClientId=client)[0]
    assert hit[0] == built.object_ids[-1]


def test_default_caps_split_before_pybullet_refuses(client, monkeypatch):
    calls = []
    real = p.createCollisionShape

    def spy(*a, **kw):
        if a and a[0] == p.GEOM_MESH:
            calls.append(len(kw["indices"]))
        return real(*a, **kw)

    monkeypatch.setattr(build.p, "createCollisionShape", spy)
    built = build.build_world(_spheres(560), client)
    assert len(built.body_ids) == 2 and max(calls) <= build.MAX_MESH_INDICES < 524288


def test_a_negative_shape_id_is_a_clear_error(client, monkeypatch):
    spec = WorldSpec(name="one", bounds=(-5, -5, 5, 5), start=(-4, 0), goal=(4, 0), source="one.yaml",
                     objects=(ObjectSpec("box", "building", (0, 2, 0.5), size=(1, 1, 1)),))
    real = p.createCollisionShape
    monkeypatch.setattr(build.p, "createCollisionShape",
                        lambda *a, **kw: -1 if a and a[0] == p.GEOM_BOX else real(*a, **kw))
    with pytest.raises(ConfigError, match=r"one.yaml: objects\[0\]: pybullet refused the body or its collision shape \(building box\)"):
        build.build_world(spec, client, merge=False)
    monkeypatch.setattr(build.p, "createCollisionShape",
                        lambda *a, **kw: -1 if a and a[0] == p.GEOM_MESH else real(*a, **kw))
    with pytest.raises(ConfigError, match=r"objects\[0\]: pybullet refused the collision shape \(building box\)"):
        build.build_world(spec, client)


def test_voxel_grid_beyond_its_limit_is_an_error_not_an_allocation():
    from occnav.world.voxelize import world_grid_spec

    huge = WorldSpec(name="huge", bounds=(-1e4, -1e4, 1e4, 1e4), start=(0, 0), goal=(1, 1))  # built in code
    with pytest.raises(ConfigError, match="bounds: .* beyond the limit"):
        world_grid_spec(huge)


def test_world_generate_negative_seed_and_render_into_unwritable_folder(tmp_path, capsys):
    assert main(["world", "generate", "wall-pillars", "--seed", "-1", "--out", str(tmp_path / "w.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--seed" in err and ">= 0" in err and not (tmp_path / "w.yaml").exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    f = tmp_path / "w.yaml"
    f.write_text(HEAD + "objects: []\n")
    assert main(["world", "render", str(f), "--out", str(blocker / "top.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not a directory" in err
    assert main(["world", "render", str(f), "--out", str(_unwritable(tmp_path) / "top.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "cannot write" in err


def _unwritable(tmp_path):
    """A folder this process cannot write into (root writes anywhere a mode allows: use /sys)."""
    import os

    if os.geteuid() == 0:
        return __import__("pathlib").Path("/sys")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return d


def test_yaml_anchors_and_merge_keys_still_load(tmp_path):
    # the duplicate check must not flag a merge key overriding a merged value
    f = tmp_path / "w.yaml"
    f.write_text(HEAD + "objects:\n  - &t {shape: sphere, class: vegetation, center: [0, 5, 2], radius: 1.0}\n"
                 "  - {<<: *t, center: [0, -5, 2]}\n  - *t\n")
    objs = load_world(f).objects
    assert [o.center for o in objs] == [(0, 5, 2), (0, -5, 2), (0, 5, 2)] and objs[1].radius == 1.0
