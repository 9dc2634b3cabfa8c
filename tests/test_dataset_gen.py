"""`occnav dataset`: files, sizes, ground truth against the LiDAR, determinism and splits."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from occnav.dataset import SEED_STRIDE, DatasetConfig, generate_dataset, observed_voxels
from occnav.grid import NAV_GRID, GridSpec
from occrwkv.data import io as kio
from occrwkv.data.labels import raw_to_learning

X, Y, Z = NAV_GRID.dims
# one train world, one val world (train family, disjoint seed), one zero-shot test world
CONFIG = DatasetConfig(families=("wall-pillars", "corridor"), worlds=1, frames_per_world=2, seed=7,
                       val_worlds=1, test_worlds=1, test_family="corridor", azimuth_steps=512)


BANDS: list = []   # the fixture's summary, per distance band


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "a"
    summary = generate_dataset(CONFIG, out, workers=1, progress=False)
    assert summary.frames == 6
    BANDS[:] = summary.supervised_fraction()
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_frame_files_have_the_format_sizes(dataset):
    for seq in ("00", "01", "02"):
        d = kio.sequence_dir(dataset, seq)
        assert kio.list_frames(dataset, seq) == ["000000", "000001"]
        for f in ("000000", "000001"):
            n_bytes = (d / "velodyne" / f"{f}.bin").stat().st_size
            assert n_bytes > 0 and n_bytes % 16 == 0
            n = n_bytes // 16
            assert (d / "labels" / f"{f}.label").stat().st_size == n * 4
            for ext in (".bin", ".invalid", ".occluded"):
                assert (d / "voxels" / f"{f}{ext}").stat().st_size == X * Y * Z // 8
            assert (d / "voxels" / f"{f}.label").stat().st_size == X * Y * Z * 2
        assert kio.read_poses(d / "poses.txt").shape == (2, 4, 4)
        assert np.allclose(kio.read_calib(d / "calib.txt")["Tr"], np.eye(4))
        assert kio.read_sensor_heights(d / "sensor_height.txt").shape == (2,)


def test_ground_truth_agrees_with_the_lidar_hits(dataset):
    from occnav.world.spec import load_world
    from occnav.world.voxelize import voxelize

    checked = 0
    for seq in ("00", "01", "02"):
        d = kio.sequence_dir(dataset, seq)
        spec = load_world(d / "world.yaml")
        poses = kio.read_poses(d / "poses.txt")
        heights = kio.read_sensor_heights(d / "sensor_height.txt")
        for k, f in enumerate(("000000", "000001")):
            pose = poses[k]
            assert np.isclose(pose[2, 3], heights[k])           # h = sensor z above the ground
            assert np.allclose(pose[2, :3], [0, 0, 1])          # gravity-aligned
            pts = kio.read_points(d / "velodyne" / f"{f}.bin")
            cls = raw_to_learning(kio.read_point_labels(d / "labels" / f"{f}.label", len(pts)))
            occ = kio.read_voxel_bits(d / "voxels" / f"{f}.bin", NAV_GRID.dims)
            gt = raw_to_learning(kio.read_voxel_labels(d / "voxels" / f"{f}.label", NAV_GRID.dims))
            occluded = kio.read_voxel_bits(d / "voxels" / f"{f}.occluded", NAV_GRID.dims)
            invalid = kio.read_voxel_bits(d / "voxels" / f"{f}.invalid", NAV_GRID.dims)
            # the world frame <- grid frame pose is the sensor pose lowered to the ground
            yaw = float(np.arctan2(pose[1, 0], pose[0, 0]))
            solid = voxelize(spec, NAV_GRID, pose=(pose[0, 3], pose[1, 3], 0.0, yaw))
            lifted = pts[:, :3].copy()
            lifted[:, 2] += np.float32(heights[k])                # p_grid = p_sensor + (0, 0, h)
            idx, inside = NAV_GRID.index(lifted)
            idx, cls = idx[inside], cls[inside]
            assert len(idx) > 500
            sensor, _ = NAV_GRID.index(np.array([[0.0, 0.0, heights[k]]]))
            assert solid[tuple(sensor[0])] == 0                 # never inside an object
            # input occupancy is exactly the voxels holding a hit, all of them seen
            expect = np.zeros(NAV_GRID.dims, bool)
            expect[idx[:, 0], idx[:, 1], idx[:, 2]] = True
            assert np.array_equal(occ, expect)
            assert not (occ & occluded).any()
            assert 0.05 < occluded.mean() < 0.99
            # the written truth keeps the solid voxelization and contains every input voxel
            assert np.array_equal(gt[solid > 0], solid[solid > 0])
            assert (gt[occ] > 0).all()
            # independent check on the spec alone: hits lie in (or next to) voxels of their class
            pad = np.pad(solid, 1)
            near = np.zeros(len(idx), bool)
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        near |= pad[idx[:, 0] + 1 + dx, idx[:, 1] + 1 + dy, idx[:, 2] + 1 + dz] == cls
            assert near.mean() > 0.9, (seq, f, near.mean())
            # nothing is unknowable in the simulator: beyond the bounds lie ground and nothing else
            assert not invalid.any()
            out = _outside_bounds_columns(spec, (pose[0, 3], pose[1, 3], yaw))
            if out.any():
                assert (gt[out, 0] > 0).all() and not gt[out, 1:].any()
            checked += 1
    assert checked == 6


def _outside_bounds_columns(spec, pose) -> np.ndarray:
    x, y, yaw = pose
    c = NAV_GRID.centers()[:, :, 0]
    wx = x + np.cos(yaw) * c[..., 0] - np.sin(yaw) * c[..., 1]
    wy = y + np.sin(yaw) * c[..., 0] + np.cos(yaw) * c[..., 1]
    x0, y0, x1, y1 = spec.bounds
    return (wx < x0 - 0.2) | (wx > x1 + 0.2) | (wy < y0 - 0.2) | (wy > y1 + 0.2)


def test_every_distance_band_is_supervised(dataset):
    bands = BANDS
    assert [b[0] for b in bands] == [0.0, 5.0, 10.0, 15.0, 20.0, 25.0]   # the grid reaches 28.6 m
    assert all(f >= 0.95 for _, _, f in bands)
    meta = yaml.safe_load((dataset / "dataset.yaml").read_text())
    assert [b["fraction"] for b in meta["supervised_fraction_per_band"]] == [pytest.approx(f) for *_, f in bands]


def test_band_counts_count_invalid_voxels_per_band():
    from occnav.dataset import band_counts, distance_bands

    grid = GridSpec(lims=((0.0, 12.0), (-2.0, 2.0), (0.0, 1.0)), voxel_m=1.0)
    bands = distance_bands(grid)
    invalid = np.zeros(grid.dims, dtype=bool)
    invalid[10:, :, 0] = True          # x 10-12 m: the 8 columns of the 10-15 m band
    counts = band_counts(invalid, bands)
    assert counts.shape == (3, 2) and counts[0, 0] == counts[0, 1]
    assert tuple(counts[2]) == (0, 8)
    assert counts[:, 1].sum() == invalid.size


def test_first_frame_is_the_trials_first_view_and_seeds_avoid_benchmarks():
    import math

    from occnav.dataset import sequence_poses
    from occnav.world.generate import generate

    spec = generate("urban", 3)
    poses = sequence_poses(spec, CONFIG, 6, np.random.default_rng(0))
    assert poses.shape == (6, 4) and np.allclose(poses[0, :3], [*spec.start, 0.0])
    yaw0 = math.atan2(spec.goal[1] - spec.start[1], spec.goal[0] - spec.start[0])
    assert abs(math.remainder(poses[0, 3] - yaw0, 2 * math.pi)) < 0.4
    from occnav.dataset import plan_sequences

    assert min(t.world_seed for t in plan_sequences(CONFIG)) >= SEED_STRIDE


def test_splits_are_disjoint_and_val_test_held_out(dataset):
    splits = yaml.safe_load((dataset / "splits.yaml").read_text())
    assert splits == {"train": ["00"], "val": ["01"], "test": ["02"]}
    meta = yaml.safe_load((dataset / "dataset.yaml").read_text())
    seqs = {s["name"]: s for s in meta["sequences"]}
    assert seqs["00"]["family"] == "wall-pillars" and seqs["01"]["family"] == "wall-pillars"
    assert seqs["02"]["family"] == "corridor"           # zero-shot: never in train or val
    assert len({s["world_seed"] for s in seqs.values()}) == 3
    assert meta["config"]["seed"] == 7 and meta["config"]["frames_per_world"] == 2


def test_same_seed_same_bytes_with_a_process_pool(dataset, tmp_path):
    generate_dataset(CONFIG, tmp_path / "b", workers=2, progress=False)
    a, b = _files(dataset), _files(tmp_path / "b")
    assert a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []


def test_rays_mark_the_voxels_they_cross():
    grid = GridSpec(lims=((0.0, 2.0), (-1.0, 1.0), (0.0, 1.0)), voxel_m=0.2)
    origin = np.array([0.0, 0.1, 0.5])
    dirs = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    seen = observed_voxels(origin, dirs, np.array([0.95, 5.0]), grid, step_m=0.1)
    # the forward ray crosses x voxels 0..4 at y index 5, z index 2; the backward one leaves the box
    assert np.argwhere(seen).tolist() == [[i, 5, 2] for i in range(5)]


def test_bad_family_is_one_line_error(capsys, tmp_path):
    from occnav.cli import main

    rc = main(["dataset", "--families", "moon", "--worlds", "1", "--frames-per-world", "1",
               "--out", str(tmp_path / "x"), "--no-progress"])
    assert rc == 2
    assert "unknown family 'moon'" in capsys.readouterr().err


def test_resume_keeps_finished_sequences_and_redoes_changed_ones(dataset, tmp_path):
    import shutil

    out = tmp_path / "r"
    shutil.copytree(dataset, out)
    kept = out / "sequences" / "00" / "voxels" / "000000.label"
    before = kept.stat().st_mtime_ns
    (out / "sequences" / "01" / "generation.yaml").unlink()      # as if interrupted in 01
    (out / "sequences" / "01" / "voxels" / "000001.label").unlink()
    generate_dataset(CONFIG, out, workers=1, progress=False, resume=True)
    assert kept.stat().st_mtime_ns == before
    assert _files(out) == _files(dataset)
