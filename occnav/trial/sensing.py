"""Sensing: the LiDAR on its clock and the world-frame map it feeds (world -> scan -> map)."""
from __future__ import annotations

import time
from collections import defaultdict

from occnav.mapping import VoxelMap

EPS_S = 1e-9   # sim-time comparisons: a tick due at t fires at t despite float sums


class Sensing:
    """The mapping LiDAR (every 1 / lidar_rate_hz), the perception LiDAR (the preset's full
    azimuth resolution over the half revolution facing the local grid, which is what
    `occnav dataset` trains on), and the `VoxelMap` both read from."""

    def __init__(self, spec, cfg, rng, client, body_class, robot_body_id):
        from occnav.lidar import Lidar

        self.cfg, self.rng, self.client = cfg, rng, client
        self.body_class, self.exclude = body_class, (robot_body_id,)
        self.lidar = Lidar(cfg.lidar_config())
        self.perception_lidar = Lidar(cfg.lidar_config(full_resolution=True))
        d = self.perception_lidar.directions
        self.perception_lidar.directions = d[d[:, 0] >= -1e-9]
        self.map = VoxelMap(spec.bounds, cfg.map)
        self.scan = None          # the latest mapping scan
        self.next_scan_s = 0.0
        self.wall_s = defaultdict(float)   # wall time by stage, for profiles only

    def tick(self, t: float, robot) -> bool:
        """Scan and update the map if a scan is due at sim time `t`; True if it did."""
        if t < self.next_scan_s - EPS_S:
            return False
        t0 = time.perf_counter()
        self.scan = self.lidar.scan(self.client, robot.sensor_pose(self.lidar.config), self.rng,
                                    self.body_class, exclude_ids=self.exclude,
                                    # the map reads only xyz; intensities matter only to a module
                                    # that takes the mapping scan as its input (uses_input = False
                                    # modules read no points)
                                    intensity=self.cfg.perception_uses_map_scan)
        t1 = time.perf_counter()
        self.map.update(self.scan)
        self.wall_s["lidar"] += t1 - t0
        self.wall_s["map"] += time.perf_counter() - t1
        self.next_scan_s += 1.0 / self.cfg.lidar_rate_hz
        return True

    def perception_scan(self, robot):
        t0 = time.perf_counter()
        scan = self.perception_lidar.scan(self.client, robot.sensor_pose(self.perception_lidar.config), self.rng,
                                          self.body_class, exclude_ids=self.exclude)
        self.wall_s["lidar"] += time.perf_counter() - t0
        return scan
