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
