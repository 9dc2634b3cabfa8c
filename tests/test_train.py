"""Training: two steps on two tiny frames, exact resume, NaN stop, DDP on gloo."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

import occrwkv
from occnav.cli import main
from occrwkv.data import io
from occrwkv.train import TrainingDiverged, train
from test_semkitti_io import write_tiny_dataset

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("train") / "data", {"00": 2, "01": 1}, seed=2)


def _params(model) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_two_steps_write_checkpoints_and_logs(data, tmp_path):
    torch.manual_seed(0)
    init = _params(occrwkv.build("occrwkv", "tiny"))
    r = train("occrwkv", "tiny", data, tmp_path, epochs=1, batch_size=1, seed=0, progress=False)
    assert r.step == 2 and r.epochs_done == 1 and not r.stopped_early
    for name in ("last.pt", "best.pt", "last_state.pt", "steps.csv", "epochs.csv"):
        assert (tmp_path / name).is_file()
    steps = list(csv.DictReader(open(tmp_path / "steps.csv")))
    assert [int(s["step"]) for s in steps] == [1, 2] and all(np.isfinite(float(s["loss"])) for s in steps)
    epochs = list(csv.DictReader(open(tmp_path / "epochs.csv")))
    assert 0.0 <= float(epochs[0]["val_iou"]) <= 1.0
    loaded = occrwkv.load_checkpoint(tmp_path / "last.pt")
    after = _params(loaded)
    assert any(not torch.equal(init[k], after[k]) for k in init if init[k].is_floating_point())
    assert all(torch.equal(after[k], v) for k, v in _params(r.model).items())
    # class frequencies of the training split went into the model config (loss weights)
    assert loaded.cfg.sc_class_freq is not None and loaded.cfg.sc_class_freq[9] > 0  # road voxels
    assert loaded.checkpoint_meta["step"] == 2


def test_resume_mid_epoch_restores_optimiser_and_step(data, tmp_path):
    straight = train("sconet", "tiny", data, tmp_path / "a", epochs=2, batch_size=1, seed=1, progress=False)
    first = train("sconet", "tiny", data, tmp_path / "b", epochs=2, batch_size=1, seed=1, max_steps=3,
                  progress=False)
    assert first.stopped_early and first.step == 3
    state = torch.load(tmp_path / "b" / "last_state.pt", weights_only=False)
    assert (state["epoch"], state["batch_in_epoch"], state["step"]) == (1, 1, 3)
    assert next(iter(state["optimizer"]["state"].values()))["step"] == 3
    assert state["scheduler"]["last_epoch"] == 1
    resumed = train("sconet", "tiny", data, tmp_path / "b", epochs=2, batch_size=1, seed=1, resume=True,
                    progress=False)
    assert resumed.step == 4 and resumed.epochs_done == 2
    a, b = _params(straight.model), _params(resumed.model)
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), atol=1e-6), k
    steps = [int(s["step"]) for s in csv.DictReader(open(tmp_path / "b" / "steps.csv"))]
    assert steps == [1, 2, 3, 4]


def test_keep_val_checkpoints_writes_one_file_per_validation(data, tmp_path):
    r = train("sconet", "tiny", data, tmp_path / "k", epochs=2, batch_size=1, seed=1, val_every_steps=1,
              keep_val_checkpoints=True, progress=False)
    assert r.step == 4
    kept = sorted(p.name for p in (tmp_path / "k").glob("step_*.pt"))
    assert kept == [f"step_{n:06d}.pt" for n in (1, 2, 3, 4)]  # mid-epoch and end-of-epoch validations
    assert [occrwkv.load_checkpoint(tmp_path / "k" / n).checkpoint_meta["step"] for n in kept] == [1, 2, 3, 4]
    last = _params(occrwkv.load_checkpoint(tmp_path / "k" / "last.pt"))
    assert all(torch.equal(v, last[k]) for k, v in _params(occrwkv.load_checkpoint(tmp_path / "k" / kept[-1])).items())
    train("sconet", "tiny", data, tmp_path / "n", epochs=1, batch_size=1, seed=1, val_every_steps=1, progress=False)
    assert not list((tmp_path / "n").glob("step_*.pt"))


def test_nan_loss_stops_and_keeps_last_checkpoint(data, tmp_path, capsys):
    import shutil

    local = tmp_path / "data"
    shutil.copytree(data, local)
    out = tmp_path / "run"
    train("occrwkv", "tiny", local, out, epochs=1, batch_size=1, progress=False)
    before = (out / "last.pt").read_bytes(), (out / "last_state.pt").read_bytes()
    path = io.frame_path(local, "00", "velodyne", 0, ".bin")
    pts = io.read_points(path)
    pts[:, 3] = np.nan  # a corrupt scan (OccRWKV reads the intensity; SCONet only occupancy)
    io.write_points(path, pts)
    with pytest.raises(TrainingDiverged, match="loss is nan"):
        train("occrwkv", "tiny", local, out, epochs=2, batch_size=1, resume=True, progress=False)
    assert ((out / "last.pt").read_bytes(), (out / "last_state.pt").read_bytes()) == before
    rc = main(["train", "--model", "occrwkv", "--config", "tiny", "--data", str(local), "--out", str(out),
               "--epochs", "2", "--batch-size", "1", "--resume"])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and last.startswith("occnav train: error: loss is nan") and "last.pt" in last


DDP_SCRIPT = textwrap.dedent("""
    import os, sys, torch
    from occrwkv.train import train
    data, out = sys.argv[1], sys.argv[2]
    r = train("sconet", "tiny", data, out, epochs=1, batch_size=1, seed=0, max_steps=1, progress=False)
    # parameters only: BatchNorm running stats are per rank until DDP's next forward broadcasts them
    torch.save({k: v.detach() for k, v in r.model.named_parameters()},
               os.path.join(out, f"rank{os.environ['RANK']}.pt"))
