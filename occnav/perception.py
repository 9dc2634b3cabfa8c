"""Perception modules: from the current scan and its local input grid, a completed semantic grid.

Protocol (duck-typed; subclass `PerceptionModule` for the defaults):
    reset(world_spec) -> None          called once at the start of each trial
    complete(scan, local_occupancy, points_grid, pose) -> Completion
        scan: `occnav.lidar.Scan`; local_occupancy: bool [X,Y,Z] in `grid` (the robot's
        footprint frame at `pose` = (x, y, 0, yaw)); points_grid: [N,4] float32 grid frame.
    grid: GridSpec                      the local grid the module works in (NAV_GRID)

Modules by name: `none` (what was observed, nothing more), `sconet`, `occrwkv` (the shipped
checkpoints under occrwkv/weights/ or an explicit checkpoint), `oracle` (the ground truth
voxelized from the world spec: the upper bound). A user's own module is named by import path
"package.module:ClassName" (constructed with keyword `checkpoint=` when it accepts it).
Modules are cached per process (`get_module`), so a worker loads a network once.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "occrwkv" / "weights"
SHIPPED_CHECKPOINTS = {"occrwkv": WEIGHTS_DIR / "occrwkv_nav.pt", "sconet": WEIGHTS_DIR / "sconet_nav.pt"}


@dataclass
class Completion:
    labels: np.ndarray              # uint8 [X,Y,Z] learning ids, 0 = empty (local grid)
    probs: np.ndarray | None = None  # float32 [20,X,Y,Z] where the module has them


class PerceptionModule:
    name = "base"
    grid: GridSpec = NAV_GRID
    uses_input = True   # False: the trial need not cast a perception scan for it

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


class NetworkPerception(PerceptionModule):
    """A trained `occrwkv` model (OccRWKV or SCONet); loaded once, run on the CPU."""

    def __init__(self, name: str, checkpoint: str | Path | None = None, with_probs: bool = False):
        import occrwkv

        self.name = name
        # The map only takes labels; the 20-class softmax over every voxel costs ~20-30 % of a
        # nav frame, so trials skip it unless a caller asks for probabilities.
        self.with_probs = with_probs
        path = Path(checkpoint) if checkpoint else SHIPPED_CHECKPOINTS[name]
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
        self.grid = model_grid(self.model)

    def complete(self, scan, local_occupancy, points_grid, pose) -> Completion:
        import torch

        with torch.no_grad():
            labels, probs = self.model.predict(points_grid, local_occupancy, with_probs=self.with_probs)
        return Completion(labels=np.asarray(labels, dtype=np.uint8), probs=probs)


def model_grid(model) -> GridSpec:
    """The local grid a model was built for (its config's lims and sizes); NAV_GRID otherwise."""
    cfg = getattr(model, "cfg", None)
    lims, sizes = getattr(cfg, "lims", None), getattr(cfg, "sizes", None)
    if lims is None or sizes is None:
        return NAV_GRID
    lims = tuple((float(lo), float(hi)) for lo, hi in lims)
    return GridSpec(lims=lims, voxel_m=(lims[0][1] - lims[0][0]) / int(sizes[0]))


BUILTIN = ("none", "sconet", "occrwkv", "oracle")


def make_module(name: str, checkpoint: str | None = None) -> PerceptionModule:
    if name == "none":
        return NoPerception()
    if name == "oracle":
        return OraclePerception()
    if name in ("sconet", "occrwkv"):
        return NetworkPerception(name, checkpoint)
    if ":" in name:
        mod_name, _, cls_name = name.partition(":")
        try:
            cls = getattr(importlib.import_module(mod_name), cls_name)
        except (ImportError, AttributeError) as err:
            raise ConfigError(None, "perception", f"cannot import '{name}': {err}") from None
        accepts_ckpt = "checkpoint" in inspect.signature(cls).parameters
        return cls(checkpoint=checkpoint) if accepts_ckpt else cls()
    raise ConfigError(None, "perception", f"unknown module '{name}' (one of {', '.join(BUILTIN)} or 'pkg.mod:Class')")


_CACHE: dict[tuple[str, str | None], PerceptionModule] = {}


def get_module(name: str, checkpoint: str | None = None) -> PerceptionModule:
    """The process-wide instance of a module (networks are loaded once per worker)."""
    key = (name, str(checkpoint) if checkpoint else None)
    if key not in _CACHE:
        _CACHE[key] = make_module(name, checkpoint)
    return _CACHE[key]
