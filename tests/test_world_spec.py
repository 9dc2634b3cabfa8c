"""World files: every kind of bad world gets its own error naming the field; good worlds pass."""
from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from occnav.cli import main
from occnav.errors import ConfigError
from occnav.world.spec import dump_world, footprint_blocked, load_world, parse_world, save_world

ROOT = Path(__file__).resolve().parents[1]
GOOD = {
    "name": "good", "bounds": [-10, -10, 10, 10], "ground": "road", "start": [-8.0, 0.0], "goal": [8.0, 0.0],
    "objects": [
        {"shape": "box", "class": "building", "center": [0, 0, 0.5], "size": [0.2, 20, 1.0], "yaw": 0.0},
        {"shape": "cylinder", "class": "trunk", "center": [3, 2, 1.0], "radius": 0.2, "height": 2.0},
        {"shape": "sphere", "class": "vegetation", "center": [3, 2, 2.5], "radius": 1.0},
        {"shape": "box", "class": "car", "center": [-5, 3, 0.75], "size": [4, 1.8, 1.5], "yaw": 0.5},
    ],
}


def mutate(path, value=None, delete=False):
    d = copy.deepcopy(GOOD)
    *head, last = path
    node = d
    for k in head:
        node = node[k]
    if delete:
        del node[last]
    else:
        node[last] = value
    return d


BAD = [
    # (mutation, field named, words in the message)
    (mutate(["objects", 1, "shape"], "cone"), "objects[1].shape", "unknown shape"),
    (mutate(["objects", 2, "class"], "tree"), "objects[2].class", "unknown class"),
    (mutate(["ground"], "lava"), "ground", "unknown class"),
    (mutate(["objects", 0, "colour"], "red"), "objects[0].colour", "unknown key"),
    (mutate(["objects", 1, "size"], [1, 1, 1]), "objects[1].size", "unknown key"),  # size is not a cylinder key
    (mutate(["weather"], "rain"), "weather", "unknown key"),
    (mutate(["objects", 3, "size"], delete=True), "objects[3].size", "missing field"),
    (mutate(["objects", 1, "radius"], delete=True), "objects[1].radius", "missing field"),
    (mutate(["objects", 2, "shape"], delete=True), "objects[2].shape", "missing field"),
    (mutate(["goal"], delete=True), "goal", "missing field"),
    (mutate(["objects", 3, "size"], [4, 0, 1.5]), "objects[3].size", "positive"),
    (mutate(["objects", 1, "height"], -2.0), "objects[1].height", "positive"),
    (mutate(["objects", 2, "radius"], 0), "objects[2].radius", "positive"),
    (mutate(["objects", 3, "center"], [1, 2]), "objects[3].center", "expected 3 numbers"),
    (mutate(["objects", 3, "center"], [1, "x", 2]), "objects[3].center", "expected numbers"),
    (mutate(["objects", 3, "yaw"], "north"), "objects[3].yaw", "expected a number"),
    (mutate(["bounds"], [10, -10, -10, 10]), "bounds", "x_min < x_max"),
    (mutate(["start"], [-11.0, 0.0]), "start", "outside the bounds"),
    (mutate(["goal"], [8.0, 10.5]), "goal", "outside the bounds"),
    (mutate(["start"], [-5.5, 3.2]), "start", "inside objects[3]"),
    (mutate(["goal"], [3.1, 2.1]), "goal", "inside objects[1]"),
    (mutate(["objects", 2], "sphere"), "objects[2]", "expected a mapping"),
    (mutate(["name"], ""), "name", "non-empty"),
    (mutate(["objects", 3, "center"], [10 ** 400, 0, 0.75]), "objects[3].center", "expected numbers"),
]


@pytest.mark.parametrize("data,field,words", BAD, ids=[f"{f}:{w}" for _, f, w in BAD])
def test_each_bad_world_names_its_field(data, field, words):
    with pytest.raises(ConfigError) as info:
        parse_world(data, "w.yaml")
    assert info.value.field == field
    assert words in info.value.message
    assert str(info.value).startswith(f"w.yaml: {field}: ") and "\n" not in str(info.value)


def test_good_world_parses_and_round_trips(tmp_path):
    spec = parse_world(GOOD, "good.yaml")
    assert len(spec.objects) == 4 and spec.objects[3].yaw == 0.5 and spec.objects[1].height == 2.0
    save_world(spec, tmp_path / "w.yaml")
    again = load_world(tmp_path / "w.yaml")
    assert again == spec and dump_world(again) == dump_world(spec)


def test_start_under_a_canopy_or_on_a_patch_is_free():
    d = mutate(["objects", 2, "center"], [-8, 0, 2.5])  # canopy floats above the start: bottom 1.5 m
    d["objects"].append({"shape": "box", "class": "sidewalk", "center": [8, 0, 0.025], "size": [2, 2, 0.05]})
    spec = parse_world(d)
    assert not footprint_blocked(spec, [spec.start, spec.goal]).any()
    # with the robot radius as margin, a point 0.2 m from the car's side is blocked, 0.4 m is not
    car = spec.objects[3]
    side = np.array(car.center[:2]) + 1.1 * np.array([-np.sin(0.5), np.cos(0.5)])  # 0.2 m off its long side
    far = np.array(car.center[:2]) + 1.3 * np.array([-np.sin(0.5), np.cos(0.5)])
    assert footprint_blocked(spec, [side, far], margin_m=0.3).tolist() == [True, False]


@pytest.mark.parametrize("path", sorted((ROOT / "worlds").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_worlds_are_valid(path):
    spec = load_world(path)
    assert spec.name


def test_malformed_yaml_is_one_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nbounds: [1, 2\nstart: [0, 0]\n")
    with pytest.raises(ConfigError) as info:
        load_world(f)
    assert "malformed YAML" in str(info.value) and str(f) in str(info.value) and "\n" not in str(info.value)


def test_non_utf8_world_file_is_one_line(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError) as info:
        load_world(f)
    assert info.value.field is None and "not a UTF-8 text file" in info.value.message
    assert str(f) in str(info.value) and "\n" not in str(info.value)


def test_cli_check_prints_one_line_per_bad_file_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "worlds" / "occluded-wall.yaml").read_text().replace("class: trunk", "class: tree"))
    rc = main(["world", "check", str(ROOT / "worlds" / "empty.yaml"), str(bad)])
    out, err = capsys.readouterr()
    assert rc == 2
    assert "empty.yaml: OK" in out
    assert err.strip().count("\n") == 0 and "objects[1].class" in err and "Traceback" not in err


def test_cli_check_subprocess_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    r = subprocess.run([sys.executable, "-m", "occnav.cli", "world", "check", str(bad)],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    lines = [l for l in r.stderr.splitlines() if "pybullet build time" not in l]
    assert r.returncode == 2 and len(lines) == 1 and "malformed YAML" in lines[0]
