"""The benchmark sweep: worlds x seeds x perception modules, in parallel, resumable.

The unit of work is a task dict {world, perception, seed, checkpoint, config, key} that
`run_task` turns into one flat row; everything (pybullet, OMPL, models) is built inside the
worker, nothing unpicklable crosses processes. Backends: "pool" (stdlib ProcessPoolExecutor,
spawn; its initializer pins torch and pybullet to one thread and loads the networks once per
worker), "ray" (optional extra `occnav[ray]`: one task per trial, the same rows), or
`workers=0`: in this process (debugging, tests).

Rows are appended to DIR/trials.jsonl as trials finish, one whole JSON line each, flushed and
fsynced, so an interrupt or a crash leaves only whole lines. A row's `key` hashes (world,
seed, perception, checkpoint, trial config); `resume=True` skips keys already in the file.
A trial that raises becomes a row with `success: false, status: "error", error: "..."`.

Experiment file (YAML; every key optional except `worlds`):
    name: table3
    worlds:
      files: [worlds/wall-pillars-0.yaml]       # world files
      families: {wall-pillars: [0, 1], urban: [0, 1]}   # generated (family: seeds)
    perception: [none, sconet, occrwkv, oracle]
    checkpoints: {occrwkv: path.pt}             # default: the shipped ones
    trials_per_world: 2                         # trial seeds seed .. seed + n - 1
    seed: 0
    trial: {...}                                # TrialConfig fields (planner, robot, map, ...)
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
import multiprocessing as mp

import yaml
from tqdm import tqdm

from occnav.errors import ConfigError
from occnav.trial import TrialConfig

DEFAULT_EXPERIMENT = Path(__file__).resolve().parent.parent / "experiments" / "table3.yaml"
_EXP_KEYS = ("name", "description", "worlds", "perception", "checkpoints", "trials_per_world", "seed", "trial")


@dataclass(frozen=True)
class Experiment:
    name: str
    worlds: tuple[str, ...]
    perception: tuple[str, ...] = ("none", "sconet", "occrwkv", "oracle")
    checkpoints: tuple[tuple[str, str], ...] = ()
    trials_per_world: int = 1
    seed: int = 0
    trial: TrialConfig = field(default_factory=TrialConfig)

    def checkpoint_for(self, name: str) -> str | None:
        return dict(self.checkpoints).get(name)


def _world_ids(spec, file: str) -> list[str]:
    if isinstance(spec, list):
        spec = {"files": spec}
    if not isinstance(spec, dict):
        raise ConfigError(file, "worlds", "must be a mapping with files and/or families")
    for k in spec:
        if k not in ("files", "families"):
            raise ConfigError(file, f"worlds.{k}", "unknown field (files, families)")
    files = spec.get("files") or []
    if isinstance(files, str):  # a lone file, not its characters
        files = [files]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ConfigError(file, "worlds.files", "must be a list of world file paths")
    ids = [str(f) for f in files]
    fams = spec.get("families") or {}
    if not isinstance(fams, dict):
        raise ConfigError(file, "worlds.families", "must map a family to a list of seeds")
    for fam, seeds in fams.items():
        if isinstance(seeds, int):
            seeds = list(range(seeds))
        if not isinstance(seeds, list) or not all(isinstance(s, int) for s in seeds):
            raise ConfigError(file, f"worlds.families.{fam}", "must be a list of integer seeds or a count")
        ids += [f"{fam}:{s}" for s in seeds]
    if not ids:
        raise ConfigError(file, "worlds", "no worlds")
    return ids


def load_experiment(path: str | Path | None = None) -> Experiment:
    path = Path(path) if path else DEFAULT_EXPERIMENT
    file = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(file, None, "experiment file not found") from None
    except yaml.YAMLError as err:
        raise ConfigError(file, None, f"malformed YAML: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(file, None, "must be a mapping")
    for k in data:
        if k not in _EXP_KEYS:
            raise ConfigError(file, k, "unknown field")
    if "worlds" not in data:
        raise ConfigError(file, "worlds", "missing")
    perc = data.get("perception", list(Experiment.perception))
    if isinstance(perc, str):
        perc = [p.strip() for p in perc.split(",")]
    if not isinstance(perc, list) or not perc or not all(isinstance(p, str) and p for p in perc):
        raise ConfigError(file, "perception", "must be a list of perception module names")
    n = data.get("trials_per_world", 1)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(file, "trials_per_world", "must be a positive integer")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(file, "seed", f"must be an integer, got {seed!r}")
    ckpts = data.get("checkpoints") or {}
    if not isinstance(ckpts, dict):
        raise ConfigError(file, "checkpoints", "must map a perception module to a checkpoint path")
    for k, v in ckpts.items():
        if not isinstance(v, str):
            raise ConfigError(file, f"checkpoints.{k}", f"must be a checkpoint path, got {v!r}")
    trial = data.get("trial")
    if trial is not None and not isinstance(trial, dict):
        raise ConfigError(file, "trial", "must be a mapping of TrialConfig fields")
    # relative world files are relative to the project root (where experiments/ lives)
    root = path.resolve().parent.parent
    worlds = []
    for w in _world_ids(data["worlds"], file):
        if ":" not in w and not Path(w).is_absolute() and not Path(w).exists() and (root / w).exists():
            w = str(root / w)
        worlds.append(w)
    return Experiment(name=str(data.get("name", path.stem)), worlds=tuple(worlds), perception=tuple(perc),
                      checkpoints=tuple(sorted((str(k), str(v)) for k, v in ckpts.items())),
                      trials_per_world=n, seed=seed,
                      trial=TrialConfig.from_dict(trial, file))


# ---- tasks and rows -----------------------------------------------------------------
def config_hash(config: TrialConfig, checkpoint: str | None) -> str:
    blob = json.dumps({"trial": config.to_dict(), "checkpoint": checkpoint}, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def make_tasks(exp: Experiment) -> list[dict]:
    tasks = []
    for world in exp.worlds:
        for i in range(exp.trials_per_world):
            seed = exp.seed + i
            for perc in exp.perception:
                ckpt = exp.checkpoint_for(perc)
                h = config_hash(exp.trial, ckpt)
                key = f"{world}|{seed}|{perc}|{h}"
                tasks.append({"world": world, "perception": perc, "seed": seed, "checkpoint": ckpt,
                              "config": exp.trial.to_dict(), "config_hash": h, "key": key})
    return tasks


def run_task(task: dict) -> dict:
    """One isolated trial: never raises for a failure inside the trial."""
    from occnav.trial import run_trial

    t0 = time.perf_counter()
    base = {k: task[k] for k in ("key", "world", "perception", "seed", "checkpoint", "config_hash")}
    try:
        row = run_trial(task["world"], task["perception"], task["seed"], TrialConfig.from_dict(task["config"]),
                        checkpoint=task.get("checkpoint"))
        row.update(base)
    except Exception as err:  # isolation: the sweep goes on, the row says why
        row = dict(base, success=False, status="error", error=f"{type(err).__name__}: {err}",
                   planner=task["config"].get("planner") or "default")
    row["wall_time_s"] = time.perf_counter() - t0
    return row


_WORKER_READY = False


def init_worker(preload: list[tuple[str, str | None]] = ()) -> None:
    """One thread per worker for torch and pybullet; load the networks once."""
    global _WORKER_READY
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    from occnav.perception import get_module

    for name, ckpt in preload:
        try:
            get_module(name, ckpt)
        except Exception:  # the trial itself will report the error in its row
            pass
    _WORKER_READY = True


def _ray_task(task: dict, preload) -> dict:
    if not _WORKER_READY:
        init_worker(preload)
    return run_task(task)


def check_perception(exp: Experiment) -> None:
    """Fail fast, in the main process, on unknown modules or missing checkpoints."""
    from occnav.perception import BUILTIN, SHIPPED_CHECKPOINTS

    for name in exp.perception:
        ckpt = exp.checkpoint_for(name)
        if name in ("sconet", "occrwkv"):
            path = Path(ckpt) if ckpt else SHIPPED_CHECKPOINTS[name]
            if not path.is_file():
                raise ConfigError(str(path), "checkpoint",
                                  f"no checkpoint for perception '{name}' (train one or pass --checkpoint {name}=FILE)")
        elif name not in BUILTIN and ":" not in name:
            raise ConfigError(None, "perception", f"unknown module '{name}' (one of {', '.join(BUILTIN)} or 'pkg.mod:Class')")


def check_worlds(exp: Experiment) -> None:
    """Fail fast, in the main process, on a missing or invalid world (one ConfigError line),
    instead of one error row per trial; each distinct world is resolved once."""
    from occnav.trial import resolve_world

    for world in dict.fromkeys(exp.worlds):
        resolve_world(world)


class RowWriter:
    """Append-only JSONL: one whole line per row, flushed and fsynced."""

    def __init__(self, path: Path):
        self.fh = open(path, "a", encoding="utf-8")

    def write(self, row: dict) -> None:
        self.fh.write(json.dumps(row, default=_json_default) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def finished_keys(path: Path) -> set[str]:
    keys = set()
    if path.exists():
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    keys.add(json.loads(line)["key"])
                except (json.JSONDecodeError, KeyError, TypeError):
                    continue
    return keys


def _repair_tail(path: Path) -> None:
    """Drop a partial last line (a crash mid-write) so appends start on a fresh line."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def run_bench(exp: Experiment, out: str | Path = "results/table3", workers: int | None = None,
              backend: str = "pool", resume: bool = False, report: bool = True, progress: bool = True) -> list[dict]:
    """Run the sweep; returns the rows produced in this call. Builds the report at the end."""
    check_perception(exp)
    check_worlds(exp)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "trials.jsonl"
    if resume:
        _repair_tail(jsonl)
    elif jsonl.exists() and jsonl.stat().st_size:
        jsonl.rename(out / f"trials.{time.strftime('%Y%m%d-%H%M%S')}.jsonl.bak")
    done = finished_keys(jsonl) if resume else set()
    tasks = [t for t in make_tasks(exp) if t["key"] not in done]
    preload = sorted({(t["perception"], t["checkpoint"]) for t in tasks})
    workers = min(os.cpu_count() or 1, max(len(tasks), 1)) if workers is None else workers
    writer = RowWriter(jsonl)
    rows: list[dict] = []
    bar = tqdm(total=len(tasks), unit="trial", desc=exp.name, disable=not progress, dynamic_ncols=True)

    def emit(row):
        writer.write(row)
        rows.append(row)
        bar.update(1)
        bar.set_postfix_str(f"{row['perception']} {'ok' if row.get('success') else row.get('status')}")

    try:
        if not tasks:
            pass
        elif backend == "ray":
            _run_ray(tasks, workers, preload, emit)
        elif backend != "pool":
            raise ConfigError(None, "backend", f"must be pool or ray, got {backend!r}")
        elif workers <= 0:
            init_worker(preload)
            for t in tasks:
                emit(run_task(t))
        else:
            _run_pool(tasks, workers, preload, emit)
    finally:
        bar.close()
        writer.close()
    if report:
        from occnav.report import build_report

        build_report(out)
    return rows


