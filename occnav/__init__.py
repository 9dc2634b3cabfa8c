"""OccNav: headless perception-aware navigation benchmark for aerial-ground robots.

Data flow (one module per stage): world (occnav.world) -> LiDAR (occnav.lidar) ->
voxel map (occnav.mapping) -> perception (occnav.perception) -> planner (planners) ->
robot (occnav.robot) -> metrics (occnav.trial, occnav.bench, occnav.report).

`import occnav` is cheap: it imports neither pybullet nor torch. It registers the gymnasium
env id `occnav/AerialGroundNav-v0` (`register_envs`, also the package's `gymnasium.envs` entry
point; gymnasium 1.x loads no plugins, so without `import occnav` use
`gymnasium.make("occnav:occnav/AerialGroundNav-v0")`), and arranges for pybullet's build banner
to be silenced whenever pybullet is first imported.
"""
from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import sys

__version__ = "0.1.0"

ENV_ID = "occnav/AerialGroundNav-v0"


def register_envs() -> None:
    """Register `occnav/AerialGroundNav-v0` with gymnasium (once; no-op without gymnasium).
    The entry point of group `gymnasium.envs` in pyproject.toml names this function."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # the env is optional for library users
        return
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="occnav.env:AerialGroundNavEnv")


register_envs()


class _StderrSilenced:
    """Point the C-level fd 2 at /dev/null for the duration (no-op without a real fd 2)."""

    def __enter__(self):
        self._saved = None
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            with open(os.devnull, "w") as devnull:
                os.dup2(devnull.fileno(), 2)
        except (OSError, ValueError, AttributeError):  # embedded interpreters
            if self._saved is not None:
                os.close(self._saved)
            self._saved = None
        return self

    def __exit__(self, *exc):
        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
        return False


class _QuietLoader(importlib.abc.Loader):
    def __init__(self, inner):
        self._inner = inner

    def create_module(self, spec):
        with _StderrSilenced():
            return self._inner.create_module(spec)

    def exec_module(self, module):
        with _StderrSilenced():
            self._inner.exec_module(module)


class _QuietPybullet(importlib.abc.MetaPathFinder):
    """pybullet prints its build-time banner on the C-level stderr when it loads; every occnav
    command would start with it, above the one-line errors the CLI promises. This finder
    loads pybullet (the first time anything imports it, never at `import occnav`) with fd 2
    pointed at /dev/null, then steps aside."""

    def find_spec(self, name, path=None, target=None):
        if name != "pybullet":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


if "pybullet" not in sys.modules and not any(isinstance(f, _QuietPybullet) for f in sys.meta_path):
    sys.meta_path.insert(0, _QuietPybullet())
