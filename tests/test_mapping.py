"""The world-frame voxel map: ray casting, ground handling, the predicted layer, local input."""
from types import SimpleNamespace

import numpy as np
import pytest

from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec, pose_matrix
from occnav.mapping import MapConfig, VoxelMap, grid_pose_of
from planners.api import FREE, OCCUPIED, UNKNOWN


def _scan(points_sensor, pose, miss_dirs=np.zeros((0, 3)), max_range_m=30.0):
    pts = np.zeros((len(points_sensor), 4), np.float32)
    pts[:, :3] = points_sensor
    return SimpleNamespace(points=pts, pose=pose, miss_dirs=np.asarray(miss_dirs, np.float32), max_range_m=max_range_m)


def _wall_scan(height=0.6):
    # a fan of horizontal rays from a sensor at (-5, 0, height) hitting a wall at x = 0.05
    ys = np.linspace(-1.0, 1.0, 41)
    pts = np.stack([np.full_like(ys, 5.05), ys, np.zeros_like(ys)], axis=1)
    return _scan(pts, pose_matrix(-5.0, 0.0, height, 0.0))


def test_ray_casting_marks_free_hit_and_unknown():
    m = VoxelMap((-10, -10, 10, 10))
    m.update(_wall_scan())
    g, origin, voxel = m.planner_grid()
    assert origin == (-10.0, -10.0, -0.1) and voxel == 0.2
    ix = lambda x: int((x + 10) / 0.2)
    iz = 3  # layer of z = 0.6 (0.5..0.7)
    assert g[ix(0.05), 50, iz] == OCCUPIED            # the return's voxel
    assert np.all(g[ix(-4.5):ix(-0.3), 50, iz] == FREE)  # traversed space
    assert g[ix(2.0), 50, iz] == UNKNOWN               # behind the wall
    assert g[ix(0.05), 90, iz] == UNKNOWN              # never swept
    # one hit per voxel per scan: 41 rays over 2 m at 0.2 m -> 11 distinct voxel rows
    assert int((g == OCCUPIED).sum()) == 11


def test_misses_free_clears_after_enough_evidence():
    # pure log-odds (keep_after_hits=0); the default keeps voxels with returns, tested below
    m = VoxelMap((-10, -10, 10, 10), MapConfig(keep_after_hits=0))
    m.update(_wall_scan())
    # the wall vanished: rays through it without a return (max range 8 m)
    dirs = np.tile([[1.0, 0.0, 0.0]], (5, 1))
    for _ in range(3):
        m.update(_scan(np.zeros((0, 3)), pose_matrix(-5.0, 0.0, 0.6, 0.0), miss_dirs=dirs, max_range_m=8.0))
    g, _, _ = m.planner_grid()
    assert g[50, 50, 3] == FREE
    # log-odds: 0.85 - 3 * 0.4 < 0 -> free; after one miss it would still be occupied
    m2 = VoxelMap((-10, -10, 10, 10), MapConfig(keep_after_hits=0))
    m2.update(_wall_scan())
    m2.update(_scan(np.zeros((0, 3)), pose_matrix(-5.0, 0.0, 0.6, 0.0), miss_dirs=dirs, max_range_m=8.0))
    assert m2.planner_grid()[0][50, 50, 3] == OCCUPIED


def test_ground_returns_are_not_obstacles():
    m = VoxelMap((-10, -10, 10, 10))
    # sensor 1 m up, rays down to the ground 3 m ahead
    pts = np.array([[3.0, y, -1.0] for y in np.linspace(-0.5, 0.5, 6)])
    m.update(_scan(pts, pose_matrix(0.0, 0.0, 1.0, 0.0)))
    g, _, _ = m.planner_grid()
    assert not np.any(g == OCCUPIED)
    assert g[65, 50, 0] == FREE and m.ground[65, 50, 0]


