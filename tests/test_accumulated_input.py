"""Accumulated network input: the training frames' (occrwkv.data.accumulate) equals what a
trial's map gives (occnav.mapping.local_input, input_mode accumulated), and `auto` hands each
network the input its checkpoint was trained on."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from occnav.dataset.poses import frame_layout
from occnav.errors import ConfigError
from occnav.grid import GridSpec, pose_matrix
from occnav.mapping import TRAINED_INPUT_MODES, MapConfig, VoxelMap
from occnav.perception import checkpoint_input_mode
from occnav.trial.perceiving import Perceiving
from occrwkv.data import io
from occrwkv.data.accumulate import chain_of, synthetic_chains
from occrwkv.data.dataset import INPUT_MODES as DATASET_INPUT_MODES
from occrwkv.data.dataset import GridGeometry, SSCDataset

GRID = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 1.5)), voxel_m=0.2)
# sensor poses (x, y, z, yaw) along a route; the third one flying
POSES = [(1.03, 0.57, 0.4, 0.31), (1.91, 0.88, 0.4, 0.12), (2.77, 0.71, 1.37, -0.23)]


def _scan_points(rng, pose_xyzyaw, n=300):
    """Sensor-frame returns on two walls and the ground, all in front of the sensor."""
    x, y, z, yaw = pose_xyzyaw
    world = np.concatenate([
        np.stack([np.full(n, 5.13), rng.uniform(-1.5, 2.5, n), rng.uniform(0.15, 1.3, n)], 1),
        np.stack([rng.uniform(3.0, 6.0, n), np.full(n, 2.47), rng.uniform(0.15, 1.3, n)], 1),
        np.stack([rng.uniform(2.0, 6.0, n), rng.uniform(-2.0, 2.0, n), np.full(n, 0.001)], 1)])
    T = pose_matrix(x, y, z, yaw)
    local = (world - T[:3, 3]) @ T[:3, :3]
    return local.astype(np.float32)


def _write_sequence(root, scans, generated: bool):
    seq = "00"
    for f, pts in enumerate(scans):
        io.write_points(io.frame_path(root, seq, "velodyne", f, ".bin"),
                        np.concatenate([pts, np.ones((len(pts), 1), np.float32)], 1))
        io.write_voxel_bits(io.frame_path(root, seq, "voxels", f, ".bin"), np.zeros(GRID.dims, bool))
    io.write_poses(io.sequence_dir(root, seq) / "poses.txt", np.stack([pose_matrix(*p) for p in POSES]))
    io.write_sensor_heights(io.sequence_dir(root, seq) / "sensor_height.txt", [p[2] for p in POSES])
    if generated:
        (io.sequence_dir(root, seq) / "generation.yaml").write_text("task: {frames: 3}\n")
    (root / "splits.yaml").write_text("train: ['00']\nval: ['00']\ntest: ['00']\n")


def test_training_input_equals_the_trial_maps_accumulated_input(tmp_path):
    rng = np.random.default_rng(4)
    scans = [_scan_points(rng, p) for p in POSES]
    _write_sequence(tmp_path, scans, generated=True)
    ds = SSCDataset(tmp_path, "train", GridGeometry.of(GRID), input_mode="accumulated")
    single = SSCDataset(tmp_path, "train", GridGeometry.of(GRID))
    vmap = VoxelMap((-10.0, -10.0, 10.0, 10.0), MapConfig(input_mode="accumulated"))
    extra = []
    for f, (pts, pose) in enumerate(zip(scans, POSES)):
        scan = SimpleNamespace(points=np.concatenate([pts, np.zeros((len(pts), 1), np.float32)], 1),
                               pose=pose_matrix(*pose), miss_dirs=np.zeros((0, 3), np.float32), max_range_m=30.0)
        vmap.update(scan)
        _, trial_occ, _ = vmap.local_input(scan, GRID)
        train_occ = ds.load(f)["occupancy"]
        assert train_occ.any()
        assert np.array_equal(train_occ, trial_occ), f"frame {f}: {np.argwhere(train_occ != trial_occ)[:5]}"
        assert train_occ[:, :, 0].any()                    # the ground stays in the ground layer
        _, scan_occ, _ = vmap.local_input(scan, GRID, "scan")  # this scan's returns only
        extra.append(int((train_occ & ~scan_occ).sum()))
    # frames after the first hold voxels only earlier scans saw
    assert extra[1] > 0 and extra[2] > 0
    assert single.load(2)["occupancy"].sum() == 0          # the stored single-scan input is untouched


def test_chains_follow_the_generators_frame_layout():
    for n in range(1, 40):
        start, main, extra = frame_layout(n, extra_route=n >= 4)   # the generator draws one from 4 frames
        chains = synthetic_chains(n)
        assert [len(c) for c in chains if len(c)] == [x for x in (start + main, extra) if x]
        assert [f for c in chains for f in c] == list(range(n))
    frames = [f"{i:06d}" for i in range(14)]
    ch = chain_of(frames, synthetic=True)
    assert ch["000008"] == frames[:9] and ch["000009"] == ["000009"] and ch["000013"] == frames[9:]
    assert chain_of(frames, synthetic=False)["000013"] == frames       # a real drive: one chain


def test_auto_gives_each_module_its_checkpoints_input():
    cfg = SimpleNamespace(map=MapConfig(), perception_uses_map_scan=False, prediction_min_confidence=0.0,
                          prediction_persistence=1, prediction_risk_min_confidence=None, perception_period_s=0.5, latency_mode=False)
    assert cfg.map.input_mode == "auto"
    assert Perceiving(SimpleNamespace(input_mode="accumulated"), cfg, (0, 0)).input_mode == "accumulated"
    assert Perceiving(SimpleNamespace(), cfg, (0, 0)).input_mode == "scan"      # oracle, none
    forced = SimpleNamespace(**{**vars(cfg), "map": MapConfig(input_mode="scan")})
    assert Perceiving(SimpleNamespace(input_mode="accumulated"), forced, (0, 0)).input_mode == "scan"
    assert checkpoint_input_mode({}, "x.pt") == checkpoint_input_mode(None, "x.pt") == "scan"
    assert checkpoint_input_mode({"input_mode": "accumulated"}, "x.pt") == "accumulated"
    with pytest.raises(ConfigError, match="x.pt.*input_mode"):
        checkpoint_input_mode({"input_mode": "stacked"}, "x.pt")
    assert TRAINED_INPUT_MODES == DATASET_INPUT_MODES          # the two sides of the import rule agree
    with pytest.raises(ConfigError, match="map.input_mode"):
        MapConfig(input_mode="stacked")
    with pytest.raises(ValueError, match="input_mode"):
        SSCDataset(".", "train", GridGeometry.of(GRID), input_mode="stacked", sequences=[])
