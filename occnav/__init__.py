"""OccNav: headless perception-aware navigation benchmark for aerial-ground robots.

Data flow (one module per stage): world (occnav.world) -> LiDAR (occnav.lidar) ->
voxel map (occnav.mapping) -> perception (occnav.perception) -> planner (planners) ->
robot (occnav.robot) -> metrics (occnav.trial, occnav.bench, occnav.report).
"""
__version__ = "0.1.0"
