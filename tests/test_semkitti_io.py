"""SemanticKITTI file formats, learning maps, downsampling, splits and the SSC dataset."""
from __future__ import annotations

import numpy as np
import pytest

from occrwkv.data import io
from occrwkv.data.dataset import SSCDataset, collate
from occrwkv.data.downsample import downsample_labels
from occrwkv.data.labels import LEARNING_MAP_INV, learning_to_raw, raw_to_completion, raw_to_learning
from occrwkv.data.splits import KITTI_SPLITS, split_sequences

TINY_LIMS = ((0.0, 6.4), (-3.2, 3.2), (-0.1, 1.5))
TINY_DIMS = (32, 32, 8)
RAW_OF = np.array([LEARNING_MAP_INV[i] for i in range(20)], dtype=np.uint16)


def write_tiny_frame(root, seq, frame, rng, height=0.0, labelled=True, n_points=400):
    """A frame of the tiny grid: road layer + 3 boxes; points inside occupied voxels.
    Returns the learning-id grid. Invalid: the last two x slices."""
    label = np.zeros(TINY_DIMS, dtype=np.uint8)
    label[:, :, 0] = 9
    for _ in range(3):
        x0, y0 = rng.integers(2, 26, size=2)
        label[x0:x0 + 4, y0:y0 + 3, 1:5] = rng.choice([1, 13, 15])
    occ_idx = np.argwhere(label > 0)
    pick = occ_idx[rng.integers(0, len(occ_idx), size=n_points)]
    origin = np.array([lo for lo, _ in TINY_LIMS])
    xyz = origin + (pick + rng.uniform(0.05, 0.95, size=pick.shape)) * 0.2
    grid_pts = np.concatenate([xyz, rng.uniform(0, 1, (len(xyz), 1))], 1).astype(np.float32)
    occupancy = np.zeros(TINY_DIMS, dtype=bool)
    occupancy[tuple(pick.T)] = True
    sensor = grid_pts.copy()
    sensor[:, 2] -= height
    io.write_points(io.frame_path(root, seq, "velodyne", frame, ".bin"), sensor)
    io.write_voxel_bits(io.frame_path(root, seq, "voxels", frame, ".bin"), occupancy)
    if labelled:
        io.write_point_labels(io.frame_path(root, seq, "labels", frame, ".label"), RAW_OF[label[tuple(pick.T)]])
        invalid = np.zeros(TINY_DIMS, dtype=bool)
        invalid[-2:] = True
        io.write_voxel_labels(io.frame_path(root, seq, "voxels", frame, ".label"), RAW_OF[label])
        io.write_voxel_bits(io.frame_path(root, seq, "voxels", frame, ".invalid"), invalid)
        io.write_voxel_bits(io.frame_path(root, seq, "voxels", frame, ".occluded"), ~occupancy)
    return label


def write_tiny_dataset(root, frames=None, seed=0, test_frames=0):
    """sequences 00 (train), 01 (val) and optionally 02 (test, unlabelled) + splits.yaml."""
    frames = dict(frames or {"00": 2, "01": 1})
    rng = np.random.default_rng(seed)
    for seq, n in list(frames.items()) + ([("02", test_frames)] if test_frames else []):
        heights = [0.5 + 0.1 * f for f in range(n)]
        for f in range(n):
            write_tiny_frame(root, seq, f, rng, height=heights[f], labelled=seq != "02")
        io.write_sensor_heights(io.sequence_dir(root, seq) / "sensor_height.txt", heights)
        io.write_poses(io.sequence_dir(root, seq) / "poses.txt", np.tile(np.eye(4), (n, 1, 1)))
    (root / "splits.yaml").write_text("train: ['00']\nval: ['01']\ntest: ['02']\n")
    return root


def test_packed_bit_order_hand_computed(tmp_path):
    grid = np.zeros((2, 2, 4), dtype=bool)  # 16 voxels -> 2 bytes
    grid[0, 0, 0] = True   # voxel 0 -> bit 7 of byte 0
    grid[0, 1, 3] = True   # linear 7 -> bit 0 of byte 0
    grid[1, 0, 1] = True   # linear 9 -> bit 6 of byte 1
    path = tmp_path / "000000.bin"
    io.write_voxel_bits(path, grid)
    assert path.read_bytes() == bytes([0x81, 0x40])
    assert np.array_equal(io.read_voxel_bits(path, (2, 2, 4)), grid)


