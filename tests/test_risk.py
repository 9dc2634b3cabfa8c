"""Likely obstacles: a price on driving past them (planners.risk), the map's likely layer, and a
trial that goes round a likely wall only when it is priced."""
import numpy as np
import pytest

from occnav.errors import ConfigError
from occnav.grid import GridSpec, pose_matrix, transform_points
from occnav.mapping import MapConfig, VoxelMap
from occnav.perception import Completion, PerceptionModule
from occnav.trial import TrialConfig, run_trial
from occnav.trial.perceiving import likely
from occrwkv.data.labels import CLASS_ID
from planners import FREE, ModeCosts, PlanRequest, drive_risk_field, path_risk
from planners.api import PlannerError

COSTS = ModeCosts(drive_j_per_m=20.0, fly_j_per_m=180.0, climb_j_per_m=200.0, takeoff_j=500.0, landing_j=250.0)


def test_the_field_prices_the_columns_a_driving_body_would_touch():
    p = np.zeros((11, 11, 8), np.float32)
    p[5, 5, 1] = 0.5          # in the body's layers (ground z 0, origin z -0.1, height 0.3)
    p[0, 0, 6] = 0.9          # far above the body: no price
    f = drive_risk_field(p, origin_z=-0.1, voxel_m=0.2, reach_m=0.45, height_m=0.3, weight_j_per_m=100.0)
    assert f[5, 5] == pytest.approx(50.0) and f[5, 7] == pytest.approx(50.0) and f[6, 6] == pytest.approx(50.0)
    assert f[5, 8] == 0 and f[7, 7] == 0 and f[0, 0] == 0     # beyond the reach (0.6 m, 0.57 m) and above


def test_path_risk_integrates_the_field_over_driving_only():
    field = np.zeros((10, 10), np.float32)
    field[5, :] = 10.0                                        # a 0.2 m band across x = 1.0 .. 1.2
    drive = np.array([[0.1, 1.0, 0.0], [1.9, 1.0, 0.0]])
    assert path_risk(drive, field, (0.0, 0.0, 0.0), 0.2) == pytest.approx(10.0 * 0.2, rel=0.06)
    along = np.array([[1.1, 0.1, 0.0], [1.1, 1.9, 0.0]])     # 1.8 m beside (inside) the band
    assert path_risk(along, field, (0.0, 0.0, 0.0), 0.2) == pytest.approx(10.0 * 1.8)
    hop = np.array([[0.1, 1.0, 0.0], [0.5, 1.0, 1.0], [1.5, 1.0, 1.0], [1.9, 1.0, 0.0]])
    assert path_risk(hop, field, (0.0, 0.0, 0.0), 0.2) == 0.0   # flown over: the band cannot cut it
    assert path_risk(drive, None, (0.0, 0.0, 0.0), 0.2) == 0.0


def test_a_risk_field_of_the_wrong_shape_is_refused_naming_the_field():
    grid = np.full((10, 10, 8), FREE, np.int8)
    with pytest.raises(PlannerError, match="drive_risk_j_per_m"):
        PlanRequest(grid=grid, origin=(0, 0, -0.1), voxel_m=0.2, start=(0.3, 0.3, 0), goal=(1.5, 1.5, 0),
                    costs=COSTS, drive_risk_j_per_m=np.zeros((9, 10)))


