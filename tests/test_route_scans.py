"""Route scans (`occnav dataset --route-scan-spacing`): a frame's accumulated input holds what the
mapping scans along its route saw, quantised as a trial's world map, and the frames stay as they were."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from occnav.dataset import DatasetConfig, generate_dataset
from occnav.dataset import route_scans as R
from occnav.grid import NAV_GRID, pose_matrix
from occnav.mapping import MapConfig, VoxelMap
from occrwkv.data import accumulate, io
from occrwkv.data.dataset import GridGeometry, SSCDataset

from test_accumulated_input import GRID, POSES, _scan_points, _write_sequence

BASE = DatasetConfig(families=("wall-pillars", "urban"), worlds=1, frames_per_world=5, seed=3, val_worlds=0,
                     test_worlds=0, azimuth_steps=300)
ROUTED = DatasetConfig(**{**BASE.__dict__, "route_scan_spacing_m": 0.5, "route_scan_h_res": 150})


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("route")
    generate_dataset(BASE, root / "plain", progress=False)
    generate_dataset(ROUTED, root / "routed", progress=False)
    return root / "plain", root / "routed"


def test_route_scans_leave_the_frames_as_they_were(pair):
    plain, routed = pair
    for f in sorted(plain.rglob("*")):
        rel = f.relative_to(plain)
        if f.is_file() and rel.name not in ("dataset.yaml", "generation.yaml"):
            assert (routed / rel).read_bytes() == f.read_bytes(), rel
    seqs = [d for d in (routed / "sequences").iterdir() if d.is_dir()]
    assert seqs and all((d / accumulate.ROUTE_CELLS).is_file() for d in seqs)
    assert not any((d / accumulate.ROUTE_CELLS).exists() for d in (plain / "sequences").iterdir())


def test_route_cells_make_the_accumulated_input_denser(pair):
    plain, routed = pair
    geo = GridGeometry.of(NAV_GRID)
    a = SSCDataset(plain, "train", geo, input_mode="accumulated")
    b = SSCDataset(routed, "train", geo, input_mode="accumulated")
    assert len(a) == len(b) == 5
    with np.load(routed / "sequences" / a.frames[0][0] / accumulate.ROUTE_CELLS) as z:
        owners = set(z["frame"].tolist())
    assert owners and owners <= {1, 2, 3, 4}            # never the start frame, which is at arc 0
    grew = []
    for i in range(len(a)):
        occ_a, occ_b = a.load(i)["occupancy"], b.load(i)["occupancy"]
        assert not (occ_a & ~occ_b).any(), f"frame {i} lost voxels"
        grew.append(int(occ_b.sum() - occ_a.sum()))
    assert grew[0] == 0 and max(grew) > 0, grew


def test_route_cells_are_the_trial_maps_voxels(tmp_path):
    """Frame 1's input = a trial map fed frame 0, two route scans and frame 1, resampled."""
    rng = np.random.default_rng(9)
    scans = [_scan_points(rng, p) for p in POSES]
    _write_sequence(tmp_path, scans, generated=True)
    between = [(1.35, 0.7, 0.4, 0.2), (1.62, 0.8, 0.4, 0.15)]
    extra = [_scan_points(rng, p, n=200) for p in between]
    cells = np.concatenate([R.world_cells(pts, pose_matrix(*p), GRID.voxel_m, GRID.lims[2][0])
                            for pts, p in zip(extra, between)])
    accumulate.write_route_cells(io.sequence_dir(tmp_path, "00"), cells, np.full(len(cells), 1), GRID.voxel_m,
                        GRID.lims[2][0])
    ds = SSCDataset(tmp_path, "train", GridGeometry.of(GRID), input_mode="accumulated")
    vmap = VoxelMap((-10.0, -10.0, 10.0, 10.0), MapConfig(input_mode="accumulated"))

    def feed(pts, pose):
        scan = SimpleNamespace(points=np.concatenate([pts, np.zeros((len(pts), 1), np.float32)], 1),
                               pose=pose_matrix(*pose), miss_dirs=np.zeros((0, 3), np.float32), max_range_m=30.0)
        vmap.update(scan)
        return scan

    s0 = feed(scans[0], POSES[0])
    assert np.array_equal(ds.load(0)["occupancy"], vmap.local_input(s0, GRID)[1])   # route cells are not frame 0's
    for pts, p in zip(extra, between):
        feed(pts, p)
    s1 = feed(scans[1], POSES[1])
    trial = vmap.local_input(s1, GRID)[1]
    train = ds.load(1)["occupancy"]
    assert not (trial & ~train).any(), np.argwhere(trial & ~train)[:5]
    # The map is a log-odds map: a voxel that rays crossed several times before its first return
    # stays below occupancy, where the training input (every return) has it. Rare: under 1 %.
    assert (train & ~trial).sum() <= 0.01 * train.sum() and train.sum() > trial.sum() * 0.99
    assert (train & ~ds_plain(tmp_path).load(1)["occupancy"]).any()   # the route scans added voxels


def ds_plain(root):
    """The same sequence without its route cells."""
    import shutil

    copy = Path(str(root) + "_plain")
    if not copy.exists():
        shutil.copytree(root, copy)
        (io.sequence_dir(copy, "00") / accumulate.ROUTE_CELLS).unlink()
    return SSCDataset(copy, "train", GridGeometry.of(GRID), input_mode="accumulated")


def test_bad_route_cells_and_spacing_are_one_line_errors(tmp_path, capsys):
    from occnav.cli import main

    rc = main(["dataset", "--families", "urban", "--worlds", "1", "--frames-per-world", "1",
               "--route-scan-spacing", "0", "--out", str(tmp_path / "x"), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--route-scan-spacing" in err and "must be positive" in err and "Traceback" not in err
    rng = np.random.default_rng(1)
    _write_sequence(tmp_path, [_scan_points(rng, p) for p in POSES], generated=True)
    (io.sequence_dir(tmp_path, "00") / accumulate.ROUTE_CELLS).write_bytes(b"not a zip")
    with pytest.raises(io.SSCDataError, match="route_cells.npz.*unreadable"):
        SSCDataset(tmp_path, "train", GridGeometry.of(GRID), input_mode="accumulated").load(1)