def test_round_trip_every_file_type(tmp_path):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(37, 4)).astype(np.float32)
    io.write_points(tmp_path / "p.bin", pts)
    assert (tmp_path / "p.bin").stat().st_size == 37 * 16
    assert np.array_equal(io.read_points(tmp_path / "p.bin"), pts)

    sem = rng.integers(0, 260, size=37).astype(np.uint16)
    inst = rng.integers(0, 1000, size=37)
    io.write_point_labels(tmp_path / "p.label", sem, inst)
    raw = io.read_point_labels(tmp_path / "p.label", 37)
    assert raw.dtype == np.uint32 and np.array_equal(io.semantic_ids(raw), sem)
    assert np.array_equal(raw >> 16, inst)

    dims = (8, 4, 16)
    for ext in (".bin", ".invalid", ".occluded"):
        bits = rng.random(dims) < 0.3
        io.write_voxel_bits(tmp_path / f"v{ext}", bits)
        assert (tmp_path / f"v{ext}").stat().st_size == 8 * 4 * 16 // 8
        assert np.array_equal(io.read_voxel_bits(tmp_path / f"v{ext}", dims), bits)
    vlab = rng.integers(0, 260, size=dims).astype(np.uint16)
    io.write_voxel_labels(tmp_path / "v.label", vlab)
    assert (tmp_path / "v.label").stat().st_size == 8 * 4 * 16 * 2
    assert np.array_equal(io.read_voxel_labels(tmp_path / "v.label", dims), vlab)

    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, 3] = rng.normal(size=(3, 3))
    poses[1, :3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    io.write_poses(tmp_path / "poses.txt", poses)
    assert np.allclose(io.read_poses(tmp_path / "poses.txt"), poses)
    calib = {"P0": np.eye(4), "Tr": poses[1]}
    io.write_calib(tmp_path / "calib.txt", calib)
    back = io.read_calib(tmp_path / "calib.txt")
    assert list(back) == ["P0", "Tr"] and np.allclose(back["Tr"], poses[1])
    io.write_sensor_heights(tmp_path / "h.txt", [0.5, 2.25])
    assert np.allclose(io.read_sensor_heights(tmp_path / "h.txt"), [0.5, 2.25])


def test_wrong_sizes_and_missing_files_raise(tmp_path):
    io.write_voxel_labels(tmp_path / "v.label", np.zeros((4, 4, 4)))
    with pytest.raises(io.SSCDataError, match="expected 512 values"):
        io.read_voxel_labels(tmp_path / "v.label", (8, 8, 8))
    with pytest.raises(io.SSCDataError, match="file not found"):
        io.read_voxel_bits(tmp_path / "nope.bin", (8, 8, 8))


def test_learning_maps_with_ignored_classes():
    raw = np.array([0, 1, 10, 52, 99, 252, 81, 0x10000 + 10])  # last: instance bits set
    assert raw_to_learning(raw).tolist() == [0, 0, 1, 0, 0, 1, 19, 1]
    assert raw_to_completion(raw).tolist() == [0, 255, 1, 255, 255, 1, 19, 1]
    assert learning_to_raw(np.arange(20)).tolist() == [0, 10, 11, 15, 18, 20, 30, 31, 32, 40, 44,
                                                       48, 49, 50, 51, 70, 71, 72, 80, 81]
    assert np.array_equal(raw_to_completion(learning_to_raw(np.arange(20))), np.arange(20))


def test_downsample_hand_made_blocks():
    lab = np.zeros((4, 2, 2), dtype=np.uint8)  # two 2x2x2 blocks along x
    lab[:2] = [[[0, 5], [5, 255]], [[7, 7], [7, 0]]]   # 7 is the most frequent class
    lab[2:] = 255
    lab[2, 0, 0] = 0                                    # only ignored + one empty -> empty
    assert downsample_labels(lab, 2).ravel().tolist() == [7, 0]
    lab[2, 0, 0] = 255                                  # all ignored -> 255
    assert downsample_labels(lab, 2).ravel().tolist() == [7, 255]
    tie = np.array([3, 3, 9, 9, 0, 0, 0, 0], dtype=np.uint8).reshape(2, 2, 2)
    assert downsample_labels(tie, 2).item() == 3        # ties: lowest id; empty never wins
    big = np.random.default_rng(0).integers(0, 20, size=(16, 16, 8)).astype(np.uint8)
    out = downsample_labels(big, 4)
    assert out.shape == (4, 4, 2)
    blk = big[4:8, 8:12, 4:8].ravel()
    counts = np.bincount(blk, minlength=20)[1:]
    assert out[1, 2, 1] == counts.argmax() + 1


def test_splits(tmp_path):
    assert split_sequences(tmp_path, "val") == ("08",)
    assert KITTI_SPLITS["train"] == ("00", "01", "02", "03", "04", "05", "06", "07", "09", "10")
    assert split_sequences(tmp_path, "test")[0] == "11" and split_sequences(tmp_path, "test")[-1] == "21"
    (tmp_path / "splits.yaml").write_text("train: [a, b]\nval: [c]\ntest: [1]\n")
    assert split_sequences(tmp_path, "train") == ("a", "b") and split_sequences(tmp_path, "test") == ("01",)
    (tmp_path / "splits.yaml").write_text("train: a\n")
    with pytest.raises(io.SSCDataError, match="train"):
        split_sequences(tmp_path, "train")


def test_dataset_loads_shifts_heights_and_ignores_invalid(tmp_path):
    write_tiny_dataset(tmp_path, {"00": 2, "01": 1}, test_frames=1)
    ds = SSCDataset(tmp_path, "train", lims=TINY_LIMS, sizes=TINY_DIMS)
    assert len(ds) == 2 and ds.frames[1] == ("00", "000001")
    raw_pts = io.read_points(io.frame_path(tmp_path, "00", "velodyne", "000001", ".bin"))
    item = ds[1]
    assert np.allclose(item["points"][:, 2], raw_pts[:, 2] + 0.6, atol=1e-5)  # sensor height 0.6
    gt = raw_to_completion(io.read_voxel_labels(io.frame_path(tmp_path, "00", "voxels", "000001", ".label"), TINY_DIMS))
    assert np.all(item["label"][-2:] == 255) and np.array_equal(item["label"][:-2], gt[:-2])
    assert item["label_1_2"].shape == (16, 16, 4) and item["label_1_8"].shape == (4, 4, 1)
    idx = np.floor((item["points"][:, :3] - [0, -3.2, -0.1]) / 0.2).astype(int)
    assert item["occupancy"][tuple(idx.T)].all()
    assert np.all(item["label"][tuple(idx.T)] == np.where(idx[:, 0] >= 30, 255, item["point_labels"]))
    test = SSCDataset(tmp_path, "test", lims=TINY_LIMS, sizes=TINY_DIMS)[0]
    assert not test["has_label"] and np.all(test["label"] == 255) and np.all(test["point_labels"] == 0)
    batch = collate([ds[0], ds[1]])
    assert batch["points"].shape[1] == 5 and batch["occupancy"].shape == (2, *TINY_DIMS)
    assert batch["points"][:, 0].unique().tolist() == [0.0, 1.0]
    assert batch["label"].dtype.is_floating_point is False and batch["label_1_4"].shape == (2, 8, 8, 2)


def test_flips_keep_points_in_their_flipped_voxels(tmp_path):
    write_tiny_dataset(tmp_path, {"00": 1, "01": 1})
    ds = SSCDataset(tmp_path, "train", lims=TINY_LIMS, sizes=TINY_DIMS, augment=True, seed=3)
    plain = ds.load(0)
    seen = set()
    for epoch in range(12):
        ds.set_epoch(epoch)
        item = ds[0]
        seen.add(item["flip"])
        idx = np.floor((item["points"][:, :3] - [0, -3.2, -0.1]) / 0.2).astype(int)
        assert item["occupancy"][tuple(idx.T)].all()
        # labels travel with the points and with the grids
        assert np.all(item["label"][tuple(idx.T)] == np.where(item["label"][tuple(idx.T)] == 255, 255,
                                                              item["point_labels"]))
        fx, fy = item["flip"]
        expect = plain["label"][::-1 if fx else 1, ::-1 if fy else 1]
        assert np.array_equal(item["label"], expect)
        assert np.array_equal(item["label_1_2"], downsample_labels(expect, 2))
    assert seen == {(False, False), (True, False), (False, True), (True, True)}