def _run_pool(tasks, workers, preload, emit) -> None:
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=init_worker, initargs=(preload,))
    try:
        pending = {ex.submit(run_task, t): t for t in tasks}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                task = pending.pop(fut)
                try:
                    row = fut.result()
                except Exception as err:  # a worker died (e.g. a segfault in a native library)
                    row = {k: task[k] for k in ("key", "world", "perception", "seed", "checkpoint", "config_hash")}
                    row.update(success=False, status="error", error=f"{type(err).__name__}: {err}")
                emit(row)
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _run_ray(tasks, workers, preload, emit) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError(None, "backend", "ray is not installed: pip install 'occnav[ray]' (or 'ray>=2.40')") from None
    started = not ray.is_initialized()
    if started:
        # on a cluster, RAY_ADDRESS (or `ray start` + address="auto") points at the head node
        addr = os.environ.get("RAY_ADDRESS")
        kw = {"address": addr} if addr else {"num_cpus": max(workers, 1)}
        ray.init(include_dashboard=False, log_to_driver=False, **kw)
    remote = ray.remote(num_cpus=1)(_ray_task)
    try:
        refs = {remote.remote(t, preload): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                task = refs.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as err:
                    row = {k: task[k] for k in ("key", "world", "perception", "seed", "checkpoint", "config_hash")}
                    row.update(success=False, status="error", error=f"{type(err).__name__}: {err}")
                emit(row)
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
