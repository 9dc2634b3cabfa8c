"""Perception modules: from the current scan and its local input grid, a completed semantic grid.

Protocol (duck-typed; subclass `PerceptionModule` for the defaults):
    reset(world_spec) -> None          called once at the start of each trial
    complete(scan, local_occupancy, points_grid, pose) -> Completion
        scan: `occnav.lidar.Scan`; local_occupancy: bool [X,Y,Z] in `grid` (the robot's
        footprint frame at `pose` = (x, y, 0, yaw)); points_grid: [N,4] float32 grid frame.
    grid: GridSpec                      the local grid the module works in (NAV_GRID)

Modules by name, all in one registry (`REGISTRY`: name, factory, default checkpoint):
`none` (what was observed, nothing more), `sconet`, `occrwkv` (the shipped checkpoints under
occrwkv/weights/ or an explicit checkpoint), `oracle` (the ground truth voxelized from the world
spec: the upper bound), `oracle-seen` (the ground truth of only the objects a scan has hit: what a
completion of partly seen structure can reach). A registered name takes parameters after a colon,
`oracle:recall=0.5,fp=0.02` (the degraded oracle, `DegradedOracle`). A network module takes a
label after "@", `occrwkv@no-sem-rwkv`: the same module with another checkpoint (an experiment's
`checkpoints:` or `--checkpoint` gives it), so one sweep can run several trained variants side by
side, each with its own rows and table line. A user's own module is
named by import path "package.module:ClassName" (constructed with keywords `checkpoint=` and
`device=` when it accepts them). Modules are cached per process (`get_module`), so a worker loads
a network once. A torch device (`device=`, `--device`) reaches only the modules that take one
(`takes_device`): the networks, and user modules with a `device` argument; the others run on
the CPU whatever is asked, so their results never depend on it.
"""
from __future__ import annotations

import importlib
import inspect
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec
from occnav.mapping import TRAINED_INPUT_MODES

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "occrwkv" / "weights"
# The fusion threshold of each shipped checkpoint, chosen on validation frames by
# `occnav eval --choose-threshold` (never on benchmark worlds).
FUSION_FILE = WEIGHTS_DIR / "fusion.yaml"


def _fusion_entry(checkpoint: Path):
    """A shipped checkpoint's entry in the fusion file (None: not shipped, or no entry)."""
    import yaml

    if checkpoint.resolve().parent != WEIGHTS_DIR.resolve() or not FUSION_FILE.is_file():
        return None
    return (yaml.safe_load(FUSION_FILE.read_text()) or {}).get(checkpoint.name)


def fusion_threshold(checkpoint: Path) -> float | None:
    """The recorded p(obstacle) threshold of a shipped checkpoint (None: none recorded)."""
    entry = _fusion_entry(checkpoint)
    if not entry:
        return None
    if not isinstance(entry, dict) or not isinstance(entry.get("p_obstacle_min"), (int, float)):
        raise ConfigError(str(FUSION_FILE), f"{checkpoint.name}.p_obstacle_min",
                          "missing or not a number (occnav eval --choose-threshold records it)")
    return float(entry["p_obstacle_min"])


def fusion_near_seen(checkpoint: Path) -> float | None:
    """The recorded near-seen filter of a shipped checkpoint (`near_seen_voxels` in its fusion
    entry: its added obstacle voxels only that close to an observed one; None: none recorded).
    A trial's `prediction_near_seen_voxels`, when set, overrides it."""
    entry = _fusion_entry(checkpoint)
    if not isinstance(entry, dict) or entry.get("near_seen_voxels") is None:
        return None
    v = entry["near_seen_voxels"]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
        raise ConfigError(str(FUSION_FILE), f"{checkpoint.name}.near_seen_voxels", f"must be a number > 0, got {v!r}")
    return float(v)


def record_fusion_threshold(name: str, row: dict, chosen_on: str) -> None:
    import yaml

    data = (yaml.safe_load(FUSION_FILE.read_text()) or {}) if FUSION_FILE.is_file() else {}
    from occrwkv.fusion import MIN_PRECISION

    # a re-chosen threshold replaces the whole entry: a near-seen filter validated in navigation
    # with the old checkpoint (rule 21) is not carried over to a new one without a new validation
    data[name] = {"p_obstacle_min": float(row["threshold"]), "chosen_on": chosen_on,
                  "criterion": f"the lowest threshold at which the obstacle voxels added to the input reach "
                               f"precision {MIN_PRECISION} (occrwkv.fusion)",
                  "precision": round(float(row["precision"]), 4), "recall": round(float(row["recall"]), 4)}
    FUSION_FILE.write_text(yaml.safe_dump(data, sort_keys=True))