def test_prediction_replace_accumulate_and_observed_wins():
    lab = np.zeros(NAV_GRID.dims, np.uint8)
    lab[10, 64, 3] = 13   # building 2.1 m ahead, 0.6 m up (grid frame)
    lab[20, 64, 0] = 9    # road: never an obstacle
    lab[30, 64, 0] = 13   # in the ground layer: dropped (flat ground assumed)
    m = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy="replace"))
    n = m.insert_prediction(lab, NAV_GRID, (0.0, 0.0, 0.0, np.pi / 2))
    assert n == 1
    # yaw 90 deg: grid centre (2.1, 0.1, 0.6) -> world (-0.1, 2.1, 0.6) -> voxel (49, 60, 3)
    (i, j, k), = np.argwhere(m.predicted)
    assert (i, j, k) == (49, 60, 3)
    assert m.planner_grid()[0][i, j, k] == OCCUPIED
    # replace: a new empty prediction removes the old one
    assert m.insert_prediction(np.zeros_like(lab), NAV_GRID, (0, 0, 0, 0)) == 0
    acc = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy="accumulate"))
    acc.insert_prediction(lab, NAV_GRID, (0, 0, 0, 0))
    lab2 = np.zeros_like(lab)
    lab2[12, 64, 3] = 13
    assert acc.insert_prediction(lab2, NAV_GRID, (0, 0, 0, 0)) == 2
    # observed free beats a prediction unless observed_wins is off
    for wins, expect in ((True, FREE), (False, OCCUPIED)):
        mm = VoxelMap((-10, -10, 10, 10), MapConfig(observed_wins=wins))
        # a ray at z = 0.8 from x = -5 to x = 4 observes voxel (50, 50, 4) free
        mm.update(_scan(np.array([[9.0, 0.0, 0.0]]), pose_matrix(-5.0, 0.0, 0.8, 0.0)))
        pred = np.zeros_like(lab)
        pred[25, 64, 4] = 13  # grid centre (5.1, 0.1, 0.8) at x = -5 -> world (0.1, 0.1, 0.8)
        mm.insert_prediction(pred, NAV_GRID, (-5.0, 0.0, 0.0, 0.0))
        (i, j, k), = np.argwhere(mm.predicted)
        assert (i, j, k) == (50, 50, 4) and mm.observed[i, j, k]
        assert mm.planner_grid()[0][i, j, k] == expect


def test_window_policy_replaces_only_inside_the_new_grid_footprint():
    lab = np.zeros(NAV_GRID.dims, np.uint8)
    lab[10, 64, 3] = 13                     # 2.1 m ahead of the grid origin, 0.6 m up
    m = VoxelMap((-10, -10, 10, 10))        # default policy: window
    assert m.config.prediction_policy == "window"
    m.insert_prediction(lab, NAV_GRID, (0.0, 0.0, 0.0, np.pi / 2))    # world (-0.1, 2.1)
    # facing -x from x = 5: the footprint covers x in (-20.6, 5], |y| <= 12.8: the voxel is
    # inside and the empty prediction replaces it
    cols = m.window_columns(NAV_GRID, (5.0, 0.0, 0.0, np.pi))
    assert cols[49, 60] and not cols[80, 60]            # x = 6.1 lies behind that robot
    # facing +x from x = 0: the voxel (x = -0.1) lies behind the footprint and is kept
    assert m.insert_prediction(np.zeros_like(lab), NAV_GRID, (0.0, 0.0, 0.0, 0.0)) == 1
    assert m.insert_prediction(np.zeros_like(lab), NAV_GRID, (5.0, 0.0, 0.0, np.pi)) == 0
    # the footprint of the 25.6 x 25.6 m grid covers at most that area of 0.2 m columns
    assert 0 < m.window_columns(NAV_GRID, (0.0, 0.0, 0.0, 0.7)).sum() <= 128 * 128


def test_local_input_single_scan_in_footprint_frame():
    m = VoxelMap((-10, -10, 10, 10))
    T = pose_matrix(2.0, 3.0, 0.5, 0.3)
    # a return 4 m ahead at ground level (sensor z -0.5) and one 1 m up
    s = _scan(np.array([[4.1, 0.1, -0.5], [4.1, 0.1, 0.5]]), T)
    pts, occ, pose = m.local_input(s)
    assert pose == pytest.approx((2.0, 3.0, 0.0, 0.3))
    assert pts[:, 2].tolist() == pytest.approx([0.0, 1.0])
    assert occ.shape == NAV_GRID.dims and occ.sum() == 2
    assert occ[20, 64, 0] and occ[20, 64, 5]