""")


def test_ddp_gloo_one_step_two_processes(data, tmp_path):
    script = tmp_path / "ddp_step.py"
    script.write_text(DDP_SCRIPT)
    out = tmp_path / "out"
    out.mkdir()
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
                           str(script), str(data), str(out)], env=env, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0, r1 = (torch.load(out / f"rank{i}.pt") for i in (0, 1))
    torch.manual_seed(0)
    init = dict(occrwkv.build("sconet", "tiny").named_parameters())
    assert set(r0) == set(init) and all(torch.equal(r0[k], r1[k]) for k in r0)
    assert any(not torch.equal(r0[k], init[k].detach()) for k in r0)
    assert (out / "last.pt").is_file()


def test_hidden_obstacle_term_enters_the_logged_loss(data, tmp_path):
    base = train("sconet", "tiny", data, tmp_path / "a", epochs=1, batch_size=1, seed=3, max_steps=1, progress=False)
    with_term = train("sconet", "tiny", data, tmp_path / "b", epochs=1, batch_size=1, seed=3, max_steps=1,
                      hidden_obstacle_weight=5.0, hidden_pos_weight=2.0, progress=False)
    assert base.step == with_term.step == 1
    a = list(csv.DictReader(open(tmp_path / "a" / "steps.csv")))[0]
    b = list(csv.DictReader(open(tmp_path / "b" / "steps.csv")))[0]
    assert "hidden_obstacle" not in a and float(b["hidden_obstacle"]) > 0
    # same seed, same frame, same weights: the totals differ by exactly the weighted term
    assert abs(float(b["loss"]) - float(a["loss"]) - 5.0 * float(b["hidden_obstacle"])) < 1e-3
    seen = train("sconet", "tiny", data, tmp_path / "c", epochs=1, batch_size=1, seed=3, max_steps=1,
                 hidden_obstacle_weight=5.0, hidden_pos_weight=2.0, hidden_target="seen", progress=False)
    assert seen.step == 1
    meta = occrwkv.load_checkpoint(tmp_path / "c" / "last.pt").checkpoint_meta
    assert meta["hidden_loss"] == {"weight": 5.0, "pos_weight": 2.0, "target": "seen"}
    assert "hidden_loss" not in occrwkv.load_checkpoint(tmp_path / "a" / "last.pt").checkpoint_meta


def test_accumulated_input_training_is_recorded_for_the_trial(data, tmp_path):
    from occnav.cli import build_parser
    from occnav.commands.train import train_config_of
    from occnav.perception import NetworkPerception
    from occrwkv.train import TrainConfig, TrainConfigError

    r = train("occrwkv", "tiny", data, tmp_path, epochs=1, batch_size=1, seed=1, max_steps=1,
              input_mode="accumulated", progress=False)
    assert r.step == 1
    assert occrwkv.load_checkpoint(tmp_path / "last.pt").checkpoint_meta["input_mode"] == "accumulated"
    # a trial with map.input_mode auto gives this network the accumulated map
    assert NetworkPerception("occrwkv", tmp_path / "last.pt").input_mode == "accumulated"
    base = ["train", "--data", "d", "--out", "o"]
    assert train_config_of(build_parser().parse_args(base)).input_mode == "scan"
    assert train_config_of(build_parser().parse_args(base + ["--input-mode", "accumulated"])).input_mode == "accumulated"
    with pytest.raises(TrainConfigError, match="input_mode"):
        TrainConfig(input_mode="stacked")


def test_an_ablated_variant_starts_from_the_full_models_shared_weights(data, tmp_path):
    """`--init-from` a full checkpoint into a variant without Sem-RWKV blocks keeps every weight
    the variant has and drops the blocks'; the other way round is refused (weights missing)."""
    from occnav.cli import build_parser
    from occnav.commands.train import train_config_of
    from occrwkv.config import resolve_config
    from occrwkv.train import TrainingSetupError

    full = train("occrwkv", "tiny", data, tmp_path / "full", epochs=1, batch_size=1, seed=0, max_steps=1,
                 progress=False)
    no_sem = resolve_config("tiny").replace(use_sem_rwkv=False)
    source = occrwkv.load_checkpoint(tmp_path / "full" / "last.pt").state_dict()
    kept = set(occrwkv.build("occrwkv", no_sem).state_dict())
    assert full.step == 1 and kept < set(source)
    r = train("occrwkv", no_sem, data, tmp_path / "v", epochs=1, batch_size=1, seed=0, max_steps=1,
              init_from=tmp_path / "full" / "last.pt", progress=False)
    meta = occrwkv.load_checkpoint(tmp_path / "v" / "last.pt").checkpoint_meta
    assert r.step == 1 and meta["init_dropped_tensors"] == len(set(source) - kept) > 0
    with pytest.raises(TrainingSetupError, match="tensors missing"):
        train("occrwkv", "tiny", data, tmp_path / "back", epochs=1, batch_size=1, max_steps=1,
              init_from=tmp_path / "v" / "last.pt", progress=False)
    args = build_parser().parse_args(["train", "--data", "d", "--out", "o", "--max-steps", "7"])
    assert train_config_of(args).max_steps == 7


