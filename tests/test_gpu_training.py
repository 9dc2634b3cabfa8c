"""The GPU training session's tools, on the CPU: a packed subset of a generated dataset unpacks to
the same files (less what training never reads), and the prepared training run trains and scores on
it, so neither rots between the sessions that have a GPU."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from occnav.dataset import DatasetConfig, generate_dataset

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("pack_data", ROOT / "experiments" / "gpu" / "pack_data.py")
pack_data = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pack_data)

DATA = DatasetConfig(families=("wall-pillars", "urban"), worlds=4, frames_per_world=2, seed=7, val_worlds=2,
                     test_worlds=0, azimuth_steps=300, route_scan_spacing_m=0.5, route_scan_h_res=150)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("gpu") / "data"
    generate_dataset(DATA, root, progress=False)
    return root


def test_a_point_beyond_what_millimetres_hold_is_refused(tmp_path):
    f = tmp_path / "000000.bin"
    np.array([[40.0, 0.0, 0.0, 0.5]], np.float32).tofile(f)
    with pytest.raises(ValueError, match="32.7 m"):
        pack_data.encode_points([f])


def test_the_families_take_turns():
    fam = {"a": "urban", "b": "urban", "c": "forest", "d": "urban", "e": "forest"}
    assert pack_data.round_robin(list(fam), fam) == ["c", "a", "e", "b", "d"]


def test_a_pack_unpacks_to_the_files_training_reads(dataset, tmp_path):
    splits = yaml.safe_load((dataset / "splits.yaml").read_text())
    r = pack_data.pack(dataset, tmp_path / "p.tar.xz", max_mb=100, val_worlds=1, progress=False)
    assert r["train"] == [str(s) for s in pack_data.round_robin(
        [str(s) for s in splits["train"]], {str(s): pack_data.family_of(dataset / "sequences" / str(s))
                                            for s in splits["train"]})]
    assert len(r["val"]) == 1 and r["bytes"] == (tmp_path / "p.tar.xz").stat().st_size
    out = pack_data.unpack(tmp_path / "p.tar.xz", tmp_path / "u")
    assert yaml.safe_load((out / "splits.yaml").read_text()) == {"train": r["train"], "val": r["val"], "test": []}
    for s in r["train"] + r["val"]:
        src = dataset / "sequences" / s
        for f in src.rglob("*"):
            if not f.is_file():
                continue
            copy = out / f.relative_to(dataset)
            assert copy.exists() != (f.suffix == ".occluded"), f
            if f.parent.name == "velodyne":     # millimetres on the way: within 0.5 mm, intensity 1e-5
                a, b = (np.fromfile(x, np.float32).reshape(-1, 4) for x in (f, copy))
                assert a.shape == b.shape and len(a) > 0
                assert np.abs(a[:, :3] - b[:, :3]).max() <= 0.5e-3 + 1e-6 and np.abs(a[:, 3] - b[:, 3]).max() < 1e-5
            elif f.name == pack_data.ROUTE_FILE:   # the same arrays, rewritten
                with np.load(f) as a, np.load(copy) as b:
                    assert set(a.files) == set(b.files) and len(a["cells"]) > 0
                    for k in a.files:
                        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
            elif f.suffix != ".occluded":
                assert copy.read_bytes() == f.read_bytes(), f
    assert not list(out.glob("sequences/*/" + pack_data.POINTS_MEMBER))
    assert not list(out.glob("sequences/*/" + pack_data.ROUTE_MEMBER))
    small = pack_data.pack(dataset, tmp_path / "s.tar.xz", max_mb=r["bytes"] / 1e6 * 0.6, val_worlds=1,
                           progress=False)
    assert 1 <= len(small["train"]) < len(r["train"]) and small["bytes"] < r["bytes"]
    with pytest.raises(ValueError, match="not one training sequence fits"):
        pack_data.pack(dataset, tmp_path / "none.tar.xz", max_mb=1e-3, val_worlds=0, progress=False)


def test_the_prepared_run_trains_and_scores_on_a_pack(dataset, tmp_path):
    pack_data.pack(dataset, tmp_path / "p.tar.xz", max_mb=100, val_worlds=1, progress=False)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(ROOT / "experiments/gpu/train_nav.py"), "--pack", str(tmp_path / "p.tar.xz"),
                        "--device", "auto", "--max-steps", "2", "--batch-size", "2", "--workers", "0",
                        "--val-every-steps", "1", "--val-frames", "1", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, env={"OMP_NUM_THREADS": "1", "PATH": ""})
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 2 and s["last"]["frames"] == s["start"]["frames"] == 2
    assert 0 < s["last"]["iou"] <= 1 and s["last"] != s["start"]     # it trained: the scores moved
    assert {"last.pt", "best.pt", "epochs.csv", "summary.json"} <= {p.name for p in out.iterdir()}


def test_keep_spread_takes_frames_evenly_across_the_split(dataset):
    from occnav.grid import NAV_GRID
    from occrwkv.data.dataset import GridGeometry, SSCDataset

    ds = SSCDataset(dataset, "train", GridGeometry.of(NAV_GRID))
    frames = list(ds.frames)
    assert len(frames) == 8
    ds.keep_spread(3)
    assert ds.frames == [frames[0], frames[4], frames[7]]    # round(0, 3.5, 7)
    ds.keep_spread(None)
    assert len(ds.frames) == 3