def test_grid_pose_and_bad_config():
    assert grid_pose_of(pose_matrix(1, 2, 3, -0.7)) == pytest.approx((1, 2, 0, -0.7))
    with pytest.raises(ConfigError, match="prediction_policy"):
        MapConfig(prediction_policy="sometimes")
    with pytest.raises(ConfigError, match="map.bogus"):
        MapConfig.from_dict({"bogus": 1}, "x.yaml")
    with pytest.raises(ConfigError, match="unknown_policy"):
        VoxelMap((0, 0, 1, 1)).planner_grid("maybe")


def test_map_dims_round_up_to_whole_voxels():
    m = VoxelMap((0, 0, 1.05, 2.0))
    assert m.dims == (6, 10, 16)
    assert isinstance(m.grid, GridSpec)


def test_voxels_with_returns_survive_grazing_misses_unless_disabled():
    # forest:100 regression: a trunk's edge voxel holds a return, then rays that return behind
    # it cross it (a grazing view from afar); those misses used to carve it free, which opened
    # and closed a route and made the robot without perception shuttle until the timeout
    pose = pose_matrix(-2.0, 0.05, 0.6, 0.0)
    close = _scan(np.array([[2.05, 0.0, 0.0]]), pose)                 # return at x = 0.05
    past = _scan(np.array([[5.0, 0.0, 0.0]]), pose)                   # crosses x = 0.05, returns at 3.0
    ix = lambda x: int((x + 10) / 0.2)
    for keep, hits, expected in ((1, 1, OCCUPIED), (0, 1, FREE), (3, 2, FREE), (3, 3, OCCUPIED)):
        m = VoxelMap((-10, -10, 10, 10), MapConfig(keep_after_hits=keep))
        for _ in range(hits):
            m.update(close)
        assert m.planner_grid()[0][ix(0.05), 50, 3] == OCCUPIED
        for _ in range(12):                                            # 12 x -0.4 < -3.5
            m.update(past)
        assert m.planner_grid()[0][ix(0.05), 50, 3] == expected, (keep, hits)
        assert m.kept[ix(0.05), 50, 3] == (expected == OCCUPIED)
    with pytest.raises(ConfigError):
        MapConfig(keep_after_hits=-1)


def test_obstacles_near_counts_observed_and_predicted_voxels_apart():
    m = VoxelMap((0.0, 0.0, 4.0, 4.0), MapConfig())
    idx = lambda p: tuple(m.grid.index(np.array([p]))[0][0])
    m.log_odds[idx((1.1, 1.1, 0.0))] = 1.0            # observed obstacle 0.14 m from the query
    m.predicted[idx((1.5, 1.1, 0.15))] = True         # predicted one 0.41 m away
    m.predicted[idx((1.1, 1.5, 0.35))] = True         # in the layer above the 0.3 m body
    m.predicted[idx((1.1, 1.1, 1.5))] = True          # above the body: not counted
    m.log_odds[idx((3.1, 3.1, 0.1))] = 1.0            # far away
    assert m.obstacles_near((1.0, 1.0, 0.0), 0.6, 0.3) == (1, 1)
    assert m.obstacles_near((1.0, 1.0, 0.0), 0.3, 0.3) == (1, 0)
    assert m.obstacles_near((1.0, 1.0, 1.3), 0.3, 0.3) == (0, 1)
    assert m.obstacles_near((1.0, 1.0, 0.2), 0.6, 0.3) == (0, 2)   # body from 0.2 to 0.5 m
    m.observed[idx((1.5, 1.1, 0.15))] = True          # observed wins over the prediction
    assert m.obstacles_near((1.0, 1.0, 0.0), 0.6, 0.3) == (1, 0)


