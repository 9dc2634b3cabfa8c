"""The benchmark sweep: worlds x seeds x perception modules, in parallel, resumable.

The unit of work is a task dict {world, perception, seed, checkpoint, config, key} that
`run_task` turns into one flat row; everything (pybullet, OMPL, models) is built inside the
worker, nothing unpicklable crosses processes. Backends: "pool" (`occnav.parallel`: spawned
worker processes; their initializer pins torch and pybullet to one thread and loads the networks
once per worker), "ray" (optional extra `occnav[ray]`: one task per trial, the same rows), or
`workers=0`: in this process (debugging, tests).

Rows are appended to DIR/trials.jsonl as trials finish, one whole JSON line each, flushed and
fsynced, so an interrupt or a crash leaves only whole lines. A row's `key` hashes (world,
seed, perception, checkpoint, trial config, and the torch device where a network runs on one
other than the CPU); `resume=True` skips keys already in the file,
except error rows, which it runs again (`rerun_errors`: "all", the default; "infrastructure":
only trials whose worker died, keeping trials that raised, which would raise the same way
again; "none": keep every error row).
A trial that raises becomes a row with `success: false, status: "error", error_kind: "trial",
error: "..."`. A worker process that dies (killed, out of memory, a segfault in native code)
breaks the whole pool: `occnav.parallel` rebuilds it and runs every trial it lost again, so a
death never turns queued trials into rows. The trials that were running when a worker died are
suspects: they run again last, one worker at a time, so that a death is then theirs alone; a
trial whose worker dies `MAX_WORKER_DEATHS` (2) times becomes an error row with
`error_kind: "infrastructure"`, and so does a trial whose row cannot come back from its worker.
The report keeps error rows out of the navigation results.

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
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from tqdm import tqdm

from occnav import parallel
from occnav.errors import ConfigError
from occnav.trial import TrialConfig

DEFAULT_EXPERIMENT = Path(__file__).resolve().parent.parent / "experiments" / "table3.yaml"
MAX_WORKER_DEATHS = 2  # a trial whose worker died this often is an error row, not retried again
MAX_TRIALS_PER_WORLD = 10_000  # seeds per world in one sweep (`--trials`, `trials_per_world`)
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
        if not isinstance(seeds, list) or not all(isinstance(s, int) and s >= 0 for s in seeds):
            raise ConfigError(file, f"worlds.families.{fam}", "must be a list of integer seeds >= 0 or a count")
        ids += [f"{fam}:{s}" for s in seeds]
    if not ids:
        raise ConfigError(file, "worlds", "no worlds")
    return ids


def load_experiment(path: str | Path | None = None) -> Experiment:
    path = Path(path) if path else DEFAULT_EXPERIMENT
    file = str(path)
    from occrwkv.configio import unique_key_loader, yaml_problem

    loader, duplicate = unique_key_loader()
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=loader)  # noqa: S506 (a SafeLoader)
    except FileNotFoundError:
        raise ConfigError(file, None, "experiment file not found") from None
    except OSError as err:
        raise ConfigError(file, None, f"cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise ConfigError(file, None, "not a UTF-8 text file") from None
    except duplicate as err:
        raise ConfigError(file, str(err.key), f"duplicate key at line {err.mark.line + 1}") from None
    except yaml.YAMLError as err:  # one line: PyYAML's own message quotes the text over several
        raise ConfigError(file, None, yaml_problem(err)) from None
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
    check_perception_names(perc, "perception", file)
    n = data.get("trials_per_world", 1)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(file, "trials_per_world", "must be a positive integer")
    check_trials(n, "trials_per_world", file)
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(file, "seed", f"must be an integer, got {seed!r}")
    check_seed(seed, "seed", file)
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
    config = TrialConfig.from_dict(trial, file)
    return Experiment(name=str(data.get("name", path.stem)), worlds=tuple(worlds), perception=tuple(perc),
                      checkpoints=tuple(sorted((str(k), str(v)) for k, v in ckpts.items())),
                      trials_per_world=n, seed=seed, trial=config)


def override_trial(trial: TrialConfig, items) -> TrialConfig:
    """`trial` with `--set trial.FIELD=VALUE` items applied (VALUE is YAML: 400, null, [1, 2];
    nested fields as trial.map.FIELD), validated as the experiment file's `trial:` mapping is."""
    data = trial.to_dict()
    for item in items:
        key, sep, text = item.partition("=")
        parts = key.strip().split(".")
        if not sep or parts[0] != "trial" or len(parts) < 2 or not all(parts):
            raise ConfigError(None, "--set", f"expected trial.FIELD=VALUE, got {item!r}")
        node = data
        for name in parts[1:-1]:
            if not isinstance(node.get(name), dict):
                raise ConfigError(None, "--set", f"{key}: {'.'.join(parts[:-1])} is not a mapping of fields")
            node = node[name]
        if parts[-1] not in node:
            raise ConfigError(None, "--set", f"{key}: unknown field")
        try:
            node[parts[-1]] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(None, "--set", f"{key}: {text!r} is not a YAML value") from None
    return TrialConfig.from_dict(data, "--set")


