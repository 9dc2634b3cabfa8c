"""Synthetic semantic-scene-completion data from the generated worlds (SemanticKITTI layout).

One sequence per world. The robot is placed at poses along feasible routes of the world
(driving, and flying for a fraction of the frames); each frame is one LiDAR scan and the
grids of the `nav` config (`occnav.grid.NAV_GRID`) at that pose:

- Grid frame = the robot's footprint frame: gravity-aligned (the robot never rolls or
  pitches, so neither does the grid), x along the heading, origin on the ground (z = 0)
  below the sensor, whatever the robot's altitude. The sensor sits at (0, 0, h) in it, with
  h = robot z (0 when driving, the altitude when flying) + the LiDAR's mount height; h is
  written per frame to `sensor_height.txt`, and `p_grid = p_velodyne + (0, 0, h)`.
- `velodyne/NNNNNN.bin`: the scan in the sensor frame (x, y, z, intensity float32). By
  default only the half revolution facing the grid (azimuth within +-90 deg, sensor x >= 0)
  is cast: the grid lies ahead of the sensor, so the other half never reaches it and every
  loader crops it away; `full_scan` casts all 360 deg.
- `labels/NNNNNN.label`: uint32 raw SemanticKITTI id of each point's hit (instance 0).
- `voxels/NNNNNN.bin`: input occupancy, the voxels that hold at least one point of this
  single scan (as SemanticKITTI's `.bin`).
- `voxels/NNNNNN.label`: ground truth, uint16 raw ids, from the world spec by the exact
  voxelizer (`occnav.world.voxelize`: a voxel takes an object's class when its centre is
  inside it; where none is, the class of any of its 2x2x2 sub-voxel centres inside one, so
  that thin fences and poles are not lost; see `solid_labels`). SOLID occupancy: the whole
  volume of every object is labelled, hidden interior included, because the planner must
  avoid the whole volume, not a shell. The voxels of this scan's hits still empty after that
  (a surface grazing a voxel) get the hit's class, so every input voxel is occupied in the
  ground truth.
- `voxels/NNNNNN.invalid`: what no evaluation (and no loss) should count: the voxels whose
  truth cannot be known. In the simulator that is none: beyond a world's bounds there is
  flat ground (the ground plane is infinite; the LiDAR sees it there) and nothing else, so
  those voxels are labelled ground / empty and supervised like the rest, and the nav grid
  has no layer below the ground. The files are all zero here and are still written, so that
  every SemanticKITTI loader finds them; on real data they mark what the scans never
  reached. (Until this was changed, out-of-bounds voxels were invalid, which left 49 % of
  the voxels 7-11 m ahead and 97 % of those 20-26 m ahead unsupervised.)
- `voxels/NNNNNN.occluded`: voxels not seen from this scan: neither crossed by a ray
  (sampled at half-voxel steps from the sensor up to its hit, or to max range for rays
  without a return) nor holding a hit. Informational, as in SemanticKITTI.
- `poses.txt`: world <- sensor pose per frame (3x4 row-major, absolute world frame, not
  relative to the first frame as KITTI's). `calib.txt`: `Tr` = identity (the "camera" is
  the LiDAR) and P0..P3 = [I | 0] placeholders so that KITTI tools parse the file.
- `route_cells.npz` (only with `route_scan_spacing_m`, `--route-scan-spacing`): the world voxels
  that the trial's mapping LiDAR hits from every `route_scan_spacing_m` along each route chain,
  each with the first frame whose accumulated input holds it (`route_scans`; read by
  `occrwkv.data.accumulate`). A trial's map is fed a scan every ~0.1 m; without these cells a
  frame's accumulated input holds only the scans of the frames before it, metres apart: about
  40 % of the voxels a trial gives the network there (measured on two worlds: 0.1 m route scans
  2.6x the voxels of none, 0.2 m 0.95x those of 0.1 m; README, training section).

`DIR/splits.yaml` holds the sequences of each split: train and val worlds come from the
training families with disjoint seed ranges (val seeds are never used in training), test
worlds from a family withheld from training entirely (zero-shot; default `warehouse`, which
no benchmark uses, so the navigation networks train on all four benchmark families; every
class it uses (building, fence, other-vehicle, pole, parking) occurs in the others, so the test
measures generalisation to an unseen layout rather than to unseen classes). World seeds are at
least 1,000,000 (see `SEED_STRIDE`); experiments draw theirs below that, so no dataset world is
ever a benchmark world.

Poses: one frame at the start facing the goal (where a trial makes its first plan), then
frames along the start -> goal route as trials drive and fly it (heading along the route, or
towards the goal for `goal_facing_fraction` of them, as a robot heading for the goal sees the
scene), and the rest along a random route between two drivable cells. Routes are shortest paths (Dijkstra) on the columns of
the world grid by `occnav.world.connectivity`'s drive/fly rules, not OMPL plans: exact,
deterministic and independent of a planner's time budget. `DIR/dataset.yaml`
records every generation parameter, so the same command (or `DatasetConfig`) regenerates
the same files byte for byte.

Modules: `config` (DatasetConfig, validate, the seed rule, SequenceTask, DatasetSummary),
`splits` (plan_sequences), `routes` (the route map on `occnav.world.connectivity`, Dijkstra
routes), `poses` (sample_poses, sequence_poses), `frames` (one scan's grids, distance bands),
`writer` (frame files, calib, splits.yaml, dataset.yaml), `route_scans` (the mapping scans between
frames), `generate` (a sequence, the dataset, the process pool).
"""
from __future__ import annotations

from occnav.dataset.config import (BAND_M, DEFAULT_TEST_FAMILY, LIDAR_PRESETS, SEED_STRIDE, SPLIT_OFFSET,
                                   SPLIT_SPAN, SPLITS, DatasetConfig, DatasetSummary, SequenceTask,
                                   config_dict, validate)
from occnav.dataset.frames import (Frame, band_counts, distance_bands, input_occupancy, make_lidar,
                                   observed_voxels, scan_frame, solid_labels)
from occnav.dataset.generate import generate_dataset, generate_sequence
from occnav.dataset.poses import sample_poses, sequence_poses
from occnav.dataset.routes import RouteMap, random_route, route_map, shortest_route
from occnav.dataset.splits import plan_sequences
from occnav.dataset.writer import config_lidar_dict, kitti_calib, write_frame, write_metadata

__all__ = [
    "BAND_M", "DEFAULT_TEST_FAMILY", "LIDAR_PRESETS", "SEED_STRIDE", "SPLIT_OFFSET", "SPLIT_SPAN", "SPLITS",
    "DatasetConfig", "DatasetSummary", "SequenceTask", "config_dict", "validate",
    "Frame", "band_counts", "distance_bands", "input_occupancy", "make_lidar", "observed_voxels",
    "scan_frame", "solid_labels",
    "generate_dataset", "generate_sequence",
    "sample_poses", "sequence_poses",
    "RouteMap", "random_route", "route_map", "shortest_route",
    "plan_sequences",
    "config_lidar_dict", "kitti_calib", "write_frame", "write_metadata",
]