def test_averaged_checkpoints_hold_the_mean_of_the_weights(tmp_path):
    from occrwkv.checkpoint import CheckpointError, average_checkpoints, save_checkpoint

    torch.manual_seed(0)
    a, b = occrwkv.build("sconet", "tiny"), occrwkv.build("sconet", "tiny")
    save_checkpoint(a, tmp_path / "a.pt", step=1)
    save_checkpoint(b, tmp_path / "b.pt", step=2)
    average_checkpoints([tmp_path / "a.pt", tmp_path / "b.pt"], tmp_path / "mean.pt")
    mean = occrwkv.load_checkpoint(tmp_path / "mean.pt")
    pa, pb = _params(a), _params(b)
    for k, v in _params(mean).items():
        if v.is_floating_point():
            assert torch.allclose(v, (pa[k] + pb[k]) / 2, atol=1e-7), k
    assert mean.checkpoint_meta["steps"] == [1, 2]
    save_checkpoint(occrwkv.build("occrwkv", "tiny"), tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="expected 'sconet'"):
        average_checkpoints([tmp_path / "a.pt", tmp_path / "other.pt"], tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="at least two"):
        average_checkpoints([tmp_path / "a.pt"], tmp_path / "bad.pt")


def test_class_frequencies_are_counted_once_per_dataset_state(tmp_path, monkeypatch):
    from occrwkv.config import resolve_config
    from occrwkv.data.class_counts import CACHE_FILE, cached_class_frequencies
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.losses import class_frequencies

    root = write_tiny_dataset(tmp_path / "data", {"00": 2, "01": 1}, seed=3)
    ds = SSCDataset(root, "train", resolve_config("tiny"))
    calls = []

    def count():
        calls.append(1)
        return class_frequencies((ds.load(i, accumulate=False) for i in range(len(ds))), progress=False)

    first = cached_class_frequencies(ds, count)
    assert cached_class_frequencies(ds, count) == first and len(calls) == 1   # the second run reads them
    assert (root / CACHE_FILE).is_file() and sum(first[0]) > 0
    seq, frame = ds.frames[0]
    label = io.frame_path(root, seq, "voxels", frame, ".label")
    raw = np.fromfile(label, dtype=np.uint16)
    raw[:50] = 40                               # 50 voxels relabelled: the count must be made again
    raw.tofile(label)
    second = cached_class_frequencies(ds, count)
    assert len(calls) == 2 and second != first
    (root / CACHE_FILE).write_text("{not json")  # a broken cache is a miss, not an error
    assert cached_class_frequencies(ds, count) == second and len(calls) == 3