@dataclass
class Completion:
    labels: np.ndarray | None       # uint8 [X,Y,Z] learning ids, 0 = empty (local grid);
                                    # None only beside probs, for a caller that gates them
    probs: np.ndarray | None = None  # float32 [20,X,Y,Z] where the module has them


class PerceptionModule:
    name = "base"
    grid: GridSpec = NAV_GRID
    uses_input = True   # False: it reads no points, so the trial casts no perception scan for it
                        # and hands it the mapping scan, whose intensities are NaN (occnav.lidar)

    def reset(self, world_spec) -> None:
        """Called at the start of each trial with the world's spec (most modules ignore it)."""

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        raise NotImplementedError


class NoPerception(PerceptionModule):
    """Returns only what the scan observed: adds nothing to the map."""

    name = "none"
    uses_input = False

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        return Completion(labels=np.zeros(self.grid.dims, dtype=np.uint8))


class OraclePerception(PerceptionModule):
    """Ground truth of the world in the local grid: the upper bound of any completion."""

    name = "oracle"
    uses_input = False

    def __init__(self):
        self._spec = None

    def reset(self, world_spec) -> None:
        self._spec = world_spec

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        from occnav.world.voxelize import voxelize

        if self._spec is None:
            raise RuntimeError("oracle perception used before reset(world_spec)")
        return Completion(labels=voxelize(self._spec, self.grid, tuple(pose)))


class DegradedOracle(OraclePerception):
    """The ground truth with a given recall and false-positive rate: how good must completion
    be before it pays off in navigation? Of the occupied truth voxels a fraction `recall` is
    kept, and a fraction `fp` of the empty ones is marked occupied (class `fp_class`).

    Which voxels are dropped or added is a fixed function of the world voxel (a seeded uniform
    field over the world's voxels), not redrawn per call, so that the same place looks the same
    from every pose, as a network's mistakes mostly do, and a trial stays deterministic. At
    recall 1, fp 0 it is the oracle; at recall 0, fp 0 it predicts nothing (= `none`).
    """

    def __init__(self, recall: float = 1.0, fp: float = 0.0, seed: int = 0, fp_class: str = "building"):
        super().__init__()
        from occrwkv.data.labels import CLASS_ID

        for name, v in (("recall", recall), ("fp", fp)):
            if not 0.0 <= v <= 1.0:
                raise ConfigError(None, "perception", f"oracle {name} must be in [0, 1], got {v}")
        if fp_class not in CLASS_ID:
            raise ConfigError(None, "perception", f"oracle fp_class: unknown class {fp_class!r}")
        self.recall, self.fp, self.seed, self.fp_id = float(recall), float(fp), int(seed), CLASS_ID[fp_class]
        self.name = f"oracle:recall={recall:g},fp={fp:g}"
        self._field = None

    def reset(self, world_spec) -> None:
        super().reset(world_spec)
        self._field = None

    def _uniform(self, idx: np.ndarray) -> np.ndarray:
        """A uniform number in [0, 1) per world voxel index [N, 3], the same on every call."""
        # a hash of the integer voxel coordinates (splitmix64's finaliser): no world-sized table
        k = (idx[:, 0].astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
             ^ idx[:, 1].astype(np.uint64) * np.uint64(0xBF58476D1CE4E5B9)
             ^ idx[:, 2].astype(np.uint64) * np.uint64(0x94D049BB133111EB)
             ^ np.uint64(self.seed) * np.uint64(0xD6E8FEB86659FD93))
        k ^= k >> np.uint64(30)
        k *= np.uint64(0xBF58476D1CE4E5B9)
        k ^= k >> np.uint64(27)
        k *= np.uint64(0x94D049BB133111EB)
        k ^= k >> np.uint64(31)
        return (k >> np.uint64(11)).astype(np.float64) / float(1 << 53)

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        from occnav.grid import pose_matrix, transform_points

        truth = super().complete(scan, local_occupancy, points_grid, pose).labels
        if self.recall >= 1.0 and self.fp <= 0.0:
            return Completion(labels=truth)
        g = self.grid
        centres = g.centers().reshape(-1, 3)
        world = transform_points(pose_matrix(*pose), centres)
        cells = np.floor(world / g.voxel_m).astype(np.int64)
        u = self._uniform(cells).reshape(g.dims)
        out = np.where((truth > 0) & (u < self.recall), truth, 0).astype(np.uint8)
        # a second, independent draw for the false positives: the same hash at shifted cells
        v = self._uniform(cells + np.array([7919, 104729, 1299709])).reshape(g.dims)
        add = (truth == 0) & (v < self.fp)
        add[:, :, 0] = False       # the ground layer: a false positive there is not an obstacle
        out[add] = self.fp_id
        return Completion(labels=out)


