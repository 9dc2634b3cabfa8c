"""OccNav: headless perception-aware navigation benchmark for aerial-ground robots.

Data flow (one module per stage): world (occnav.world) -> LiDAR (occnav.lidar) ->
voxel map (occnav.mapping) -> perception (occnav.perception) -> planner (planners) ->
robot (occnav.robot) -> metrics (occnav.trial, occnav.bench, occnav.report).
"""
__version__ = "0.1.0"


def _register_envs() -> None:
    """`gymnasium.make("occnav/AerialGroundNav-v0", world=...)` once `occnav` is imported."""
    try:
        import gymnasium
    except ImportError:  # the env is optional for library users
        return
    if "occnav/AerialGroundNav-v0" not in gymnasium.registry:
        gymnasium.register(id="occnav/AerialGroundNav-v0", entry_point="occnav.env:AerialGroundNavEnv")


_register_envs()


def _import_pybullet_quietly() -> None:
    """pybullet prints its build-time banner on the C-level stderr at import; every occnav
    command would start with it, above the one-line errors the CLI promises. Importing it
    once here with fd 2 pointed at /dev/null silences it for every later `import pybullet`."""
    import os
    import sys

    if "pybullet" in sys.modules:
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real fd 2 (embedded interpreters)
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            try:
                import pybullet  # noqa: F401
            except ImportError:
                pass
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_import_pybullet_quietly()