def test_a_fine_tune_can_keep_its_sources_class_weights(data, tmp_path, monkeypatch):
    """`class_freq_from_init`: the loss weights come from the --init-from checkpoint (counted over
    the data it was trained on), the data at hand is not counted; without init_from it is refused."""
    import occrwkv.train as T
    from occrwkv.train import TrainConfig, TrainConfigError

    train("occrwkv", "tiny", data, tmp_path / "src", epochs=1, batch_size=1, seed=0, max_steps=1, progress=False)
    src = occrwkv.load_checkpoint(tmp_path / "src" / "last.pt")
    odd = src.cfg.replace(sc_class_freq=tuple(float(i + 1) for i in range(20)),
                          ss_class_freq=tuple(float(i + 2) for i in range(19)))
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", odd), tmp_path / "odd.pt")

    def no_count(*a, **k):
        raise AssertionError("counted the data")

    monkeypatch.setattr(T, "cached_class_frequencies", no_count)
    train("occrwkv", "tiny", data, tmp_path / "ft", epochs=1, batch_size=1, seed=0, max_steps=1,
          init_from=tmp_path / "odd.pt", class_freq_from_init=True, progress=False)
    ft = occrwkv.load_checkpoint(tmp_path / "ft" / "last.pt")
    assert ft.cfg.sc_class_freq == odd.sc_class_freq and ft.cfg.ss_class_freq == odd.ss_class_freq
    with pytest.raises(TrainConfigError, match="needs init_from"):
        TrainConfig(class_freq_from_init=True)
    bare = src.cfg.replace(sc_class_freq=None, ss_class_freq=None)   # a checkpoint without counts: refused
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", bare), tmp_path / "bare.pt")
    with pytest.raises(TrainConfigError, match="bare.pt.*no class counts"):
        train("occrwkv", "tiny", data, tmp_path / "ft2", epochs=1, batch_size=1, seed=0, max_steps=1,
              init_from=tmp_path / "bare.pt", class_freq_from_init=True, progress=False)