class SeenObjectsOracle(OraclePerception):
    """The ground truth of only the objects the robot's scans have hit so far: a perfect
    completion of what it has partly seen, and nothing of what it has not.

    What separates the oracle's benefit that a completion network can reach by extending
    observed structure (a wall's hidden part, a box's far side) from the part that needs
    objects no ray has touched, which no network can infer from the scan alone in worlds whose
    objects are placed at random. An object counts as seen once an occupied voxel of the
    accumulated input lies within half a voxel's diagonal of it (monotone over a trial: it
    stays revealed). Ground-like objects are always kept: they never become obstacles.
    """

    name = "oracle-seen"
    input_mode = "accumulated"    # what the map has seen occupied so far, not one scan
    GROUND_Z_M = 0.1              # occupied voxels below this are the ground

    def reset(self, world_spec) -> None:
        super().reset(world_spec)
        self._seen: set[int] = set()

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        from dataclasses import replace

        from occnav.grid import pose_matrix, transform_points
        from occnav.world.voxelize import voxelize

        if self._spec is None:
            raise RuntimeError("oracle-seen perception used before reset(world_spec)")
        g = self.grid
        idx = np.argwhere(local_occupancy)
        centres = g.origin + (idx + 0.5) * g.voxel_m
        world = transform_points(pose_matrix(*pose), centres[centres[:, 2] >= self.GROUND_Z_M])
        margin = 0.5 * math.sqrt(3.0) * g.voxel_m
        for i, obj in enumerate(self._spec.objects):
            if i in self._seen or obj.ground_like or not len(world):
                continue
            lo, hi = obj.aabb()
            near = np.all((world >= lo - margin) & (world <= hi + margin), axis=1)
            if near.any() and obj.contains_xy(world[near, :2], margin).any():
                self._seen.add(i)
        kept = tuple(o for i, o in enumerate(self._spec.objects) if o.ground_like or i in self._seen)
        return Completion(labels=voxelize(replace(self._spec, objects=kept), g, tuple(pose)))