def test_the_likely_layer_keeps_a_voxel_until_it_is_observed_and_never_covers_observed_ones():
    vm = VoxelMap((0.0, -3.2, 12.8, 3.2), MapConfig())
    grid = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 3.1)), voxel_m=0.2)
    p = np.zeros(grid.dims, np.float32)
    p[10, 16, 2] = 0.45
    vm.insert_likely(p, grid, (0.0, 0.0, 0.0, 0.0), persistence=2)
    assert not vm.likely.any()                                # once is not enough with persistence 2
    vm.insert_likely(p, grid, (0.0, 0.0, 0.0, 0.0), persistence=2)
    (i, j, k), = np.argwhere(vm.likely > 0)
    assert vm.likely[i, j, k] == pytest.approx(0.45)
    vm.insert_likely(np.zeros(grid.dims, np.float32), grid, (0.0, 0.0, 0.0, 0.0), persistence=2)
    assert vm.likely[i, j, k] == pytest.approx(0.45)          # the next window's silence takes nothing back
    vm.observed[i, j, k] = True
    assert not vm.likely_obstacles().any()                    # what the scans saw decides
    vm.observed[i, j, k] = False
    vm.clear_predicted_near(((i + 0.5) * 0.2, -3.2 + (j + 0.5) * 0.2), 0.5)
    assert not vm.likely.any()                                # the robot's and the goal's columns


def test_likely_keeps_p_between_the_floor_and_the_gate():
    probs = np.zeros((20, 3, 1, 1), np.float32)
    b = CLASS_ID["building"]
    for n, p in enumerate((0.3, 0.5, 0.8)):
        probs[0, n], probs[b, n] = 1 - p, p
    out = likely(Completion(labels=np.zeros((3, 1, 1), np.uint8), probs=probs), 0.4, 0.7)
    assert out[:, 0, 0] == pytest.approx([0.0, 0.5, 0.0])
    assert likely(Completion(labels=np.zeros((3, 1, 1), np.uint8), probs=None), 0.4, 0.7) is None


@pytest.mark.parametrize("fields, bad", [
    ({"prediction_risk_min_confidence": 1.2, "prediction_risk_j_per_m": 100.0}, "trial.prediction_risk_min_confidence"),
    ({"prediction_risk_min_confidence": 0.4}, "trial.prediction_risk_j_per_m"),
    ({"prediction_risk_j_per_m": -1.0}, "trial.prediction_risk_j_per_m")])
def test_bad_risk_settings_are_one_line_errors_naming_the_field(fields, bad):
    with pytest.raises(ConfigError, match=bad):
        TrialConfig.from_dict(fields, "x.yaml")


WORLD = """name: likely-band
bounds: [-4, -5, 4, 5]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects: []
"""
# observed_wins off: the band is in space the scans see free (behind occluders a network's likely
# voxels are unobserved; this world has none)
TINY = TrialConfig(lidar_h_res=120, lidar_rate_hz=5.0, time_limit_s=40.0, planner_iterations=200,
                   map=MapConfig(observed_wins=False))


class LikelyBand(PerceptionModule):
    """p(obstacle) 0.55 for a band across the direct route at world x = 0.5, 1 m high: above a
    floor of 0.4, below the module's gate of 0.7. Nothing is ever there."""

    name = "likely-band"
    grid = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 3.1)), voxel_m=0.2)
    uses_input = False
    confidence_threshold = 0.7
    with_probs = True

    def __init__(self, half_width_m: float = 1.6):
        self.half_width_m = half_width_m

    def complete(self, scan, local_occupancy, points_grid, pose):
        idx = np.indices(self.grid.dims).reshape(3, -1).T
        world = transform_points(pose_matrix(*pose), self.grid.origin + (idx + 0.5) * self.grid.voxel_m)
        band = (np.abs(world[:, 0] - 0.5) < 0.2) & (np.abs(world[:, 1]) < self.half_width_m) & (world[:, 2] < 1.0)
        probs = np.zeros((20,) + self.grid.dims, np.float32)
        probs[0].reshape(-1)[:] = 1.0
        probs[0].reshape(-1)[band] = 0.45
        probs[CLASS_ID["building"]].reshape(-1)[band] = 0.55
        return Completion(labels=np.zeros(self.grid.dims, np.uint8), probs=probs)


def _run(tmp_path, world, weight, half_width_m=1.6):
    path = tmp_path / "band.yaml"
    path.write_text(world)
    cfg = TINY if weight is None else TrialConfig(**{**TINY.__dict__, "prediction_risk_min_confidence": 0.4,
                                                     "prediction_risk_j_per_m": weight})
    return run_trial(str(path), LikelyBand(half_width_m), 0, cfg), run_trial(str(path), "none", 0, TINY)