@pytest.mark.parametrize("policy", ["window", "replace", "accumulate"])
def test_persistent_predictions_need_consecutive_cycles(policy):
    lab = np.zeros(NAV_GRID.dims, np.uint8)
    lab[10, 64, 3] = 13                              # world (2.1, 0.1, 0.6) at pose 0
    empty = np.zeros_like(lab)
    pose = (0.0, 0.0, 0.0, 0.0)
    m = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy=policy))
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 0          # once: not yet
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 1          # twice in a row
    (i, j, k), = np.argwhere(m.predicted)
    assert (i, j, k) == (60, 50, 3)
    gone = m.insert_prediction(empty, NAV_GRID, pose, persistence=2)
    assert gone == (1 if policy == "accumulate" else 0)
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == gone        # the streak restarts
    one = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy=policy))
    assert one.insert_prediction(lab, NAV_GRID, pose) == 1                          # default: at once


def test_kept_classes_stay_until_observed_and_others_follow_the_window():
    lab = np.zeros(NAV_GRID.dims, np.uint8)
    lab[10, 64, 3] = 13                     # building: world (2.1, 0.1, 0.6) at pose 0 -> voxel (60, 50, 3)
    lab[10, 70, 3] = 15                     # vegetation: world (2.1, 1.3, 0.6) -> voxel (60, 56, 3)
    empty = np.zeros_like(lab)
    pose = (0.0, 0.0, 0.0, 0.0)
    m = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_keep_classes=("building",)))
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 0    # persistence still applies
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 2
    assert m.insert_prediction(empty, NAV_GRID, pose, persistence=2) == 1  # the window dropped the bush
    assert np.argwhere(m.predicted).tolist() == [[60, 50, 3]]
    assert m.planner_grid()[0][60, 50, 3] == OCCUPIED
    # a scan that sees through it wins, as over any prediction
    m.update(_scan(np.array([[9.0, 0.1, 0.0]]), pose_matrix(-5.0, 0.0, 0.6, 0.0)))   # a ray at z = 0.6
    assert m.observed[60, 50, 3] and m.planner_grid()[0][60, 50, 3] == FREE
    # the robot's and the goal's columns are cleared of it too
    k = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_keep_classes=("building",)))
    k.insert_prediction(lab, NAV_GRID, pose)
    k.clear_predicted_near((2.1, 0.1), 0.5)
    assert k.insert_prediction(empty, NAV_GRID, pose) == 0
    # off (the default): the window replaces both
    w = VoxelMap((-10, -10, 10, 10))
    w.insert_prediction(lab, NAV_GRID, pose)
    assert w.insert_prediction(empty, NAV_GRID, pose) == 0
    with pytest.raises(ConfigError, match="prediction_keep_classes"):
        MapConfig(prediction_keep_classes=("road",))


@pytest.mark.parametrize("policy", ["window", "replace"])
def test_held_predictions_leave_only_after_h_cycles_without_them(policy):
    lab = np.zeros(NAV_GRID.dims, np.uint8)
    lab[10, 64, 3] = 13                              # world (2.1, 0.1, 0.6) at pose 0
    empty = np.zeros_like(lab)
    pose = (0.0, 0.0, 0.0, 0.0)
    m = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy=policy, prediction_hold_cycles=3))
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 0     # entering: persistence as before
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 1
    assert m.insert_prediction(empty, NAV_GRID, pose, persistence=2) == 1   # missed once: held
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 1     # marked again: stays, though
    assert m.insert_prediction(empty, NAV_GRID, pose, persistence=2) == 1   # its streak restarted
    assert m.insert_prediction(empty, NAV_GRID, pose, persistence=2) == 1   # missed twice in a row: held
    assert m.insert_prediction(empty, NAV_GRID, pose, persistence=2) == 0   # the third time: gone
    assert m.insert_prediction(lab, NAV_GRID, pose, persistence=2) == 0     # and it must enter anew
    # 1 (the default) is the layer as before: gone at the first miss
    d = VoxelMap((-10, -10, 10, 10), MapConfig(prediction_policy=policy))
    d.insert_prediction(lab, NAV_GRID, pose)
    assert d.insert_prediction(empty, NAV_GRID, pose) == 0
    with pytest.raises(ConfigError, match="prediction_hold_cycles"):
        MapConfig(prediction_hold_cycles=0)