class NetworkPerception(PerceptionModule):
    """A trained `occrwkv` model (OccRWKV or SCONet); loaded once, run on `device` (the CPU by
    default; `auto`: the GPU when torch sees one). `predict` takes numpy in and gives numpy out
    on any device."""

    def __init__(self, name: str, checkpoint: str | Path | None = None, with_probs: bool = False,
                 device: str = "cpu"):
        import occrwkv
        from occrwkv.device import resolve_device

        self.name = name
        # resolved before the load: an unavailable GPU is one line, not a CUDA traceback later
        self.device = resolve_device(device, field="device")
        # The map only takes labels; the 20-class softmax over every voxel costs ~20-30 % of a
        # nav frame, so trials skip it unless a caller asks for probabilities.
        self.with_probs = with_probs
        self.with_labels = True   # False (with probs): the trial's gate builds its own labels
        path = Path(checkpoint) if checkpoint else REGISTRY[name].checkpoint
        if not path.is_file():
            raise ConfigError(str(path), "checkpoint", f"no checkpoint for perception '{name}' (train one or pass --checkpoint)")
        from occrwkv.checkpoint import CheckpointError

        # a builtin name must load its own architecture, never another model's weights silently
        expect = name if name in ("occrwkv", "sconet") else None
        try:
            self.model = occrwkv.load_checkpoint(str(path), expect_model=expect)
        except ConfigError:
            raise
        except CheckpointError as err:
            raise ConfigError(str(path), "checkpoint", f"perception '{name}': {err.message}") from None
        except Exception as err:  # a corrupt or foreign file: one line, not a traceback
            raise ConfigError(str(path), "checkpoint", f"cannot load: {err}") from None
        if hasattr(self.model, "eval"):
            self.model.eval()
        if self.device != "cpu":
            self.model = self.model.to(self.device)
        self.grid = model_grid(self.model)
        self.input_mode = checkpoint_input_mode(getattr(self.model, "checkpoint_meta", None), path)
        # the trial gates predicted voxels by p(obstacle) >= this (occnav.trial.perceiving)
        self.confidence_threshold = fusion_threshold(path)
        # its added obstacles only near observed ones (occnav.trial.perceiving.near_seen), where
        # its fusion entry says so
        self.near_seen_voxels = fusion_near_seen(path)

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        import torch

        with torch.no_grad():
            labels, probs = self.model.predict(points_grid, local_occupancy, with_probs=self.with_probs,
                                               with_labels=self.with_labels or not self.with_probs)
        return Completion(labels=None if labels is None else np.asarray(labels, dtype=np.uint8), probs=probs)


def checkpoint_input_mode(meta: dict | None, path) -> str:
    """The input occupancy a checkpoint was trained on, from its metadata (`occnav train
    --input-mode`): "scan" (one scan, also for checkpoints older than the option) or "accumulated"."""
    mode = (meta or {}).get("input_mode") or "scan"
    if mode not in TRAINED_INPUT_MODES:
        raise ConfigError(str(path), "checkpoint", f"unknown input_mode {mode!r} in its metadata")
    return mode


def model_grid(model) -> GridSpec:
    """The local grid a model was built for (its config's lims and sizes); NAV_GRID otherwise."""
    cfg = getattr(model, "cfg", None)
    lims, sizes = getattr(cfg, "lims", None), getattr(cfg, "sizes", None)
    if lims is None or sizes is None:
        return NAV_GRID
    lims = tuple((float(lo), float(hi)) for lo, hi in lims)
    return GridSpec(lims=lims, voxel_m=(lims[0][1] - lims[0][0]) / int(sizes[0]))


@dataclass(frozen=True)
class Registered:
    """A module the benchmark knows by name."""

    factory: object                   # callable(checkpoint, **params) -> PerceptionModule
    checkpoint: Path | None = None    # its default checkpoint; None: it takes none
    params: tuple[str, ...] = ()      # parameters `name:key=value,...` may set
    device: bool = False              # True: the factory also takes device= (a torch model)


def _network(name):
    return lambda checkpoint=None, device="cpu": NetworkPerception(name, checkpoint, device=device)


REGISTRY: dict[str, Registered] = {
    "none": Registered(lambda checkpoint=None: NoPerception()),
    "sconet": Registered(_network("sconet"), WEIGHTS_DIR / "sconet_nav.pt", device=True),
    "occrwkv": Registered(_network("occrwkv"), WEIGHTS_DIR / "occrwkv_nav.pt", device=True),
    "oracle": Registered(lambda checkpoint=None, **kw: DegradedOracle(**kw) if kw else OraclePerception(),
                         params=("recall", "fp", "seed", "fp_class")),
    "oracle-seen": Registered(lambda checkpoint=None: SeenObjectsOracle()),
}
BUILTIN = tuple(REGISTRY)
SHIPPED_CHECKPOINTS = {n: r.checkpoint for n, r in REGISTRY.items() if r.checkpoint is not None}


LABEL_CHARS = re.compile(r"[A-Za-z0-9_.-]+")