KEYS = ("status", "movement_time_s", "energy_j", "replans", "path_length_m", "takeoffs")


def test_the_price_never_chooses_between_two_drives(tmp_path):
    off, none = _run(tmp_path, WORLD, None)
    assert {k: off[k] for k in KEYS} == {k: none[k] for k in KEYS}      # off: as without the module
    assert off["cautious_plans"] == 0 and off["prediction_risk_min_confidence"] is None
    # the band can be driven round: however high its price, the robot drives through it as before
    row, _ = _run(tmp_path, WORLD, 5000.0)
    assert {k: row[k] for k in KEYS} == {k: none[k] for k in KEYS}
    assert row["cautious_plans"] == 0 and row["prediction_risk_min_confidence"] == 0.4


def test_a_likely_wall_across_the_world_is_hopped_when_its_price_beats_the_hop(tmp_path):
    narrow = WORLD.replace("bounds: [-4, -5, 4, 5]", "bounds: [-4, -3, 4, 3]")   # no way round the band
    cheap, none = _run(tmp_path, narrow, 10.0, 3.2)
    assert cheap["takeoffs"] == 0 and cheap["cautious_plans"] == 0       # 10 J/m: driving through is cheaper
    assert {k: cheap[k] for k in KEYS} == {k: none[k] for k in KEYS}
    dear, _ = _run(tmp_path, narrow, 5000.0, 3.2)
    assert dear["status"] == "success" and dear["takeoffs"] >= 1 and dear["cautious_plans"] >= 1
    assert dear["fallback_plans"] == 0


def test_a_hop_alternative_counts_as_a_shortcut_only_if_it_takes_off_nearer_the_goal():
    from occnav.robot import load_robot_config
    from occnav.trial.replanning import Replanner
    from planners import PlanResult
    rep = Replanner(TINY, load_robot_config(TINY.robot), VoxelMap((-4.0, -5.0, 4.0, 5.0), MapConfig()), (3.0, 0.0, 0.0), 0)

    def hop(*xy_lift):   # drive to the take-off point, climb, fly 1 m on towards +x, land
        (x, y) = xy_lift
        w = np.array([[-1.0, 0.0, 0.0], [x, y, 0.0], [x + 0.5, y, 1.0], [x + 1.0, y, 0.0]])
        return PlanResult(success=True, waypoints=w, times_s=np.arange(4.0), modes=["drive", "takeoff", "fly"])

    assert rep._hops_ahead(hop(0.0, 0.0), (-1.0, 0.0, 0.0))       # 3 m from the goal, the robot 4 m
    assert rep._hops_ahead(hop(-1.0, 0.0), (-1.0, 0.0, 0.0))      # from where it stands
    assert rep._hops_ahead(hop(-1.3, 0.0), (-1.0, 0.0, 0.0))      # backing off 0.3 m first (reach 0.6 m)
    assert not rep._hops_ahead(hop(-2.5, 0.0), (-1.0, 0.0, 0.0))  # back past the robot first
    assert not rep._hops_ahead(hop(-1.0, 3.0), (-1.0, 0.0, 0.0))  # sideways: 5 m from the goal


def test_hop_ahead_keeps_the_hop_over_a_likely_wall_ahead(tmp_path):
    narrow = WORLD.replace("bounds: [-4, -5, 4, 5]", "bounds: [-4, -3, 4, 3]")
    path = tmp_path / "band.yaml"
    path.write_text(narrow)
    cfg = TrialConfig(**{**TINY.__dict__, "prediction_risk_min_confidence": 0.4, "prediction_risk_j_per_m": 5000.0,
                         "prediction_risk_hop_ahead": True})
    row = run_trial(str(path), LikelyBand(3.2), 0, cfg)
    assert row["status"] == "success" and row["takeoffs"] >= 1 and row["cautious_plans"] >= 1
    assert row["prediction_risk_hop_ahead"] is True
