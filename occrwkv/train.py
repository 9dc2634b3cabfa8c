"""Training loop for the SSC models (OccRWKV, SCONet, ...), single process or torchrun DDP.

As the authors: Adam (lr 1e-3, betas 0.9/0.999, no weight decay), LambdaLR 0.98^epoch
stepped per epoch, random x/y flips; class weights 1/ln(f + 0.001) from the training
split's label counts, stored in the model config (sc_class_freq, ss_class_freq).

Files in `out_dir` (rank 0 only, each written to a temporary file and renamed):
- `last.pt` / `best.pt`: model checkpoints (`occrwkv.save_checkpoint`, loadable with
  `occrwkv.load_checkpoint`); best is by validation mIoU (by train loss when the split
  has no validation frames).
- `last_state.pt`: optimiser, scheduler, epoch, batch-in-epoch, global step, RNG states,
  best score; `--resume` reads it (and `last.pt`) and continues at the next batch.
- `steps.csv` (loss and loss parts per step) and `epochs.csv` (train loss, val metrics; with
  `val_every_steps`, also a row at every such step, its `epoch` a fraction, so that a CPU run
  of a fraction of an epoch still has a learning curve).
- with `keep_val_checkpoints`, `step_<N>.pt` after every validation: best is by mIoU, and
  what a navigation screen asks for (hidden obstacles at the fusion gate) is not mIoU.

`init_from` starts a new run from another checkpoint's weights (the shipped one, say) with a
fresh optimiser: how a long training continues across sittings on new data. `val_frames`
validates on that many frames taken evenly across the val split (every sequence stays in).

A non-finite loss raises `TrainingDiverged` before the optimiser step; checkpoints on
disk stay those of the last good epoch. A time limit stops after the current batch and
saves `last.pt`/`last_state.pt` mid-epoch, so `resume` picks up there.

Several GPUs or machines (one process per GPU; every node runs the same command)::

    torchrun --nnodes=2 --nproc_per_node=4 --node_rank=0 \\
        --rdzv_backend=c10d --rdzv_endpoint=HOST0:29500 \\
        -m occnav.cli train --model occrwkv --config nav --data DATA --out runs/x --device cuda
    # on the second node the same with --node_rank=1; one machine: torchrun --standalone --nproc_per_node=4 ...

Each rank trains on its DistributedSampler shard (batch_size is per process), gradients
are averaged by DistributedDataParallel, only rank 0 validates and writes files.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import os
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler
from tqdm import tqdm

from .data.class_counts import cached_class_frequencies
from .data.dataset import INPUT_MODES, SSCDataset, collate
from .config import resolve_config
from .configio import check_types, load_dataclass, read_yaml
from .errors import OccRWKVError
from .distributed import DistInfo, all_finite, barrier, broadcast_flag, cleanup, init_distributed
from .data.labels import DRIVABLE_CLASSES
from .losses import HIDDEN_TARGETS, class_frequencies, hidden_obstacle_loss
from .metrics import SSCConfusion


class TrainingDiverged(OccRWKVError):
    """The loss became NaN or infinite; `str()` is one line."""

    def __init__(self, message: str):
        super().__init__(None, None, message)


class TrainingSetupError(OccRWKVError):
    """Bad data dir, empty split, missing resume state; `str()` is one line."""

    def __init__(self, message: str):
        super().__init__(None, None, message)


class TrainConfigError(TrainingSetupError):
    """A bad `TrainConfig` value or training YAML file; names the file and the field."""

    def __init__(self, file: str | os.PathLike | None, field: str | None, message: str):
        OccRWKVError.__init__(self, file, field, message)


@dataclass(frozen=True)
class TrainConfig:
    """How to train (everything `train` takes but the model, its config and the folders).

    `occnav train --config-file FILE` reads these fields from YAML (`TrainConfig.from_yaml`);
    a flag given on the command line overrides the file.
    """

    epochs: int = 1
    batch_size: int = 2                  # per process
    lr: float = 1e-3
    lr_decay: float = 0.98               # factor per epoch
    seed: int = 0
    resume: bool = False                 # continue from out_dir/last.pt and last_state.pt
    workers: int = 0                     # DataLoader worker processes
    log: str = "csv"                     # "csv" (steps.csv, epochs.csv) or "none"
    max_frames: int | None = None        # only the first N frames per split
    time_limit_min: float | None = None  # stop cleanly (resumably) after this many minutes
    max_steps: int | None = None         # stop after this many optimiser steps
    val_every: int = 1                   # validate every N epochs
    device: str = "cpu"                  # cpu, cuda[:N] (resolve `auto` with occrwkv.device first)
    init_from: str | os.PathLike | None = None  # start from this checkpoint's weights (fresh optimiser)
    val_frames: int | None = None        # validate on N frames spread over the val split
    val_every_steps: int | None = None   # also validate every N steps (runs shorter than an epoch)
    hidden_obstacle_weight: float = 0.0  # + this x `losses.hidden_obstacle_loss` (0: the model's loss alone)
    hidden_pos_weight: float = 1.0       # that term's weight of hidden obstacle voxels against hidden empty ones
    hidden_target: str = "all"           # its positives: every hidden obstacle, or "seen" structure's only
    input_mode: str = "scan"             # "scan" or "accumulated" (the route's scans so far; data.accumulate)
    keep_val_checkpoints: bool = False   # also write step_<N>.pt after every validation
    class_freq_from_init: bool = False   # weigh the loss by init_from's class counts, not this data's

    def __post_init__(self):
        check_types(self, None, TrainConfigError)
        at_least = {"epochs": 0, "batch_size": 1, "workers": 0, "val_every": 1, "val_frames": 1,
                    "val_every_steps": 1, "max_steps": 0, "max_frames": 0}
        for name, low in at_least.items():
            v = getattr(self, name)
            if v is not None and v < low:
                raise TrainConfigError(None, name, f"must be >= {low}, got {v}")
        if not self.lr > 0:
            raise TrainConfigError(None, "lr", f"must be > 0, got {self.lr}")
        if not 0.0 < self.lr_decay <= 1.0:  # a factor per epoch: <= 0 zeroes or flips the rate, > 1 grows it
            raise TrainConfigError(None, "lr_decay", f"must be in (0, 1], got {self.lr_decay}")
        if self.time_limit_min is not None and not self.time_limit_min > 0:
            raise TrainConfigError(None, "time_limit_min", f"must be > 0 minutes (or null: no limit), "
                                                           f"got {self.time_limit_min}")
        if not self.hidden_obstacle_weight >= 0:
            raise TrainConfigError(None, "hidden_obstacle_weight", f"must be >= 0, got {self.hidden_obstacle_weight}")
        if not self.hidden_pos_weight > 0:
            raise TrainConfigError(None, "hidden_pos_weight", f"must be > 0, got {self.hidden_pos_weight}")
        if self.hidden_target not in HIDDEN_TARGETS:
            raise TrainConfigError(None, "hidden_target", f"must be one of {', '.join(HIDDEN_TARGETS)}, "
                                                          f"got {self.hidden_target!r}")
        if self.input_mode not in INPUT_MODES:
            raise TrainConfigError(None, "input_mode", f"must be one of {', '.join(INPUT_MODES)}, got {self.input_mode!r}")
        if self.class_freq_from_init and self.init_from is None:
            raise TrainConfigError(None, "class_freq_from_init", "needs init_from (the checkpoint to take them from)")
        if self.log not in ("csv", "none"):
            raise TrainConfigError(None, "log", f"unknown logger {self.log!r} (csv or none)")

    @classmethod
    def from_dict(cls, data, file: str | os.PathLike | None = None, base: "TrainConfig | None" = None) -> "TrainConfig":
        return load_dataclass(cls, data, file, error=TrainConfigError, coerce=True, base=base)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike, base: "TrainConfig | None" = None) -> "TrainConfig":
        data = read_yaml(path, TrainConfigError)
        return cls.from_dict({} if data is None else data, str(path), base)

    def replace(self, **changes) -> "TrainConfig":
        return dataclasses.replace(self, **changes)


@dataclass
class TrainResult:
    epochs_done: int
    step: int
    best_score: float | None
    last_path: Path
    best_path: Path
    stopped_early: bool = False
    history: list[dict] = field(default_factory=list)
    model: torch.nn.Module | None = None


class _ListSampler(Sampler):
    def __init__(self, indices):
        self.indices = list(indices)

    def __iter__(self):
        return iter(self.indices)

    def __len__(self):
        return len(self.indices)


def _epoch_order(n: int, seed: int, epoch: int, info: DistInfo) -> list[int]:
    """This rank's frame order for an epoch: a seeded permutation, padded and strided as
    DistributedSampler does, so that resuming mid-epoch can skip the batches already done."""
    order = np.random.default_rng((seed, epoch)).permutation(n).tolist()
    if info.enabled:
        total = int(math.ceil(n / info.world_size)) * info.world_size
        order = (order * (total // max(n, 1) + 1))[:total]
        order = order[info.rank:total:info.world_size]
    return order


def _to_device(batch: dict, device) -> dict:
    return {k: (v.to(device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in batch.items()}


def _atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _load_shared_weights(model, source: dict, init_from, model_name: str, config_name: str) -> int:
    """Load `source` into `model`, which may lack some of its modules (an ablated variant, e.g.
    `use_sem_rwkv: false`, starts from the full model's weights for everything it keeps). Every
    tensor the model has must come from the source with its shape; tensors only the source has
    are dropped. Returns how many were dropped."""
    own = model.state_dict()
    missing = [k for k in own if k not in source]
    if missing:
        raise TrainingSetupError(f"{init_from}: its weights do not fit the {model_name} {config_name!r} config "
                                 f"({len(missing)} tensors missing, e.g. {missing[0]})")
    wrong = [k for k in own if tuple(source[k].shape) != tuple(own[k].shape)]
    if wrong:
        k = wrong[0]
        raise TrainingSetupError(f"{init_from}: its weights do not fit the {model_name} {config_name!r} config "
                                 f"({k}: {tuple(source[k].shape)} in the file, {tuple(own[k].shape)} in the model)")
    model.load_state_dict({k: source[k] for k in own})
    return sum(1 for k in source if k not in own)


def _atomic_checkpoint(model, path: Path, **meta) -> None:
    import occrwkv

    occrwkv.save_checkpoint(model, path, **meta)  # writes a temporary file and renames it


class _CsvLog:
    def __init__(self, path: Path, enabled: bool):
        self.path, self.enabled, self.fields = path, enabled, None
        if enabled and path.is_file():
            with open(path, newline="") as f:
                self.fields = next(csv.reader(f), None)

    def write(self, row: dict) -> None:
        if not self.enabled:
            return
        if self.fields is None:
            self.fields = list(row)
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.fields)
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow([row.get(k, "") for k in self.fields])


@torch.no_grad()
def validate(model, dataset: SSCDataset, device="cpu", progress: bool = True) -> dict:
    """SSC metrics of `model.predict` over a dataset (frames without labels are skipped)."""
    was_training = model.training
    model.eval()
    conf = SSCConfusion()
    for i in tqdm(range(len(dataset)), desc="val", leave=False, disable=not progress):
        item = dataset.load(i)
        if not item["has_label"]:
            continue
        labels, _ = model.predict(item["points"], item["occupancy"], with_probs=False)
        conf.add(np.asarray(labels), item["label"])
    model.train(was_training)
    return conf.metrics()


def _train_config(train_config: TrainConfig | None, overrides: dict) -> TrainConfig:
    tc = train_config if train_config is not None else TrainConfig()
    if not isinstance(tc, TrainConfig):
        raise TypeError(f"train_config must be a TrainConfig, got {type(tc).__name__}")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"train() got an unexpected keyword argument {unknown[0]!r}")
    return dataclasses.replace(tc, **overrides) if overrides else tc


def train(model_name: str, config, data_dir, out_dir, train_config: TrainConfig | None = None, *,
          progress: bool = True, build_kwargs: dict | None = None, **overrides) -> TrainResult:
    """Train `occrwkv.build(model_name, config)` on `data_dir`'s train split; see module doc.

    `train_config` holds the settings (`TrainConfig`); keyword arguments named like its fields
    (`epochs=2, batch_size=1, ...`, the older call) replace those fields.
    """
    import occrwkv

    tc = _train_config(train_config, overrides)
    epochs, batch_size, lr, lr_decay, seed = tc.epochs, tc.batch_size, tc.lr, tc.lr_decay, tc.seed
    resume, workers, log, max_frames, time_limit_min = tc.resume, tc.workers, tc.log, tc.max_frames, tc.time_limit_min
    max_steps, val_every, device, init_from = tc.max_steps, tc.val_every, tc.device, tc.init_from
    val_frames, val_every_steps = tc.val_frames, tc.val_every_steps
    start = time.monotonic()
    info = init_distributed(device)
    if str(device).startswith("cuda") and info.enabled:
        device = f"cuda:{info.local_rank}"
        torch.cuda.set_device(device)
    out_dir = Path(out_dir)
    last_path, best_path, state_path = out_dir / "last.pt", out_dir / "best.pt", out_dir / "last_state.pt"
    if info.is_main:
        out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    random.seed(seed)
    cfg = resolve_config(config)
    train_set = SSCDataset(data_dir, "train", cfg, augment=True, seed=seed, max_frames=max_frames,
                           input_mode=tc.input_mode)
    val_set = SSCDataset(data_dir, "val", cfg, augment=False, seed=seed, max_frames=max_frames,
                         input_mode=tc.input_mode)
    val_set.keep_spread(val_frames)
    if len(train_set) == 0:
        raise TrainingSetupError(f"{data_dir}: the train split has no frames (sequences/XX/voxels/*.bin)")
    source = (occrwkv.load_checkpoint(init_from, expect_model=model_name)
              if init_from is not None and (not resume or tc.class_freq_from_init) else None)
    # the loss weights 1/ln(count) live in the model config, so the checkpoint carries them; a
    # fine-tune on a subset of the data its source was trained on (a GPU session's pack) keeps
    # the source's, counted over all of it
    if tc.class_freq_from_init and source is not None:
        if source.cfg.sc_class_freq is None:   # asked for the source's weights: not the data's in silence
            raise TrainConfigError(init_from, "class_freq_from_init", "this checkpoint carries no class counts "
                                   "(sc_class_freq) to weigh the loss by; leave the option off to count the data")
        sc_freq, ss_freq = source.cfg.sc_class_freq, source.cfg.ss_class_freq
    else:
        sc_freq, ss_freq = cached_class_frequencies(train_set, lambda: class_frequencies(
            (train_set.load(i, accumulate=False) for i in range(len(train_set))), progress=progress and info.is_main))
    cfg = cfg.replace(sc_class_freq=sc_freq, ss_class_freq=ss_freq)
    model = occrwkv.build(model_name, cfg, **(build_kwargs or {}))
    if init_from is not None and not resume:
        init_dropped = _load_shared_weights(model, source.state_dict(), init_from, model_name, cfg.name)
        if init_dropped and progress and info.is_main:  # said, so that a wrong config is not a silent loss
            print(f"init-from {init_from}: {init_dropped} of its tensors are not in the {cfg.name!r} config "
                  "and were dropped (an ablated variant keeps the rest)", flush=True)
    model.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr, betas=(0.9, 0.999), weight_decay=0.0)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda e: lr_decay ** e)

    epoch, batch_in_epoch, step, best_score, history = 0, 0, 0, None, []
    if resume:
        if not state_path.is_file() or not last_path.is_file():
            raise TrainingSetupError(f"{out_dir}: nothing to resume (no last.pt / last_state.pt)")
        state = torch.load(state_path, map_location="cpu", weights_only=False)
        model.load_state_dict(occrwkv.load_checkpoint(last_path, expect_model=model_name).state_dict())
        model.to(device)
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        epoch, batch_in_epoch, step = state["epoch"], state["batch_in_epoch"], state["step"]
        best_score, history = state.get("best_score"), state.get("history", [])
        torch.set_rng_state(state["torch_rng"])
        random.setstate(state["python_rng"])

    net = model
    if info.enabled:
        # parameters that forward never touches would leave their gradient bucket waiting, so
        # the other buckets' all-reduce would silently not happen: freeze them for DDP
        unused = getattr(model, "unused_parameter_names", None)
        names = unused() if unused else set()
        for n, p in model.named_parameters():
            if n in names:
                p.requires_grad_(False)
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[info.local_rank] if str(device).startswith("cuda") else None,
            find_unused_parameters=unused is None)
    meta = {"model_name": model_name, "config_name": cfg.name, "data": str(data_dir), "seed": seed,
            "lr": lr, "lr_decay": lr_decay, "batch_size": batch_size, "world_size": info.world_size,
            "init_from": None if init_from is None else str(init_from), "input_mode": tc.input_mode}
    if tc.hidden_obstacle_weight > 0:   # how the checkpoint was taught to complete (its card says why)
        meta["hidden_loss"] = {"weight": tc.hidden_obstacle_weight, "pos_weight": tc.hidden_pos_weight,
                               "target": tc.hidden_target}
    if init_from is not None and not resume and init_dropped:
        meta["init_dropped_tensors"] = init_dropped
    steps_log = _CsvLog(out_dir / "steps.csv", info.is_main and log == "csv")
    epochs_log = _CsvLog(out_dir / "epochs.csv", info.is_main and log == "csv")

    def save(next_epoch: int, next_batch: int) -> None:
        if not info.is_main:
            return
        ckpt_meta = dict(meta, epoch=next_epoch, batch_in_epoch=next_batch, step=step,
                         best_score=best_score, history=history[-1:] if history else [])
        _atomic_checkpoint(model, last_path, **ckpt_meta)
        _atomic_torch_save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                            "epoch": next_epoch, "batch_in_epoch": next_batch, "step": step,
                            "best_score": best_score, "history": history,
                            "torch_rng": torch.get_rng_state(), "python_rng": random.getstate()}, state_path)

    def check_best(row: dict, metrics: dict) -> bool:
        nonlocal best_score
        row.update({f"val_{k}": metrics[k] for k in ("iou", "miou", "miou_present", "precision", "recall")})
        if best_score is None or metrics["miou"] > best_score:
            best_score = metrics["miou"]
            return True
        return False

    def save_best(next_epoch: int) -> None:
        _atomic_checkpoint(model, best_path, **dict(meta, epoch=next_epoch, step=step, best_score=best_score,
                                                    history=history[-1:]))

    def save_validated(next_epoch: int) -> None:
        if tc.keep_val_checkpoints and info.is_main:
            _atomic_checkpoint(model, out_dir / f"step_{step:06d}.pt",
                               **dict(meta, epoch=next_epoch, step=step, history=history[-1:]))

    stopped = False
    net.train()
    try:
        while epoch < epochs and not stopped:
            train_set.set_epoch(epoch)
            order = _epoch_order(len(train_set), seed, epoch, info)
            n_batches = math.ceil(len(order) / batch_size)
            loader = DataLoader(train_set, batch_size=batch_size, collate_fn=collate, num_workers=workers,
                                sampler=_ListSampler(order[batch_in_epoch * batch_size:]))
            bar = tqdm(loader, total=n_batches, initial=batch_in_epoch, desc=f"epoch {epoch + 1}/{epochs}",
                       disable=not (progress and info.is_main), dynamic_ncols=True)
            losses = []
            for batch in bar:
                batch = _to_device(batch, device)
                outputs = net(batch)
                total, parts = model.loss(outputs, batch)
                if tc.hidden_obstacle_weight > 0:
                    hidden = hidden_obstacle_loss(outputs["logits"], batch["occupancy"], batch["label"],
                                                  DRIVABLE_CLASSES, tc.hidden_pos_weight, target=tc.hidden_target)
                    total = total + tc.hidden_obstacle_weight * hidden
                    parts = dict(parts or {}, hidden_obstacle=float(hidden.detach()), total=float(total.detach()))
                if not all_finite(total, info):
                    raise TrainingDiverged(
                        f"loss is {float(total.detach())} at epoch {epoch + 1}, step {step + 1} "
                        f"(frames {batch['sequence']}/{batch['frame']}); kept {last_path}"
                        + (" from the last good epoch" if last_path.is_file() else " (none written yet)"))
                optimizer.zero_grad(set_to_none=True)
                total.backward()
                optimizer.step()
                step += 1
                batch_in_epoch += 1
                loss = float(total.detach())
                losses.append(loss)
                bar.set_postfix(loss=f"{loss:.4f}", lr=f"{optimizer.param_groups[0]['lr']:.2e}")
                steps_log.write({"epoch": epoch + 1, "step": step, "loss": loss,
                                 "lr": optimizer.param_groups[0]["lr"],
                                 **{k: float(v) for k, v in (parts or {}).items()}})
                if (val_every_steps and info.is_main and len(val_set) and step % val_every_steps == 0
                        and batch_in_epoch < n_batches):
                    row = {"epoch": round(epoch + batch_in_epoch / n_batches, 4), "step": step,
                           "train_loss": float(np.mean(losses[-val_every_steps:])),
                           "lr": optimizer.param_groups[0]["lr"], "time_s": round(time.monotonic() - start, 1)}
                    better = check_best(row, validate(model, val_set, device, progress))
                    history.append(row)
                    epochs_log.write(row)
                    if better:
                        save_best(epoch)
                    save_validated(epoch)
                    save(epoch, batch_in_epoch)
                    net.train()
                over_time = time_limit_min is not None and time.monotonic() - start > 60.0 * time_limit_min
                over_steps = max_steps is not None and step >= max_steps
                if broadcast_flag(over_time or over_steps, info) and batch_in_epoch < n_batches:
                    stopped = True
                    break
            bar.close()
            if stopped:
                save(epoch, batch_in_epoch)
                break
            scheduler.step()
            row = {"epoch": epoch + 1, "step": step,
                   "train_loss": float(np.mean(losses)) if losses else float("nan"),
                   "lr": optimizer.param_groups[0]["lr"], "time_s": round(time.monotonic() - start, 1)}
            is_best = validated = False
            if info.is_main:
                validated = bool(len(val_set)) and ((epoch + 1) % val_every == 0 or epoch + 1 == epochs)
                if validated:
                    is_best = check_best(row, validate(model, val_set, device, progress))
                elif not len(val_set) and (best_score is None or -row["train_loss"] > best_score):
                    best_score, is_best = -row["train_loss"], True
            history.append(row)
            epochs_log.write(row)
            epoch, batch_in_epoch = epoch + 1, 0
            save(epoch, 0)
            if is_best and info.is_main:
                save_best(epoch)
            if validated:
                save_validated(epoch)
            barrier(info)
            if max_steps is not None and step >= max_steps:
                stopped = epoch < epochs
                break
            if time_limit_min is not None and broadcast_flag(
                    time.monotonic() - start > 60.0 * time_limit_min, info):
                stopped = epoch < epochs
                break
    finally:
        cleanup(info)
    return TrainResult(epochs_done=epoch, step=step, best_score=best_score, last_path=last_path,
                       best_path=best_path, stopped_early=stopped, history=history, model=model)
