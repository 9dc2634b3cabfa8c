#!/usr/bin/env python
"""Bad and hostile `occnav` invocations, each classified as a clean error, a traceback, a silent
acceptance or accepted as expected (issue 12, "Figures").

    .venv/bin/python experiments/robustness/bad_inputs.py [--jobs 2] [--json out.json]
    .venv/bin/python experiments/robustness/bad_inputs.py --list            # cases only
    .venv/bin/python experiments/robustness/bad_inputs.py -k score -k plan  # a subset

Every input the cases need (worlds, configs, experiment files, a tiny SemanticKITTI-layout
dataset, tiny checkpoints, a real one-trial trials.jsonl) is written into a temporary folder
first; only the parts the selected cases use are built. Each case runs `occnav ...` as a
subprocess in its own session with a per-case timeout (default 120 s; the whole process group
is killed on expiry) and an address-space limit (`ulimit -v`, default 6 GiB), so that a case
that tries to allocate the world fails there and not on the machine.

Expectations:
    error   exit != 0 with one message line (argparse usage and progress-bar lines aside)
            and no "Traceback"
    ok      exit 0
    warn    exit 0 printing a "warning", or a clean error (a user could mean it)
    either  exit 0 or a clean error, never a traceback

Outcomes: clean error, noisy error (non-zero, no traceback, but not exactly one message
line), traceback, silent acceptance (exit 0 where an error or a warning was expected), ok,
unexpected error (non-zero where "ok" was expected), crash (killed by a signal), timeout.
Exit status 1 if any case ends in a traceback, a silent acceptance, a crash, a timeout or an
unexpected error.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BAD_OUTCOMES = ("traceback", "silent acceptance", "crash", "timeout", "unexpected error")


@dataclass
class Case:
    name: str
    args: list[str]            # after `occnav`; "{T}" is the temp folder
    expect: str = "error"      # error | ok | warn | either
    needs: tuple[str, ...] = ()  # setup parts: ssc, ckpt, score, bench
    note: str = ""


@dataclass
class Result:
    name: str
    expect: str
    outcome: str
    rc: int | None
    seconds: float
    message: str
    command: str
    stderr_tail: str = ""
    note: str = ""


# ---------------------------------------------------------------- inputs -------------
HEAD = "name: {name}\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\n"
OBJ = "  - {shape: box, class: building, center: [0.0, 2.0, 0.5], size: [0.5, 0.5, 1.0]}\n"
GOOD_WORLD = HEAD.format(name="small") + "objects:\n" + OBJ
TINY_TRIAL = "{lidar_h_res: 90, lidar_rate_hz: 5.0, time_limit_s: 8.0, planner_iterations: 150}\n"


def _objects(n: int, y0: float = 6.0) -> str:
    """n small boxes on a grid away from start and goal (bounds [-50, -50, 50, 50])."""
    lines = []
    for i in range(n):
        x, y = -45 + (i % 90), y0 + (i // 90) * 0.5
        lines.append(f"  - {{shape: box, class: building, center: [{x}.0, {y:.2f}, 0.5], size: [0.3, 0.3, 1.0]}}\n")
    return "objects:\n" + "".join(lines)


def _alias_bomb(levels: int = 9) -> str:
    """Billion-laughs style anchors (9^9 list elements if expanded) under an unknown key."""
    out = ["x-anchors:\n", "  - &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"]
    for i in range(1, levels):
        out.append(f"  - &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n")
    return "".join(out) + f"objects: *l{levels - 1}\n"


def world_files() -> dict[str, str | bytes]:
    big = "name: big\nbounds: [-50, -50, 50, 50]\nstart: [-40.0, -40.0]\ngoal: [40.0, -40.0]\n"
    return {
        "good.yaml": GOOD_WORLD,
        "malformed.yaml": "name: m\nbounds: [-4, -3, 4, 3\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\nobjects: []\n",
        "dup_top.yaml": GOOD_WORLD + "goal: [2.0, 1.0]\n",
        "dup_nested.yaml": HEAD.format(name="d") + "objects:\n"
        "  - {shape: box, class: building, center: [0, 2, 0.5], center: [1, 2, 0.5], size: [0.5, 0.5, 1]}\n",
        "empty_file.yaml": "",
        "comment_only.yaml": "# nothing here\n",
        "list.yaml": "- name: a\n- name: b\n",
        "scalar.yaml": "hello world\n",
        "no_goal.yaml": "name: g\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\nobjects:\n" + OBJ,
        "unknown_top.yaml": GOOD_WORLD + "colour: red\n",
        "unknown_obj.yaml": HEAD.format(name="u") + "objects:\n"
        "  - {shape: box, class: building, center: [0, 2, 0.5], size: [0.5, 0.5, 1], mass: 3}\n",
        "objects_5000.yaml": big + _objects(5000, y0=-30.0),
        "objects_2000.yaml": big + _objects(2000, y0=-30.0),
        "bounds_1e6.yaml": "name: b\nbounds: [-1.0e+6, -1.0e+6, 1.0e+6, 1.0e+6]\nstart: [-3.0, 0.0]\n"
                           "goal: [3.0, 0.0]\nobjects:\n" + OBJ,
        "extent_201.yaml": "name: b\nbounds: [-100.5, -3, 100.5, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\n"
                           "objects:\n" + OBJ,
        "radius_1e300.yaml": HEAD.format(name="r") + "objects:\n"
        "  - {shape: cylinder, class: trunk, center: [0, 2, 1], radius: 1.0e+300, height: 2}\n",
        "size_1e300.yaml": HEAD.format(name="s") + "objects:\n"
        "  - {shape: box, class: building, center: [0, 2, 0.5], size: [1.0e+300, 0.5, 1]}\n",
        "center_nan.yaml": HEAD.format(name="n") + "objects:\n"
        "  - {shape: box, class: building, center: [.nan, 2, 0.5], size: [0.5, 0.5, 1]}\n",
        "bounds_inf.yaml": "name: i\nbounds: [-.inf, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\n"
                           "objects:\n" + OBJ,
        "start_eq_goal.yaml": "name: e\nbounds: [-4, -3, 4, 3]\nstart: [1.0, 0.0]\ngoal: [1.0, 0.0]\n"
                              "objects:\n" + OBJ,
        "start_outside.yaml": "name: o\nbounds: [-4, -3, 4, 3]\nstart: [-30.0, 0.0]\ngoal: [3.0, 0.0]\n"
                              "objects:\n" + OBJ,
        "goal_outside.yaml": "name: o\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 9.0]\n"
                             "objects:\n" + OBJ,
        "start_in_box.yaml": HEAD.format(name="b") + "objects:\n"
        "  - {shape: box, class: building, center: [-3.0, 0.0, 1.0], size: [1.0, 1.0, 2.0]}\n",
        "negative_size.yaml": HEAD.format(name="n") + "objects:\n"
        "  - {shape: box, class: building, center: [0, 2, 0.5], size: [-0.5, 0.5, 1]}\n",
        "zero_size.yaml": HEAD.format(name="z") + "objects:\n"
        "  - {shape: box, class: building, center: [0, 2, 0.5], size: [0.0, 0.5, 1]}\n",
        "negative_radius.yaml": HEAD.format(name="n") + "objects:\n"
        "  - {shape: sphere, class: vegetation, center: [0, 2, 1], radius: -1.0}\n",
        "bad_class.yaml": HEAD.format(name="c") + "objects:\n"
        "  - {shape: box, class: dragon, center: [0, 2, 0.5], size: [0.5, 0.5, 1]}\n",
        "bad_shape.yaml": HEAD.format(name="s") + "objects:\n"
        "  - {shape: torus, class: building, center: [0, 2, 0.5], size: [0.5, 0.5, 1]}\n",
        "string_numbers.yaml": HEAD.format(name="s") + "objects:\n"
        "  - {shape: box, class: building, center: [a, b, c], size: [0.5, 0.5, 1]}\n",
        "bool_numbers.yaml": "name: b\nbounds: [-4, -3, 4, 3]\nstart: [true, false]\ngoal: [3.0, 0.0]\n"
                             "objects:\n" + OBJ,
        "start_3d.yaml": "name: s\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0, 1.0]\ngoal: [3.0, 0.0]\n"
                         "objects:\n" + OBJ,
        "bounds_3.yaml": "name: s\nbounds: [-4, -3, 4]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\nobjects:\n" + OBJ,
        "inverted_bounds.yaml": "name: i\nbounds: [4, 3, -4, -3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\n"
                                "objects:\n" + OBJ,
        "bad_ground.yaml": GOOD_WORLD.replace("objects:", "ground: lava\nobjects:"),
        "objects_not_list.yaml": HEAD.format(name="o") + "objects: {shape: box}\n",
        "empty_world.yaml": HEAD.format(name="e") + "objects: []\n",
        "no_objects_key.yaml": HEAD.format(name="e"),
        "alias_bomb.yaml": HEAD.format(name="bomb") + _alias_bomb(),
        "garbage.yaml": bytes(range(256)) * 8,
    }


def trial_configs() -> dict[str, str]:
    return {
        "tiny.yaml": TINY_TRIAL,
        "tiny_trial_mapping.yaml": "trial: " + TINY_TRIAL,
        "cfg_malformed.yaml": "{lidar_h_res: 90, time_limit_s: [8.0\n",
        "cfg_unknown.yaml": "{lidar_h_res: 90, time_limit_s: 8.0, warp_speed: 9}\n",
        "cfg_neg_time.yaml": "{lidar_h_res: 90, time_limit_s: -1.0}\n",
        "cfg_nan_time.yaml": "{lidar_h_res: 90, time_limit_s: .nan}\n",
        "cfg_hres0.yaml": "{lidar_h_res: 0, time_limit_s: 8.0}\n",
        "cfg_bad_lidar.yaml": "{lidar: NOSUCH, lidar_h_res: 90, time_limit_s: 8.0}\n",
        "cfg_dup.yaml": "lidar_h_res: 90\ntime_limit_s: 8.0\ntime_limit_s: 500.0\n",
        "cfg_string.yaml": "{lidar_h_res: 90, time_limit_s: fast}\n",
        "cfg_list.yaml": "- lidar_h_res\n- 90\n",
        "cfg_control_dt0.yaml": "{lidar_h_res: 90, time_limit_s: 8.0, control_dt_s: 0.0}\n",
        "cfg_bad_map.yaml": "{lidar_h_res: 90, time_limit_s: 8.0, map: {prediction_policy: everything}}\n",
        "train_unknown.yaml": "epochs: 1\nturbo: true\n",
        "train_malformed.yaml": "epochs: [1\n",
    }


def experiment_files(T: Path) -> dict[str, str]:
    w = T / "worlds" / "good.yaml"
    trial = "trial: " + TINY_TRIAL
    base = f"name: tiny\nworlds:\n  files: [{w}]\nperception: [none]\ntrials_per_world: 1\nseed: 0\n"
    return {
        "exp_ok.yaml": base + trial,
        "exp_unknown_key.yaml": base + trial + "repetitions: 5\n",
        "exp_dup_key.yaml": base + trial + "seed: 7\n",
        "exp_list.yaml": "- worlds\n- perception\n",
        "exp_no_worlds.yaml": "name: nw\nperception: [none]\n" + trial,
        "exp_empty_worlds.yaml": "name: ew\nworlds: {files: []}\nperception: [none]\n" + trial,
        "exp_empty_perception.yaml": f"name: ep\nworlds:\n  files: [{w}]\nperception: []\n" + trial,
        "exp_string_time.yaml": base + "trial: {lidar_h_res: 90, time_limit_s: fast}\n",
        "exp_trial_unknown.yaml": base + "trial: {lidar_h_res: 90, time_limit_s: 8.0, warp: 1}\n",
        "exp_missing_world.yaml": f"name: mw\nworlds:\n  files: [{T / 'worlds' / 'nosuch.yaml'}]\n"
                                  "perception: [none]\n" + trial,
        "exp_bad_world.yaml": f"name: bw\nworlds:\n  files: [{T / 'worlds' / 'dup_top.yaml'}]\n"
                              "perception: [none]\n" + trial,
        "exp_bad_family.yaml": "name: bf\nworlds:\n  families: {atlantis: [0]}\nperception: [none]\n" + trial,
        "exp_neg_family_seed.yaml": "name: nf\nworlds:\n  families: {urban: [-1]}\nperception: [none]\n" + trial,
        "exp_trials_string.yaml": base.replace("trials_per_world: 1", "trials_per_world: many") + trial,
        "exp_malformed.yaml": "name: [x\n",
    }


def write_tiny_ssc(root: Path) -> None:
    """Sequences 00 (train) and 01 (val), one frame each, on occrwkv's tiny grid (32 x 32 x 8):
    a road layer and three boxes, points inside occupied voxels (as tests/test_semkitti_io.py)."""
    import numpy as np

    from occrwkv.data import io
    from occrwkv.data.labels import LEARNING_MAP_INV

    dims, lo, v = (32, 32, 8), np.array([0.0, -3.2, -0.1]), 0.2
    raw_of = np.array([LEARNING_MAP_INV[i] for i in range(20)], dtype=np.uint16)
    rng = np.random.default_rng(0)
    for seq in ("00", "01"):
        label = np.zeros(dims, np.uint8)
        label[:, :, 0] = 9
        for _ in range(3):
            x0, y0 = rng.integers(2, 26, size=2)
            label[x0:x0 + 4, y0:y0 + 3, 1:5] = rng.choice([1, 13, 15])
        idx = np.argwhere(label > 0)
        pick = idx[rng.integers(0, len(idx), size=400)]
        xyz = lo + (pick + rng.uniform(0.05, 0.95, size=pick.shape)) * v
        pts = np.concatenate([xyz, rng.uniform(0, 1, (len(xyz), 1))], 1).astype(np.float32)
        occ = np.zeros(dims, bool)
        occ[tuple(pick.T)] = True
        invalid = np.zeros(dims, bool)
        invalid[-2:] = True
        io.write_points(io.frame_path(root, seq, "velodyne", 0, ".bin"), pts)
        io.write_point_labels(io.frame_path(root, seq, "labels", 0, ".label"), raw_of[label[tuple(pick.T)]])
        io.write_voxel_bits(io.frame_path(root, seq, "voxels", 0, ".bin"), occ)
        io.write_voxel_labels(io.frame_path(root, seq, "voxels", 0, ".label"), raw_of[label])
        io.write_voxel_bits(io.frame_path(root, seq, "voxels", 0, ".invalid"), invalid)
        io.write_sensor_heights(io.sequence_dir(root, seq) / "sensor_height.txt", [0.0])
        io.write_poses(io.sequence_dir(root, seq) / "poses.txt", np.eye(4)[None])
    (root / "splits.yaml").write_text("train: ['00']\nval: ['01']\ntest: []\n")


def write_checkpoints(C: Path) -> None:
    import torch

    import occrwkv

    C.mkdir(parents=True, exist_ok=True)
    for name in ("occrwkv", "sconet"):
        torch.manual_seed(0)
        occrwkv.save_checkpoint(occrwkv.build(name, "tiny"), C / f"{name}_tiny.pt")
    good = (C / "occrwkv_tiny.pt").read_bytes()
    (C / "truncated.pt").write_bytes(good[: len(good) // 2])
    (C / "corrupt.pt").write_bytes(os.urandom(4096))
    (C / "empty.pt").write_bytes(b"")
    torch.save({"foo": 1}, C / "wrong_dict.pt")
    torch.save([1, 2, 3], C / "list.pt")
    (C / "a_folder.pt").mkdir(exist_ok=True)


def write_score_data(S: Path) -> None:
    """4 x 4 x 4 frames (as tests/test_robustness_cli.py): dataset 'data', predictions in
    pred_ok (all 4 frames), pred_missing (frame 1 missing), pred_300 / pred_9 (raw id 300 and
    learning id 9, no raw SemanticKITTI label), pred_short (a truncated file), pred_extra (a
    prediction for a frame the dataset lacks), pred_empty (no predictions at all)."""
    import numpy as np

    from occrwkv.data import io

    dims = (4, 4, 4)
    data = S / "data"
    for f in range(4):
        io.write_voxel_labels(io.frame_path(data, "08", "voxels", f, ".label"), np.full(dims, 10, np.uint16))
        io.write_voxel_bits(io.frame_path(data, "08", "voxels", f, ".invalid"), np.zeros(dims, bool))

    def preds(name, frames=range(4), value=10):
        for f in frames:
            io.write_voxel_labels(io.frame_path(S / name, "08", "predictions", f, ".label"),
                                  np.full(dims, value, np.uint16))

    preds("pred_ok")
    preds("pred_missing", frames=(0, 2, 3))
    preds("pred_300", value=300)
    preds("pred_9", value=9)
    preds("pred_short")
    short = io.frame_path(S / "pred_short", "08", "predictions", 2, ".label")
    short.write_bytes(short.read_bytes()[:50])
    preds("pred_extra", frames=(0, 1, 2, 3, 9))
    (S / "pred_empty" / "sequences" / "08" / "predictions").mkdir(parents=True)


def write_bench(T: Path, occnav: str, env: dict) -> None:
    """One real trial (few seconds) -> T/bench/base/trials.jsonl, then damaged copies."""
    B = T / "bench"
    base = B / "base"
    cmd = [occnav, "bench", str(T / "exp" / "exp_ok.yaml"), "--out", str(base), "--workers", "0",
           "--no-plots", "--no-progress"]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    lines = (base / "trials.jsonl").read_text().splitlines() if (base / "trials.jsonl").is_file() else []
    if p.returncode != 0 or not lines:
        raise SystemExit(f"setup: the one-trial bench failed (rc {p.returncode}): {p.stderr.strip()[-500:]}")
    row = json.loads(lines[0])
    fast = dict(row, key=str(row.get("key")) + "-fast", movement_time_s="fast")
    yes = dict(row, key=str(row.get("key")) + "-yes", success="yes")
    variants = {
        "garbage": lines + ["this is not json {"],
        "null": lines + ["null"],
        "list": lines + ["[1, 2, 3]"],
        "number": lines + ["42"],
        "fast": lines + [json.dumps(fast)],
        "success_string": lines + [json.dumps(yes)],
        "no_fields": lines + ['{"foo": 1}'],
        "all_garbage": ["not json", "null", "[]", "{{{"],
        "empty": [],
        "truncated_tail": lines + [json.dumps(row)[:40]],
        "garbage_middle": ["nonsense"] + lines,
    }
    for name, content in variants.items():
        d = B / name
        d.mkdir(parents=True)
        text = "\n".join(content) + ("\n" if content and name != "truncated_tail" else "")
        (d / "trials.jsonl").write_text(text)
    (B / "no_jsonl").mkdir()
    (B / "jsonl_is_dir" / "trials.jsonl").mkdir(parents=True)


def setup(T: Path, needs: set[str], occnav: str, env: dict) -> None:
    (T / "worlds").mkdir(parents=True)
    for name, text in world_files().items():
        p = T / "worlds" / name
        p.write_bytes(text) if isinstance(text, bytes) else p.write_text(text)
    (T / "cfg").mkdir()
    for name, text in trial_configs().items():
        (T / "cfg" / name).write_text(text)
    (T / "exp").mkdir()
    for name, text in experiment_files(T).items():
        (T / "exp" / name).write_text(text)
    (T / "blocker").write_text("a regular file: nothing can be created under it\n")
    (T / "existing.json").write_text("{}\n")
    if "ssc" in needs:
        write_tiny_ssc(T / "ssc")
    if "ckpt" in needs:
        write_checkpoints(T / "ckpt")
    if "score" in needs:
        write_score_data(T / "score")
    if "bench" in needs:
        write_bench(T, occnav, env)


# ---------------------------------------------------------------- cases --------------
def cases(cuda: bool) -> list[Case]:
    W, C, E = "{T}/worlds", "{T}/cfg", "{T}/exp"
    tiny = ["--config", f"{C}/tiny.yaml"]
    out: list[Case] = []

    def add(name, args, expect="error", needs=(), note=""):
        out.append(Case(name, args, expect, tuple(needs), note))

    # -- top level
    add("no command", [], "either", note="prints help")
    add("unknown command", ["fly"])
    add("world: no action", ["world"])

    # -- world check
    wc = ["world", "check"]
    for f, expect, note in [
        ("malformed.yaml", "error", "unclosed bracket"),
        ("dup_top.yaml", "error", "goal twice"),
        ("dup_nested.yaml", "error", "center twice in one object"),
        ("empty_file.yaml", "error", ""),
        ("comment_only.yaml", "error", ""),
        ("list.yaml", "error", "a list, not a mapping"),
        ("scalar.yaml", "error", ""),
        ("no_goal.yaml", "error", ""),
        ("unknown_top.yaml", "error", ""),
        ("unknown_obj.yaml", "error", ""),
        ("objects_5000.yaml", "error", "beyond MAX_OBJECTS"),
        ("objects_2000.yaml", "ok", "exactly at the object limit"),
        ("bounds_1e6.yaml", "error", ""),
        ("extent_201.yaml", "error", "201 m > 200 m"),
        ("radius_1e300.yaml", "error", ""),
        ("size_1e300.yaml", "error", ""),
        ("center_nan.yaml", "error", ""),
        ("bounds_inf.yaml", "error", ""),
        ("start_eq_goal.yaml", "error", ""),
        ("start_outside.yaml", "error", ""),
        ("goal_outside.yaml", "error", ""),
        ("start_in_box.yaml", "error", ""),
        ("negative_size.yaml", "error", ""),
        ("zero_size.yaml", "error", ""),
        ("negative_radius.yaml", "error", ""),
        ("bad_class.yaml", "error", ""),
        ("bad_shape.yaml", "error", ""),
        ("string_numbers.yaml", "error", ""),
        ("bool_numbers.yaml", "error", "start: [true, false]"),
        ("start_3d.yaml", "error", ""),
        ("bounds_3.yaml", "error", ""),
        ("inverted_bounds.yaml", "error", ""),
        ("bad_ground.yaml", "error", ""),
        ("objects_not_list.yaml", "error", ""),
        ("empty_world.yaml", "warn", "objects: [] may be meant"),
        ("no_objects_key.yaml", "warn", ""),
        ("alias_bomb.yaml", "error", "9^9 aliased elements"),
        ("garbage.yaml", "error", "binary bytes"),
        ("nosuch.yaml", "error", "missing file"),
    ]:
        add(f"world check {f}", wc + [f"{W}/{f}"], expect, note=note)
    add("world check a folder", wc + ["{T}/worlds"])
    add("world check under a file", wc + ["{T}/blocker/w.yaml"])
    add("world check good + bad", wc + [f"{W}/good.yaml", f"{W}/dup_top.yaml"], note="must still exit non-zero")
    add("world check good", wc + [f"{W}/good.yaml"], "ok")

    # -- world render
    wr = ["world", "render"]
    add("render --out FILE/sub", wr + [f"{W}/good.yaml", "--out", "{T}/blocker/sub.png"])
    add("render --out a folder", wr + [f"{W}/good.yaml", "--out", "{T}/worlds"])
    add("render malformed world", wr + [f"{W}/malformed.yaml", "--out", "{T}/r1.png"])
    add("render 5000 objects", wr + [f"{W}/objects_5000.yaml", "--out", "{T}/r2.png"])
    add("render unknown family", wr + ["atlantis:1", "--out", "{T}/r3.png"])
    add("render family seed -1", wr + ["urban:-1", "--out", "{T}/r4.png"])
    add("render family seed abc", wr + ["urban:abc", "--out", "{T}/r5.png"])
    add("render good", wr + [f"{W}/good.yaml", "--out", "{T}/r_ok.png"], "ok")

    # -- world generate
    wg = ["world", "generate"]
    add("generate --seed -1", wg + ["urban", "--seed", "-1", "--out", "{T}/g1.yaml"])
    add("generate --seed abc", wg + ["urban", "--seed", "abc", "--out", "{T}/g2.yaml"])
    add("generate --seed 1.5", wg + ["urban", "--seed", "1.5", "--out", "{T}/g3.yaml"])
    add("generate unknown family", wg + ["atlantis", "--seed", "0", "--out", "{T}/g4.yaml"])
    add("generate --out FILE/sub", wg + ["urban", "--seed", "0", "--out", "{T}/blocker/g.yaml"])
    add("generate --out a folder", wg + ["urban", "--seed", "0", "--out", "{T}/worlds"])
    add("generate --name ''", wg + ["urban", "--seed", "0", "--out", "{T}/g5.yaml", "--name", ""], "warn")
    add("generate --seed 10**30", wg + ["urban", "--seed", str(10 ** 30), "--out", "{T}/g6.yaml"], "either",
        note="numpy takes any seed >= 0")

    # -- plan
    pw = ["plan", f"{W}/good.yaml"]
    add("plan --seed -1", pw + ["--seed", "-1"])
    add("plan missing world", ["plan", f"{W}/nosuch.yaml"])
    add("plan bad world", ["plan", f"{W}/start_eq_goal.yaml"])
    add("plan --planner NoSuch", pw + ["--planner", "NoSuchPlanner"])
    add("plan --time-budget -5", pw + ["--time-budget", "-5"])
    add("plan --time-budget nan", pw + ["--time-budget", "nan"])
    add("plan --time-budget 0", pw + ["--time-budget", "0"])
    add("plan --iterations 0", pw + ["--iterations", "0"])
    add("plan --iterations -10", pw + ["--iterations", "-10"])
    add("plan --iterations abc", pw + ["--iterations", "abc"])
    add("plan --unknown sideways", pw + ["--unknown", "sideways"])
    add("plan --out FILE/sub", pw + ["--out", "{T}/blocker/p.json"])
    add("plan --plot a folder", pw + ["--plot", "{T}"])
    add("plan good", pw + ["--iterations", "300", "--out", "{T}/plan_ok.json"], "ok")

    # -- trial (tiny config everywhere: a missed check costs seconds, not minutes)
    tw = ["trial", "--world", f"{W}/good.yaml"]

    def tout(n):
        return ["--out", f"{{T}}/trial_{n}"]

    add("trial --seed -1", tw + ["--seed", "-1"] + tout(1) + tiny)
    add("trial --seed abc", tw + ["--seed", "abc"] + tout(2) + tiny)
    add("trial unknown perception", tw + ["--perception", "telepathy"] + tout(3) + tiny)
    add("trial oracle:recall=2", tw + ["--perception", "oracle:recall=2"] + tout(4) + tiny)
    add("trial oracle:recall=-0.1", tw + ["--perception", "oracle:recall=-0.1"] + tout(5) + tiny)
    add("trial oracle:foo=1", tw + ["--perception", "oracle:foo=1"] + tout(6) + tiny)
    add("trial oracle:recall=abc", tw + ["--perception", "oracle:recall=abc"] + tout(7) + tiny)
    add("trial oracle:recall", tw + ["--perception", "oracle:recall"] + tout(8) + tiny, note="no '='")
    add("trial none:recall=1", tw + ["--perception", "none:recall=1"] + tout(9) + tiny)
    add("trial user module missing", tw + ["--perception", "nosuch_pkg.mod:Cls"] + tout(10) + tiny)
    add("trial user class missing", tw + ["--perception", "occnav.perception:NoSuchClass"] + tout(11) + tiny)
    add("trial --checkpoint for none", tw + ["--checkpoint", "{T}/ckpt/occrwkv_tiny.pt"] + tout(12) + tiny)
    add("trial --checkpoint for oracle", tw + ["--perception", "oracle", "--checkpoint", "x.pt"] + tout(13) + tiny)
    add("trial corrupt checkpoint", tw + ["--perception", "occrwkv", "--checkpoint", "{T}/ckpt/corrupt.pt"]
        + tout(14) + tiny, needs=["ckpt"])
    add("trial truncated checkpoint", tw + ["--perception", "occrwkv", "--checkpoint", "{T}/ckpt/truncated.pt"]
        + tout(15) + tiny, needs=["ckpt"])
    add("trial missing checkpoint", tw + ["--perception", "occrwkv", "--checkpoint", "{T}/ckpt/nosuch.pt"]
        + tout(16) + tiny)
    add("trial sconet ckpt as occrwkv", tw + ["--perception", "occrwkv", "--checkpoint",
                                              "{T}/ckpt/sconet_tiny.pt"] + tout(17) + tiny, needs=["ckpt"])
    add("trial --out existing file", tw + ["--out", "{T}/existing.json"] + tiny)
    add("trial --out FILE/sub", tw + ["--out", "{T}/blocker/sub"] + tiny)
    add("trial missing world", ["trial", "--world", f"{W}/nosuch.yaml"] + tout(18) + tiny)
    add("trial bad world", ["trial", "--world", f"{W}/dup_top.yaml"] + tout(19) + tiny)
    add("trial world forest:-3", ["trial", "--world", "forest:-3"] + tout(20) + tiny)
    add("trial world atlantis:0", ["trial", "--world", "atlantis:0"] + tout(21) + tiny)
    for i, (cfg, note) in enumerate([("nosuch.yaml", "missing"), ("cfg_malformed.yaml", ""),
                                     ("cfg_unknown.yaml", ""), ("cfg_neg_time.yaml", ""),
                                     ("cfg_nan_time.yaml", ""), ("cfg_hres0.yaml", ""),
                                     ("cfg_bad_lidar.yaml", ""), ("cfg_dup.yaml", "time_limit_s twice"),
                                     ("cfg_string.yaml", "time_limit_s: fast"), ("cfg_list.yaml", ""),
                                     ("cfg_control_dt0.yaml", ""), ("cfg_bad_map.yaml", "")]):
        add(f"trial --config {cfg}", tw + tout(30 + i) + ["--config", f"{C}/{cfg}"], note=note)
    add("trial --animate-every -1", tw + tout(50) + tiny + ["--animate", "--animate-every", "-1"])
    add("trial --animate-every 0", tw + tout(51) + tiny + ["--animate", "--animate-every", "0"])
    add("trial good (tiny)", tw + tout(52) + tiny, "ok", note="a real 8 s-sim trial")
    add("trial good, trial: mapping", tw + tout(53) + ["--config", f"{C}/tiny_trial_mapping.yaml"], "ok")

    # -- bench
    n = iter(range(1000))

    def bench(*extra, exp="exp_ok.yaml", expect="error", needs=(), note="", name=None):
        k = next(n)
        args = ["bench", f"{E}/{exp}", "--out", f"{{T}}/b{k}", "--no-plots", "--no-progress", *extra]
        add(name or f"bench {exp} {' '.join(extra)}".strip(), args, expect, needs, note)

    bench("--workers", "-1")
    bench("--workers", "abc")
    bench("--trials", "0")
    bench("--trials", "-3")
    bench("--trials", str(10 ** 12), "--workers", "1", note="10^12 trials")
    bench("--seed", "-1")
    bench("--seed", "-1", "--workers", "2", name="bench --seed -1 --workers 2", note="fails up front?")
    bench("--seed", str(10 ** 30), "--workers", "0", expect="either", note="a real trial if accepted")
    bench(exp="exp_unknown_key.yaml")
    bench(exp="exp_dup_key.yaml")
    bench(exp="exp_list.yaml")
    bench(exp="exp_malformed.yaml")
    bench(exp="exp_no_worlds.yaml")
    bench(exp="exp_empty_worlds.yaml")
    bench(exp="exp_empty_perception.yaml")
    bench(exp="exp_string_time.yaml")
    bench(exp="exp_trial_unknown.yaml")
    bench(exp="exp_missing_world.yaml")
    bench(exp="exp_bad_world.yaml")
    bench(exp="exp_bad_family.yaml")
    bench(exp="exp_neg_family_seed.yaml")
    bench(exp="exp_trials_string.yaml")
    bench(exp="nosuch.yaml", name="bench missing experiment")
    bench("--checkpoint", "occrwkv", name="bench --checkpoint without =")
    bench("--checkpoint", "none=x.pt", name="bench --checkpoint none=x.pt")
    bench("--checkpoint", "oracle=x.pt", "--perception", "oracle", name="bench --checkpoint oracle=x.pt")
    bench("--checkpoint", "occrwkv={T}/ckpt/corrupt.pt", "--perception", "occrwkv",
          needs=["ckpt"], name="bench corrupt checkpoint")
    bench("--checkpoint", "occrwkv={T}/ckpt/nosuch.pt", "--perception", "occrwkv",
          name="bench missing checkpoint")
    bench("--checkpoint", "occrwkv={T}/ckpt/occrwkv_tiny.pt", "--perception", "none", expect="warn",
          needs=["ckpt"], name="bench checkpoint of a module not run", note="ignored silently?")
    bench("--checkpoint", "telepathy=x.pt", name="bench checkpoint of an unknown module")
    bench("--perception", "telepathy")
    bench("--perception", "oracle:recall=2")
    bench("--perception", "oracle:foo=1")
    bench("--perception", "")
    bench("--perception", "none,none", expect="warn", needs=["bench"], note="the same trials twice?")
    bench("--worlds", f"{W}/nosuch.yaml")
    bench("--worlds", f"{W}/dup_top.yaml")
    bench("--worlds", f"{W}/objects_5000.yaml")
    bench("--keep-errors", expect="warn", needs=["bench"], note="without --resume")
    add("bench --out FILE/sub", ["bench", f"{E}/exp_ok.yaml", "--out", "{T}/blocker/sub", "--no-plots"])
    add("bench --out existing file", ["bench", f"{E}/exp_ok.yaml", "--out", "{T}/existing.json", "--no-plots"])
    for v, expect in [("garbage", "warn"), ("null", "warn"), ("list", "warn"), ("number", "warn"),
                      ("no_fields", "warn"), ("garbage_middle", "warn"), ("truncated_tail", "either"),
                      ("jsonl_is_dir", "error")]:
        add(f"bench --resume, trials.jsonl {v}",
            ["bench", f"{E}/exp_ok.yaml", "--out", f"{{T}}/bench/{v}", "--resume", "--no-plots",
             "--no-progress", "--workers", "0"], expect, ["bench"])

    # -- report
    for v, expect in [("garbage", "warn"), ("null", "warn"), ("list", "warn"), ("number", "warn"),
                      ("fast", "warn"), ("success_string", "warn"), ("no_fields", "warn"),
                      ("garbage_middle", "warn"), ("all_garbage", "error"), ("empty", "error"),
                      ("no_jsonl", "error"), ("jsonl_is_dir", "error"), ("base", "ok")]:
        add(f"report {v}", ["report", f"{{T}}/bench/{v}", "--no-plots"], expect, ["bench"])
    add("report missing dir", ["report", "{T}/nosuch"])
    add("report a file", ["report", "{T}/blocker"])

    # -- dataset (one world, one frame: a missed check costs seconds)
    def ds(name, *extra, expect="error", fam="urban"):
        k = next(n)
        base = {"--families": fam, "--worlds": "1", "--frames-per-world": "1", "--val-worlds": "1",
                "--test-family": "none", "--out": f"{{T}}/ds{k}"}
        for flag, value in zip(extra[::2], extra[1::2]):  # flag/value pairs; a default is replaced
            base[flag] = value
        args = ["dataset", "--no-progress"] + [x for kv in base.items() for x in kv]
        add(f"dataset {name}", args, expect)

    ds("--worlds 0", "--worlds", "0")
    ds("--worlds -1", "--worlds", "-1")
    ds("--frames-per-world 0", "--frames-per-world", "0")
    ds("--frames-per-world -5", "--frames-per-world", "-5")
    ds("--frames-per-world 10**12", "--frames-per-world", str(10 ** 12))
    ds("--families atlantis", "--families", "atlantis")
    ds("--families ''", "--families", "")
    ds("--families urban,urban", "--families", "urban,urban", expect="either")
    ds("--out FILE/sub", "--out", "{T}/blocker/ds")
    ds("--out existing file", "--out", "{T}/existing.json")
    ds("--fly-fraction 2", "--fly-fraction", "2")
    ds("--fly-fraction nan", "--fly-fraction", "nan")
    ds("--goal-facing-fraction -0.5", "--goal-facing-fraction", "-0.5")
    ds("--azimuth-steps 0", "--azimuth-steps", "0")
    ds("--azimuth-steps -1", "--azimuth-steps", "-1")
    ds("--workers -1", "--workers", "-1")
    ds("--test-family atlantis", "--test-family", "atlantis")
    ds("--test-family = the only family", "--test-family", "urban")
    ds("--val-worlds -1", "--val-worlds", "-1")
    ds("--seed -1", "--seed", "-1")
    ds("--lidar nosuch", "--lidar", "nosuch")

    # -- train (tiny dataset, tiny model)
    def train(name, *extra, expect="error", needs=("ssc",), data="{T}/ssc"):
        k = next(n)
        args = ["train", "--model", "occrwkv", "--config", "tiny", "--data", data, "--out", f"{{T}}/tr{k}",
                "--epochs", "1", "--max-frames", "1", "--log", "none"]
        extra = list(extra)
        for i in range(0, len(extra) - 1, 2):  # a flag given again replaces the default
            if extra[i] in args:
                j = args.index(extra[i])
                args[j + 1] = extra[i + 1]
                extra[i] = extra[i + 1] = None
        add(f"train {name}", args + [a for a in extra if a is not None], expect, needs)

    train("missing --data", data="{T}/nosuch", needs=())
    train("--data is a file", data="{T}/blocker", needs=())
    train("--epochs 0", "--epochs", "0")
    train("--epochs -1", "--epochs", "-1")
    train("--lr -1", "--lr", "-1")
    train("--lr nan", "--lr", "nan")
    train("--lr-decay -1", "--lr-decay", "-1")
    train("--batch-size 0", "--batch-size", "0")
    train("--model nosuch", "--model", "nosuch")
    train("--config nosuch", "--config", "nosuch")
    train("--config nav on tiny data", "--config", "nav")
    if not cuda:
        train("--device cuda without CUDA", "--device", "cuda")
    train("--device tpu", "--device", "tpu")
    train("--init-from corrupt", "--init-from", "{T}/ckpt/corrupt.pt", needs=("ssc", "ckpt"))
    train("--init-from missing", "--init-from", "{T}/ckpt/nosuch.pt")
    train("--init-from sconet ckpt", "--init-from", "{T}/ckpt/sconet_tiny.pt", needs=("ssc", "ckpt"))
    train("--config-file unknown key", "--config-file", f"{C}/train_unknown.yaml")
    train("--config-file malformed", "--config-file", f"{C}/train_malformed.yaml")
    train("--out FILE/sub", "--out", "{T}/blocker/run")
    train("--max-frames -1", "--max-frames", "-1")
    train("--workers -1", "--workers", "-1")
    train("--time-limit-min -1", "--time-limit-min", "-1")
    train("--val-every 0", "--val-every", "0")
    train("--resume without last.pt", "--resume")

    # -- eval (tiny dataset, tiny checkpoints)
    def ev(name, *extra, expect="error", needs=("ssc", "ckpt"), ckpt="{T}/ckpt/occrwkv_tiny.pt",
           data="{T}/ssc", model="occrwkv"):
        args = ["eval", "--model", model, "--checkpoint", ckpt, "--data", data, "--split", "val",
                "--fps-frames", "1", *extra]
        add(f"eval {name}", args, expect, needs)

    for f in ("corrupt", "empty", "truncated", "wrong_dict", "list", "nosuch", "a_folder"):
        ev(f"--checkpoint {f}.pt", ckpt=f"{{T}}/ckpt/{f}.pt")
    ev("sconet ckpt labelled occrwkv", ckpt="{T}/ckpt/sconet_tiny.pt")
    ev("nav checkpoint on tiny data", ckpt=str(ROOT / "occrwkv" / "weights" / "occrwkv_nav.pt"))
    if not cuda:
        ev("--device cuda without CUDA", "--device", "cuda")
    ev("--threads 0", "--threads", "0")
    ev("--fps-frames 0", "--fps-frames", "0")
    ev("--max-frames -1", "--max-frames", "-1")
    ev("--max-frames 0", "--max-frames", "0")
    ev("missing --data", data="{T}/nosuch")
    ev("--split nosuch", "--split", "nosuch")
    ev("--also nosuch:ckpt", "--also", "nosuch:{T}/ckpt/corrupt.pt")
    ev("--also sconet:corrupt", "--also", "sconet:{T}/ckpt/corrupt.pt")
    ev("--json FILE/sub", "--json", "{T}/blocker/e.json")
    ev("--write-predictions FILE/sub", "--write-predictions", "{T}/blocker/pred")
    ev("empty split (test)", "--split", "test")
    ev("good", "--json", "{T}/eval_ok.json", expect="ok")

    # -- score
    S = "{T}/score"

    def score(name, pred, *extra, expect="error", data=f"{S}/data", dims=("4", "4", "4")):
        args = ["score", "--dataset", data, "--predictions", pred, *(["--dims", *dims] if dims else []), *extra]
        add(f"score {name}", args, expect, ["score"])

    score("raw id 300", f"{S}/pred_300")
    score("learning id 9 as raw", f"{S}/pred_9")
    score("one prediction missing", f"{S}/pred_missing")
    score("truncated prediction", f"{S}/pred_short")
    score("prediction of a frame not in the dataset", f"{S}/pred_extra", expect="warn")
    score("no predictions", f"{S}/pred_empty")
    score("missing predictions dir", f"{S}/nosuch")
    score("missing dataset", f"{S}/pred_ok", data=f"{S}/nosuch")
    score("--dims 0 0 0", f"{S}/pred_ok", dims=("0", "0", "0"))
    score("--dims -4 4 4", f"{S}/pred_ok", dims=("-4", "4", "4"))
    score("--dims 4 4", f"{S}/pred_ok", dims=("4", "4"))
    score("--dims 8 8 8 (wrong)", f"{S}/pred_ok", dims=("8", "8", "8"))
    score("--grid nav on 4^3 data", f"{S}/pred_ok", "--grid", "nav", dims=None)
    score("--sequences 99", f"{S}/pred_ok", "--sequences", "99")
    score("--json FILE/sub", f"{S}/pred_ok", "--json", "{T}/blocker/s.json")
    score("good", f"{S}/pred_ok", "--json", "{T}/score_ok.json", expect="ok")
    return out


# ---------------------------------------------------------------- running ------------
_PROGRESS = re.compile(r"\d+%\||\d+/\d+ \[|it/s\]|s/it\]")


def message_lines(stderr: str) -> list[str]:
    """stderr lines that carry a message: no blank, argparse usage or progress-bar lines."""
    lines, in_usage = [], False
    for raw in re.split(r"[\r\n]+", stderr):
        line = raw.rstrip()
        if not line.strip():
            continue
        if line.startswith("usage:"):
            in_usage = True
            continue
        if in_usage and line[:1].isspace():
            continue
        in_usage = False
        if _PROGRESS.search(line):
            continue
        lines.append(line)
    return lines


def classify(expect: str, rc: int | None, out: str, err: str, timed_out: bool) -> tuple[str, str]:
    lines = message_lines(err)
    if timed_out:
        return "timeout", (lines[-1] if lines else "")
    if "Traceback (most recent call last)" in out + err:
        last = [l for l in lines if not l.startswith(" ")]
        return "traceback", (last[-1] if last else "")
    if rc is not None and rc < 0:
        return "crash", f"killed by signal {signal.Signals(-rc).name}"
    first = lines[0] if lines else ""
    if rc == 0:
        warned = "warning" in (out + err).lower()
        if expect == "error" or (expect == "warn" and not warned):
            return "silent acceptance", first or (out.strip().splitlines() or [""])[0]
        return "ok", first
    if expect == "ok":
        return "unexpected error", first
    return ("clean error" if len(lines) == 1 else "noisy error"), first if len(lines) <= 1 else " | ".join(lines[:3])


def run_case(case: Case, T: Path, occnav: str, env: dict, timeout: float, mem_gb: float) -> Result:
    args = [a.replace("{T}", str(T)) for a in case.args]
    command = "occnav " + " ".join(a if a and " " not in a else repr(a) for a in args)
    wrapped = ["sh", "-c", f'ulimit -v {int(mem_gb * 1024 * 1024)}; exec "$@"', "sh", occnav, *args]
    t0 = time.monotonic()
    p = subprocess.Popen(wrapped, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                         env=env, cwd=T, start_new_session=True, text=True, errors="replace")
    timed_out = False
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        try:
            os.killpg(p.pid, signal.SIGKILL)  # the case's own session: it and its pool workers
        except ProcessLookupError:
            pass
        out, err = p.communicate()
    else:
        try:  # pool workers a case may have left behind
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    outcome, msg = classify(case.expect, None if timed_out else p.returncode, out, err, timed_out)
    return Result(case.name, case.expect, outcome, None if timed_out else p.returncode,
                  round(time.monotonic() - t0, 2), msg, command, err[-2000:], case.note)


def _short(s: str, n: int) -> str:
    s = s.replace(str(_T_FOR_PRINT), "T") if _T_FOR_PRINT else s
    return s if len(s) <= n else s[: n - 1] + "…"


_T_FOR_PRINT: Path | None = None


def print_table(results: list[Result]) -> None:
    w = max(len(r.name) for r in results)
    print(f"{'#':>3}  {'case':<{w}}  {'expected':<8}  {'outcome':<17}  {'rc':>4}  {'s':>5}  first line of stderr")
    for i, r in enumerate(results, 1):
        rc = "-" if r.rc is None else str(r.rc)
        print(f"{i:>3}  {r.name:<{w}}  {r.expect:<8}  {r.outcome:<17}  {rc:>4}  {r.seconds:>5.1f}  "
              f"{_short(r.message, 110)}")


def totals(results: list[Result]) -> str:
    c = {k: sum(r.outcome == k for r in results) for k in
         ("clean error", "noisy error", "traceback", "silent acceptance", "ok", "unexpected error", "crash",
          "timeout")}
    accepted = sum(r.outcome == "ok" for r in results)
    line = (f"{len(results)} tried: {c['clean error']} clean errors, {c['traceback']} tracebacks, "
            f"{c['silent acceptance']} silent acceptances, {accepted} accepted as expected")
    more = [f"{c[k]} {k}s" for k in ("noisy error", "unexpected error", "crash", "timeout") if c[k]]
    return line + (f" (also: {', '.join(more)})" if more else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per case (default 120)")
    ap.add_argument("--mem-gb", type=float, default=6.0, help="address-space limit per case (default 6 GiB)")
    ap.add_argument("--json", type=Path, help="write every result here")
    ap.add_argument("-k", "--filter", action="append", default=[],
                    help="run only cases whose name contains this (repeatable: any of them)")
    ap.add_argument("--limit", type=int, help="run only the first N selected cases")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temp folder (its path is printed)")
    ap.add_argument("--occnav", default=None, help="the occnav executable (default: .venv/bin/occnav)")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error("--jobs must be >= 1")

    occnav = a.occnav or str(ROOT / ".venv" / "bin" / "occnav")
    if not Path(occnav).exists():
        occnav = shutil.which("occnav") or occnav
    try:
        import torch
        cuda = bool(torch.cuda.is_available())
    except ImportError:
        cuda = False
    selected = cases(cuda)
    if a.filter:
        selected = [c for c in selected if any(f in c.name for f in a.filter)]
    if a.limit is not None:
        selected = selected[: a.limit]
    if a.list:
        for c in selected:
            print(f"{c.expect:<7} {c.name:<45} occnav {' '.join(c.args)}")
        print(f"{len(selected)} cases")
        return 0
    if not selected:
        print("no case selected", file=sys.stderr)
        return 2

    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MPLBACKEND", "Agg")
    env["PYTHONUNBUFFERED"] = "1"
    T = Path(tempfile.mkdtemp(prefix="occnav-bad-inputs-"))
    global _T_FOR_PRINT
    _T_FOR_PRINT = T
    try:
        needs = {x for c in selected for x in c.needs}
        t0 = time.monotonic()
        setup(T, needs, occnav, env)
        print(f"setup ({', '.join(sorted(needs)) or 'files only'}) in {time.monotonic() - t0:.1f} s; "
              f"{len(selected)} cases, {a.jobs} at a time, T = {T}", flush=True)
        done = [0]
        lock = threading.Lock()

        def one(c):
            r = run_case(c, T, occnav, env, a.timeout, a.mem_gb)
            with lock:
                done[0] += 1
                print(f"  [{done[0]}/{len(selected)}] {r.outcome:<17} {r.name}", file=sys.stderr, flush=True)
            return r

        with ThreadPoolExecutor(a.jobs) as pool:
            results = list(pool.map(one, selected))
        print()
        print_table(results)
        print()
        line = totals(results)
        print(line)
        if a.json:
            a.json.parent.mkdir(parents=True, exist_ok=True)
            a.json.write_text(json.dumps({"totals": line, "temp": str(T),
                                          "results": [asdict(r) for r in results]}, indent=1))
        return 1 if any(r.outcome in BAD_OUTCOMES for r in results) else 0
    finally:
        if a.keep:
            print(f"kept {T}", file=sys.stderr)
        else:
            shutil.rmtree(T, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