def parse_name(name: str) -> tuple[str, dict]:
    """("oracle", {"recall": 0.5, "fp": 0.02}) for "oracle:recall=0.5,fp=0.02"; ("occrwkv", {})
    for the labelled "occrwkv@no-sem-rwkv"; a user's "pkg.mod:Class" (no registered name before
    the colon) comes back whole, without params."""
    head, sep, rest = name.partition(":")
    base, at, label = head.partition("@")
    if at and base in REGISTRY:
        if REGISTRY[base].checkpoint is None:
            raise ConfigError(None, "perception", f"'{name}': only a network module takes a label "
                                                  f"(@...: another checkpoint of it); '{base}' loads none")
        if not LABEL_CHARS.fullmatch(label):
            raise ConfigError(None, "perception", f"'{name}': a label after @ is letters, digits, '.', '-' "
                                                  f"or '_', got {label!r}")
        if sep:
            raise ConfigError(None, "perception", f"'{name}': '{base}' takes no parameters after ':'")
        return base, {}
    if not sep or base not in REGISTRY:
        return name, {}
    allowed = REGISTRY[base].params
    params = {}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or key not in allowed:
            raise ConfigError(None, "perception", f"'{name}': {item!r} is not one of "
                                                  f"{', '.join(k + '=VALUE' for k in allowed) or 'no parameters'}")
        try:
            params[key] = value if key == "fp_class" else (int(value) if key == "seed" else float(value))
        except ValueError:
            raise ConfigError(None, "perception", f"'{name}': {key} must be a number, got {value!r}") from None
    return base, params


def check_checkpoint(name: str, checkpoint, field: str = "--checkpoint") -> None:
    """A checkpoint given to a module that takes none would be ignored silently: an error."""
    if not checkpoint:
        return
    base, _ = parse_name(name)
    if base in REGISTRY:
        if REGISTRY[base].checkpoint is None:
            raise ConfigError(None, field, f"perception '{name}' has no checkpoint (got {checkpoint})")
        return
    if "checkpoint" not in inspect.signature(_import_class(name)).parameters:
        raise ConfigError(None, field, f"perception '{name}' takes no checkpoint= argument (got {checkpoint})")


def is_labelled(name: str) -> bool:
    """Whether `name` is a registered network with a label (`occrwkv@x`), which names a checkpoint
    other than the shipped one and so must be given one."""
    head = name.partition(":")[0]
    return "@" in head and parse_name(name)[0] != name


def default_checkpoint(name: str) -> Path | None:
    base, _ = parse_name(name)
    return REGISTRY[base].checkpoint if base in REGISTRY else None


def _import_class(name: str):
    mod_name, _, cls_name = name.partition(":")
    try:
        return getattr(importlib.import_module(mod_name), cls_name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ConfigError(None, "perception", f"cannot import '{name}': {err}") from None


def takes_device(name: str) -> bool:
    """Whether the module `name` runs where it is told (a registered network, or a user class
    with a `device` argument); the rest run on the CPU whatever `device` says."""
    base, _ = parse_name(name)
    if base in REGISTRY:
        return REGISTRY[base].device
    return ":" in name and "device" in inspect.signature(_import_class(name)).parameters


def effective_device(name: str, device: str = "cpu") -> str:
    """The device module `name` will run on when asked for `device` (already resolved)."""
    return "cpu" if device == "cpu" or not takes_device(name) else device


def make_module(name: str, checkpoint: str | None = None, device: str = "cpu") -> PerceptionModule:
    base, params = parse_name(name)
    if is_labelled(name) and not checkpoint:
        raise ConfigError(None, "--checkpoint", f"perception '{name}' is a labelled variant: give its checkpoint")
    if base in REGISTRY:
        reg = REGISTRY[base]
        return reg.factory(checkpoint, device=device, **params) if reg.device else reg.factory(checkpoint, **params)
    if ":" in name:
        cls = _import_class(name)
        accepts = inspect.signature(cls).parameters
        kw = {"checkpoint": checkpoint} if "checkpoint" in accepts else {}
        if "device" in accepts:
            kw["device"] = device
        return cls(**kw)
    raise ConfigError(None, "perception", f"unknown module '{name}' (one of {', '.join(BUILTIN)} or 'pkg.mod:Class')")


_CACHE: dict[tuple[str, str | None, str], PerceptionModule] = {}


def get_module(name: str, checkpoint: str | None = None, device: str = "cpu") -> PerceptionModule:
    """The process-wide instance of a module on `device` (networks are loaded once per worker)."""
    key = (name, str(checkpoint) if checkpoint else None, device)
    if key not in _CACHE:
        _CACHE[key] = make_module(name, checkpoint, device)
    return _CACHE[key]