# ---- up-front checks: the commands run them before any simulation ------------------------
def check_seed(seed: int, field: str = "--seed", file: str | None = None) -> int:
    """numpy (and so every trial and generator) takes seeds >= 0 only."""
    if seed < 0:
        raise ConfigError(file, field, f"must be >= 0 (numpy seeds are non-negative), got {seed}")
    return seed


def check_trials(n: int, field: str = "--trials", file: str | None = None) -> int:
    """Trials (seeds) per world: at least 1 and at most MAX_TRIALS_PER_WORLD, so that a typo of
    a few digits fails now instead of building a task list that never ends."""
    if n < 1:
        raise ConfigError(file, field, f"must be at least 1, got {n}")
    if n > MAX_TRIALS_PER_WORLD:
        raise ConfigError(file, field, f"at most {MAX_TRIALS_PER_WORLD} trials per world, got {n}")
    return n


def check_perception_names(names, field: str = "--perception", file: str | None = None) -> tuple[str, ...]:
    """A non-empty list of module names, none empty and none twice (the same trials would run
    twice and count twice in the report)."""
    names = tuple(names)
    if not any(names):
        raise ConfigError(file, field, "no perception module given (e.g. none,oracle)")
    for i, name in enumerate(names):
        if not name:
            raise ConfigError(file, field, f"an empty module name (item {i + 1} of {len(names)})")
        if name in names[:i]:
            raise ConfigError(file, field, f"'{name}' given twice")
    return names


def check_workers(workers: int | None) -> None:
    if workers is not None and workers < 0:
        raise ConfigError(None, "--workers", f"must be >= 1 (or 0: in this process), got {workers}")


def check_device(device: str, field: str = "--device") -> str:
    """The torch device `device` names (cpu, cuda[:N], auto), resolved before any trial: an
    unavailable GPU is one DeviceError line (occnav.cli), not an error row in every trial."""
    if device == "cpu":
        return device  # a CPU run need not import torch here
    from occrwkv.device import resolve_device

    return resolve_device(device, field=field)


def check_checkpoint(name: str, checkpoint: str | None, field: str = "--checkpoint") -> None:
    """A checkpoint for a module that takes none would be ignored silently (see occnav.perception)."""
    from occnav.perception import check_checkpoint as check

    check(name, checkpoint, field)


def _writable(folder: Path, field: str) -> None:
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise ConfigError(str(folder), field, f"cannot write into it: {err.strerror or err}") from None


def check_out_dir(path: str | Path, field: str = "--out") -> Path:
    """Fail now, not after the run, when the output folder cannot be made or written: checks
    the folder or its nearest existing ancestor (creates nothing)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(str(path), field, "exists and is not a directory")
    base = path.absolute()
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ConfigError(str(path), field, f"cannot create it: {base} is a file")
    _writable(base, field)
    return path


def check_rows_file(path: str | Path, field: str | None = None) -> Path:
    """OUT/trials.jsonl, if it exists, must be a readable and writable regular file: the sweep
    appends to it (--resume) or keeps it as a .bak, and a folder of that name is neither."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not path.is_file():
            raise ConfigError(str(path), field, "exists and is not a regular file (the sweep's rows file)")
        if not os.access(path, os.R_OK | os.W_OK):
            raise ConfigError(str(path), field, "exists and is not readable and writable")
    return path


def check_out_file(path: str | Path, field: str = "--out") -> Path:
    """Like `check_out_dir` for a file: not a folder, and its folder can be made and written."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(str(path), field, "is a directory, expected a file name")
    check_out_dir(path.parent, field)
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(str(path), field, "exists and is not writable")
    return path


# ---- tasks and rows -----------------------------------------------------------------
def config_hash(config: TrialConfig, checkpoint: str | None, module: dict | None = None,
                device: str = "cpu") -> str:
    """The part of a task's key that is not (world, seed, perception). `module`: what else the
    module's output depends on (its weights, its fusion threshold); None for modules without
    weights, so that their keys, and `--resume` over older rows, stay as they were. `device`:
    where the module runs (GPU floats may differ from the CPU's); "cpu" adds nothing to the
    key, for the same reason."""
    trial = config.to_dict()
    if trial["prediction_persistence"] == 1:   # added later, 1 = as before: older rows keep their keys
        del trial["prediction_persistence"]
    if trial["stall_recovery_s"] is None:   # added later, off = as before
        del trial["stall_recovery_s"], trial["stall_progress_m"], trial["stall_recovery_until"]
    elif trial["stall_recovery_until"] == "start":   # added later (session 22), "start" = as before
        del trial["stall_recovery_until"]
    if trial["track_max_lag_m"] is None:   # added later (session 12), off = as before
        del trial["track_max_lag_m"]
    if not config.observed_landings:   # added later (session 14), off (or no guard to refine) = as before
        del trial["landing_observed"]
    if trial["landing_guard_m"] is None:   # added later (session 13), off = as before
        del trial["landing_guard_m"]
    if trial["prediction_risk_min_confidence"] is None or module is None:
        # added later (session 18), off = as before; a module without weights has no probabilities
        # to price, so its rows (none, the oracles) keep their keys either way
        del trial["prediction_risk_min_confidence"], trial["prediction_risk_j_per_m"]
        del trial["prediction_risk_hop_ahead"]
    elif not trial["prediction_risk_hop_ahead"]:   # added later (session 20), off = rule 12c's rows
        del trial["prediction_risk_hop_ahead"]
    if config.clear_landings_max_p is None or module is None:
        # added later (session 19), off (or no observed landings to refine) = as before; only a
        # gated module has the probabilities
        del trial["landing_clear_max_p"], trial["landing_clear_from"]
    if trial["prediction_near_seen_voxels"] is None or module is None:
        # added later (session 20), off = as before; only a gated module's guesses are filtered
        del trial["prediction_near_seen_voxels"]
    if trial["prediction_near_seen_class_voxels"] is None or module is None:
        # added later (session 21), off = as before
        del trial["prediction_near_seen_class_voxels"]
    if trial["prediction_invalidate_within_s"] is None or module is None:
        # added later (session 21), off = as before; only a gated module's far blocks are left
        del trial["prediction_invalidate_within_s"]
    if not trial["map"]["prediction_keep_classes"]:   # added later (session 25), off = as before
        del trial["map"]["prediction_keep_classes"]
    if trial["map"]["prediction_hold_cycles"] == 1:   # added later (session 25), 1 = as before
        del trial["map"]["prediction_hold_cycles"]
    if trial["map"]["input_mode"] == "auto":
        # the input the module gets: auto is scan for every checkpoint older than it (so their
        # rows keep their keys) and the checkpoint's own mode otherwise, never the forced one's key
        trial["map"]["input_mode"] = (module or {}).get("input_mode", "scan")
    blob = {"trial": trial, "checkpoint": checkpoint}
    if module is not None:
        blob["module"] = module
    if device != "cpu":
        blob["device"] = device
    return hashlib.sha1(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()[:12]


def module_fingerprint(perception: str, checkpoint: str | None) -> dict | None:
    """{weights, threshold[, input_mode][, near_seen_voxels]} of a network module: a retrained checkpoint or a
    re-chosen threshold must not let `--resume` keep rows of the old one; `input_mode` only for a
    checkpoint trained on another input than the scan. None for modules that load no weights."""
    from occnav.perception import REGISTRY, checkpoint_input_mode, fusion_near_seen, fusion_threshold, parse_name

    base, _ = parse_name(perception)
    reg = REGISTRY.get(base)
    path = Path(checkpoint) if checkpoint else (reg.checkpoint if reg is not None else None)
    if path is None or not path.is_file():
        return None
    fp = {"weights": hashlib.sha1(path.read_bytes()).hexdigest()[:12], "threshold": fusion_threshold(path)}
    near = fusion_near_seen(path)
    if near is not None:   # added later (session 22): checkpoints without one keep their keys
        fp["near_seen_voxels"] = near
    mode = checkpoint_input_mode(_checkpoint_meta(path), path)
    if mode != "scan":
        fp["input_mode"] = mode
    return fp


def _checkpoint_meta(path: Path) -> dict:
    from occrwkv.checkpoint import CheckpointError, read_checkpoint

    try:
        return read_checkpoint(path).get("meta") or {}
    except CheckpointError as err:
        raise ConfigError(str(path), "checkpoint", err.message) from None


def make_tasks(exp: Experiment, device: str = "cpu") -> list[dict]:
    """One task per (world, seed, module). `device`: a resolved torch device (`check_device`);
    a module that takes none runs on the CPU, and its task and key say so."""
    from occnav.perception import effective_device

    devices = {perc: effective_device(perc, device) for perc in exp.perception}
    # once per module, not per task: a checkpoint's hash reads the file, its threshold a YAML file
    prints = {perc: module_fingerprint(perc, exp.checkpoint_for(perc)) for perc in exp.perception}
    tasks = []
    for world in exp.worlds:
        for i in range(exp.trials_per_world):
            seed = exp.seed + i
            for perc in exp.perception:
                ckpt, dev = exp.checkpoint_for(perc), devices[perc]
                h = config_hash(exp.trial, ckpt, prints[perc], dev)
                key = f"{world}|{seed}|{perc}|{h}"
                tasks.append({"world": world, "perception": perc, "seed": seed, "checkpoint": ckpt,
                              "device": dev, "config": exp.trial.to_dict(), "config_hash": h, "key": key})
    return tasks


def longest_first(tasks: list[dict]) -> list[dict]:
    """The tasks with networks first, each group in its own order. Why: a network trial costs
    2-4x one without (measured: `experiments/perf/trial_profile.py`), and a pool that hands
    them out last ends with one worker running them alone; rows never depend on the order."""
    from occnav.perception import REGISTRY, parse_name

    def cheap(task) -> bool:
        reg = REGISTRY.get(parse_name(task["perception"])[0])
        return reg is not None and reg.checkpoint is None   # none, oracle: no network to run
    return sorted(tasks, key=cheap)


def run_task(task: dict) -> dict:
    """One isolated trial: never raises for a failure inside the trial."""
    from occnav.trial import run_trial

    t0 = time.perf_counter()
    try:
        row = run_trial(task["world"], task["perception"], task["seed"], TrialConfig.from_dict(task["config"]),
                        checkpoint=task.get("checkpoint"), device=task.get("device", "cpu"))
        row.update(_task_fields(task))
    except Exception as err:  # isolation: the sweep goes on, the row says why
        row = error_row(task, "trial", f"{type(err).__name__}: {err}")
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _task_fields(task: dict) -> dict:
    return {k: task[k] for k in ("key", "world", "perception", "seed", "checkpoint", "config_hash")}


def error_row(task: dict, kind: str, message: str) -> dict:
    """A row for a trial with no navigation outcome. kind: "trial" (it raised) or
    "infrastructure" (its worker died, or its row could not come back)."""
    return dict(_task_fields(task), success=False, status="error", error_kind=kind, error=message,
                planner=task["config"].get("planner") or "default",
                perception_device=task.get("device", "cpu"))


_WORKER_READY = False


def init_worker(preload: list[tuple[str, str | None, str]] = ()) -> None:
    """One thread per worker for torch and pybullet; load the networks (name, checkpoint,
    device) once."""
    global _WORKER_READY
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    from occnav.perception import get_module

    for name, ckpt, device in preload:
        try:
            get_module(name, ckpt, device)
        except Exception:  # the trial itself will report the error in its row
            pass
    _WORKER_READY = True


def _ray_task(task: dict, preload) -> dict:
    if not _WORKER_READY:
        init_worker(preload)
    return run_task(task)


def check_perception(exp: Experiment) -> None:
    """Fail fast, in the main process, on unknown modules or missing checkpoints."""
    from occnav.perception import BUILTIN, REGISTRY, is_labelled, parse_name

    check_perception_names(exp.perception, "perception")
    for name, _ in exp.checkpoints:  # a checkpoint no trial reads would be ignored silently
        if name not in exp.perception:
            base, _ = parse_name(name)
            known = base in REGISTRY or ":" in name
            why = ("a module this sweep does not run (perception: " + ", ".join(exp.perception) + ")" if known
                   else f"an unknown module (one of {', '.join(BUILTIN)} or 'pkg.mod:Class')")
            raise ConfigError(None, "checkpoints", f"'{name}' is {why}")
    for name in exp.perception:
        ckpt = exp.checkpoint_for(name)
        check_checkpoint(name, ckpt)
        base, _ = parse_name(name)
        if is_labelled(name) and not ckpt:  # else it would rerun the shipped weights under a new name
            raise ConfigError(None, f"checkpoints.{name}", f"a labelled module needs its checkpoint "
                                                           f"(checkpoints: {{{name}: FILE}} or --checkpoint {name}=FILE)")
        if base in REGISTRY and REGISTRY[base].checkpoint is not None:
            path = Path(ckpt) if ckpt else REGISTRY[base].checkpoint
            if not path.is_file():
                raise ConfigError(str(path), "checkpoint",
                                  f"no checkpoint for perception '{name}' (train one or pass --checkpoint {name}=FILE)")
        elif base not in REGISTRY and ":" not in name:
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


RERUN_ERRORS = ("infrastructure", "all", "none")


def finished_keys(path: Path, rerun_errors: str = "all") -> set[str]:
    """Keys of the rows in the file, less the error rows to run again (see the module doc).
    Malformed lines are skipped with a warning (occnav.report.iter_rows)."""
    from occnav.report import error_kind, is_error, iter_rows

    if rerun_errors not in RERUN_ERRORS:
        raise ConfigError(None, "rerun_errors", f"must be one of {', '.join(RERUN_ERRORS)}, got {rerun_errors!r}")
    last: dict[str, dict] = {}
    if path.exists():
        for _, row in iter_rows(path):
            if isinstance(row.get("key"), str):
                last[row["key"]] = row  # the last row of a key wins, as in the report

    def rerun(row):
        if not is_error(row) or rerun_errors == "none":
            return False
        return rerun_errors == "all" or error_kind(row) == "infrastructure"

    return {k for k, row in last.items() if not rerun(row)}


def _repair_tail(path: Path) -> None:
    """Drop a partial last line (a crash mid-write) so appends start on a fresh line."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def run_bench(exp: Experiment, out: str | Path = "results/table3", workers: int | None = None,
              backend: str = "pool", resume: bool = False, report: bool = True, progress: bool = True,
              rerun_errors: str = "all", device: str = "cpu") -> list[dict]:
    """Run the sweep; returns the rows produced in this call. Builds the report at the end.
    resume: skip the trials already in OUT/trials.jsonl, except the error rows `rerun_errors`
    names ("all", the default; "infrastructure": only where a worker died; "none").
    device: where the network modules run (cpu, cuda[:N], auto; with ray: cuda, the GPU ray
    gives each task)."""
    device = check_device(device, "device")
    check_seed(exp.seed, "seed")
    check_trials(exp.trials_per_world, "trials_per_world")
    check_workers(workers)
    out = check_out_dir(out)
    check_rows_file(out / "trials.jsonl")
    check_perception(exp)
    check_worlds(exp)
    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "trials.jsonl"
    if resume:
        _repair_tail(jsonl)
    elif jsonl.exists() and jsonl.stat().st_size:
        jsonl.rename(out / f"trials.{time.strftime('%Y%m%d-%H%M%S')}.jsonl.bak")
    done = finished_keys(jsonl, rerun_errors) if resume else set()
    tasks = longest_first([t for t in make_tasks(exp, device) if t["key"] not in done])
    preload = sorted({(t["perception"], t["checkpoint"], t["device"]) for t in tasks})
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
        else:
            parallel.run(run_task, tasks, workers, on_result=lambda i, result: emit(_pool_row(tasks[i], result)),
                         initializer=init_worker, initargs=(preload,), max_deaths=MAX_WORKER_DEATHS)
    finally:
        bar.close()
        writer.close()
    if report:
        from occnav.report import build_report

        build_report(out)
    return rows


def _pool_row(task: dict, result) -> dict:
    """The row of a trial, or the error row for a trial that `occnav.parallel` could not run."""
    if not isinstance(result, parallel.Failed):
        return result
    if result.error is not None:  # run_task catches the trial's errors: its row did not come back
        return error_row(task, "infrastructure", f"{type(result.error).__name__}: {result.error}")
    return error_row(task, "infrastructure", f"BrokenProcessPool: the worker process died {result.deaths} "
                                             "times running this trial (killed, out of memory or a crash)")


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
    # ray hides every GPU from a task that asks for none (CUDA_VISIBLE_DEVICES=""): a GPU task
    # asks for a share of one, so that `workers` of them fit on a GPU together
    gpu = 1.0 / max(workers, 1) if any(t["device"] != "cpu" for t in tasks) else 0
    remote = ray.remote(num_cpus=1, num_gpus=gpu)(_ray_task)
    try:
        refs = {remote.remote(t, preload): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                task = refs.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as err:  # ray retried a dead worker's task already (max_retries)
                    row = error_row(task, "infrastructure", f"{type(err).__name__}: {err}")
                emit(row)
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
