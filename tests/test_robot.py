import math
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from occnav.errors import ConfigError
from occnav.robot import Controller, EnergyModel, Robot, RobotConfig, load_robot_config
from occnav.world.build import build_world
from occnav.world.spec import ObjectSpec, WorldSpec
from planners import ModeCosts, ModeLimits


def path(waypoints, times, modes):
    return SimpleNamespace(waypoints=np.asarray(waypoints, float), times_s=np.asarray(times, float), modes=list(modes))


@pytest.fixture
def scene():
    cid = p.connect(p.DIRECT)
    spec = WorldSpec(name="t", bounds=(-10, -10, 10, 10), start=(-8, 0), goal=(8, 0), objects=(
        ObjectSpec("box", "building", (3.0, 0.0, 0.5), size=(0.2, 4.0, 1.0)),))
    built = build_world(spec, cid)
    robot = Robot(cid, load_robot_config(), dt_s=0.05, ground_ids=(built.ground_id,))
    yield robot, built
    p.disconnect(cid)


def closed_form(cfg: RobotConfig):
    """Hover and driving power written out independently of EnergyModel."""
    e, g = cfg.energy, cfg.energy.gravity_mps2
    w = cfg.mass_kg * g
    hover = e.electronics_w + w ** 1.5 / math.sqrt(2 * e.air_density_kgpm3 * e.rotor_disk_area_m2) / e.figure_of_merit / e.motor_efficiency

    def drive(v):
        return e.electronics_w + (e.rolling_coeff * w * v + 0.5 * e.air_density_kgpm3 * e.drive_cda_m2 * v ** 3) / e.drive_efficiency
    return hover, drive


def test_default_yaml_is_the_documented_2kg_robot():
    cfg = load_robot_config()
    assert cfg == RobotConfig()
    assert cfg.mass_kg == 2.0 and cfg.radius_m * 2 == pytest.approx(0.6)


def test_yaml_errors_name_file_and_field(tmp_path):
    f = tmp_path / "r.yaml"
    f.write_text("mass_kg: 2\nwings: 3\n")
    with pytest.raises(ConfigError, match=r"r\.yaml: wings: unknown key"):
        RobotConfig.from_yaml(f)
    f.write_text("energy:\n  figure_of_merit: -0.6\n")
    with pytest.raises(ConfigError, match=r"r\.yaml: energy\.figure_of_merit"):
        RobotConfig.from_yaml(f)
    f.write_text("mass_kg: [2\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        RobotConfig.from_yaml(f)


def test_flying_costs_more_than_ten_times_driving_per_second():
    e = EnergyModel(RobotConfig())
    cfg = e.config
    assert e.hover_power_w() / e.drive_power_w(cfg.drive_speed_mps) >= 10
    assert e.fly_power_w(cfg.fly_speed_mps) / e.drive_power_w(cfg.drive_speed_mps) >= 10
    assert 200 < e.hover_power_w() < 320  # ~130 W/kg for a 2 kg quadrotor (reference notes section 4)
    assert e.fly_power_w(0, 0.8) > e.hover_power_w() == e.fly_power_w(0, -0.8)  # no credit descending


def test_planner_exports_match_the_energy_model():
    cfg = RobotConfig()
    e = EnergyModel(cfg)
    costs, limits = cfg.planner_costs(), cfg.planner_limits()
    assert isinstance(costs, ModeCosts) and isinstance(limits, ModeLimits)
    assert costs.drive_j_per_m == pytest.approx(e.drive_power_w(1.0) / 1.0)
    assert costs.fly_j_per_m == pytest.approx(e.fly_power_w(1.5) / 1.5)
    # a vertical climb of 1 m at the climb rate costs fly + climb per metre
    assert costs.fly_j_per_m + costs.climb_j_per_m == pytest.approx(e.fly_power_w(0, 0.8) / 0.8)
    assert costs.takeoff_j == pytest.approx(2.0 * e.induced_power_w())
    assert limits.fly_speed_mps == cfg.fly_speed_mps and limits.climb_rate_mps == cfg.climb_rate_mps


def test_ten_seconds_of_hovering_and_of_driving_match_the_closed_form():
    cfg = RobotConfig()
    hover, drive = closed_form(cfg)
    c = Controller(cfg, dt_s=0.05)
    c.reset((0, 0, 1.5), mode="fly")
    c.set_path(path([[0, 0, 1.5], [0, 0, 1.5]], [0, 10], ["fly"]))
    for _ in range(200):
        c.step()
    assert c.state.energy_j["fly"] == pytest.approx(10 * hover, rel=1e-9)
    assert c.state.total_energy_j == pytest.approx(10 * hover, rel=1e-9)
    np.testing.assert_allclose(c.state.position, [0, 0, 1.5])

    c.reset((0, 0, 0), yaw=0.0, velocity=(0.8, 0, 0))
    c.set_path(path([[0, 0, 0], [16, 0, 0]], [0, 20], ["drive"]))  # 10 s of its 20 s: no braking
    for _ in range(200):
        c.step()
    assert c.state.energy_j["drive"] == pytest.approx(10 * drive(0.8), rel=1e-9)
    assert c.state.time_s == pytest.approx(10.0)
    assert c.state.distance_m["drive"] == pytest.approx(8.0)
    assert 10 * hover / (10 * drive(0.8)) > 10


def test_robot_tracks_a_straight_path_within_limits(scene):
    robot, _ = scene
    robot.reset((-8, -3, 0), yaw=0.0)
    cfg = robot.config
    speeds, pos = [], []
    robot.set_path(path([[-8, -3, 0], [-2, -3, 0]], [0, 7.5], ["drive"]))  # 0.8 m/s
    for _ in range(int(9.0 / robot.dt_s)):
        s = robot.step()
        speeds.append(np.linalg.norm(s.velocity))
        pos.append(s.position.copy())
    pos = np.array(pos)
    assert np.max(speeds) <= cfg.drive_speed_mps + 1e-9
    assert np.max(np.abs(np.diff(speeds))) <= cfg.drive_accel_mps2 * robot.dt_s + 1e-9
    assert np.max(np.abs(pos[:, 1] + 3)) < 1e-9 and np.all(pos[:, 2] == 0)
    # after the start-up lag the robot is within 0.3 m of the reference; it ends on the goal
    t = (np.arange(len(pos)) + 1) * robot.dt_s
    ref = np.clip(-8 + 0.8 * t, -8, -2)
    assert np.max(np.abs(pos[t > 2.0, 0] - ref[t > 2.0])) < 0.3
    assert abs(pos[-1, 0] + 2) < 0.02
    assert not robot.state.collided and robot.state.energy_j["idle"] > 0


def test_driving_into_a_wall_is_a_collision(scene):
    robot, built = scene
    robot.reset((0, 0, 0), yaw=0.0)
    s = robot.follow(path([[0, 0, 0], [6, 0, 0]], [0, 6], ["drive"]))
    assert s.collided and s.collision_ids == [built.object_ids[0]]
    # stopped at first contact: the front of the body has just reached the wall face (x = 2.9)
    assert 2.9 - 0.3 < s.position[0] < 2.9 - 0.3 + 0.06


def test_flying_over_the_wall_is_not_a_collision_and_books_each_mode(scene):
    robot, _ = scene
    robot.reset((0, 0, 0), yaw=0.0)
    wp = [[0, 0, 0], [0, 0, 1.5], [6, 0, 1.5], [6, 0, 0], [7, 0, 0]]
    s = robot.follow(path(wp, [0, 2.5, 7.5, 10, 12], ["takeoff", "fly", "land", "drive"]), duration_s=14)
    assert not s.collided, s.collision_ids
    assert s.mode == "drive" and abs(s.position[0] - 7) < 0.05 and s.position[2] == 0
    e = EnergyModel(robot.config)
    assert s.energy_j["takeoff"] > e.takeoff_j and s.energy_j["land"] > e.landing_j
    assert s.energy_j["fly"] > 4 * e.hover_power_w()
    assert max(s.time_by_mode_s.values()) < 14 and sum(s.time_by_mode_s.values()) == pytest.approx(14)
    assert s.energy_j["drive"] < 0.05 * s.total_energy_j


def test_climb_rate_limits_a_takeoff(scene):
    robot, _ = scene
    robot.reset((-5, 0, 0))
    robot.set_path(path([[-5, 0, 0], [-5, 0, 3]], [0, 1.0], ["takeoff"]))  # asks for 3 m/s
    zs = [robot.step().position[2] for _ in range(20)]
    assert np.max(np.diff(zs)) <= robot.config.climb_rate_mps * robot.dt_s + 1e-9
    assert zs[-1] == pytest.approx(0.8 * 1.0 - 0.8 ** 2 / (2 * 1.5), abs=0.1)  # accel then cruise


def test_the_shipped_body_is_the_configured_cylinder(scene):
    robot, _ = scene
    robot.reset((1, 2, 0), yaw=0.0)
    lo, hi = (np.array(v) for v in p.getAABB(robot.body_id, physicsClientId=robot.client_id))
    np.testing.assert_allclose((hi - lo)[:2], 0.6, atol=0.1)
    assert lo[2] == pytest.approx(0.0, abs=0.05) and hi[2] == pytest.approx(0.3, abs=0.05)


def test_a_path_behind_the_robot_is_followed_by_turning_in_place_first():
    # wall-pillars:101 regression: a replan that reverses the direction of travel; with forward
    # speed ~ cos(heading error) the robot set off at 60-90 degrees of error and swept 0.2 m
    # sideways off the path while still turning (into a pillar the planner had cleared)
    c = Controller(load_robot_config(), dt_s=0.05)
    c.reset(position=(0.0, 0.0, 0.0), yaw=0.0)
    c.set_path(path([[0, 0, 0], [-4.0, 0, 0]], [0.0, 4.0], ["drive"]))
    ys, yaws = [], []
    for _ in range(160):
        s = c.step()
        ys.append(s.position[1])
        yaws.append(s.yaw)
    assert abs(abs(yaws[-1]) - math.pi) < 0.05          # it did turn around
    assert np.max(np.abs(ys)) < 0.1                      # old controller: ~0.2 m
    assert abs(c.state.position[0] + 4.0) < 0.1


def test_a_small_correction_behind_is_backed_up_not_turned_around():
    c = Controller(load_robot_config(), dt_s=0.05)
    c.reset(position=(0.0, 0.0, 0.0), yaw=0.0)
    c.set_path(path([[0, 0, 0], [-0.6, 0, 0]], [0.0, 2.5], ["drive"]))
    v_min = 0.0
    for _ in range(90):
        s = c.step()
        v_min = min(v_min, s.velocity[0])
    assert v_min < -0.25
    assert abs(s.yaw) < 1e-9 and abs(s.position[0] + 0.6) < 0.02    # backed up, never turned


def test_a_corner_at_speed_is_turned_while_slowing_not_overshot():
    # session 7 tried braking straight for every command > 45 deg off the heading: on
    # wall-pillars:101 it carried the robot ~1 m past a 65 deg corner into a pole
    c = Controller(load_robot_config(), dt_s=0.05)
    c.reset(position=(0.0, 0.0, 0.0), yaw=0.0)
    c.set_path(path([[0, 0, 0], [10.0, 0, 0]], [0.0, 10.0], ["drive"]))
    for _ in range(40):
        c.step()
    p0 = c.state.position.copy()
    d = np.array([math.cos(math.radians(65)), math.sin(math.radians(65)), 0.0])
    c.set_path(path([p0, p0 + 4.0 * d], [0.0, 4.0], ["drive"]))
    s = c.step()
    assert s.yaw > 0.05                                  # turning from the first step
    off = []
    for _ in range(60):
        q = c.step().position - p0
        off.append(abs(d[0] * q[1] - d[1] * q[0]))
    assert max(off) < 0.35                               # braking straight first: 0.44 m


def _polyline_distance(q, wp):
    """Horizontal distance from point q to the polyline through wp."""
    best = math.inf
    for a, b in zip(wp[:-1], wp[1:]):
        ab, aq = (b - a)[:2], (q - a)[:2]
        u = min(max(float(aq @ ab) / float(ab @ ab), 0.0), 1.0)
        best = min(best, float(np.linalg.norm(aq - u * ab)))
    return best


def _reversal_then_corner(max_lag_m):
    """The robot faces +x; the path goes back 1 m, then 3 m to the left, timed by the planner
    (at rest at the corner) as if the robot could reverse at once: it needs ~2 s to turn in
    place (wall-pillars:1300028 after a braking stop)."""
    from planners.postprocess import time_parametrize

    cfg = load_robot_config()
    c = Controller(cfg, dt_s=0.05, max_lag_m=max_lag_m)
    c.reset(position=(0.0, 0.0, 0.0), yaw=0.0)
    wp = np.array([[0.0, 0, 0], [-1.0, 0, 0], [-1.0, 3.0, 0]])
    w, ts, modes, _ = time_parametrize(wp, ["drive", "drive"], cfg.planner_limits())
    c.set_path(path(w, ts, modes))
    off, elapsed = [], []
    for _ in range(200):
        s = c.step()
        off.append(_polyline_distance(s.position, wp))
        elapsed.append(c.path_elapsed_s)
    return c, np.array(off), np.array(elapsed)


def test_a_lagging_robot_is_waited_for_instead_of_cutting_across_to_its_reference():
    c_old, off_old, t_old = _reversal_then_corner(None)
    c_new, off_new, t_new = _reversal_then_corner(0.2)
    assert off_old.max() > 0.25             # ran after the reference across the corner (0.30 m)
    assert off_new.max() < 0.13             # half the lag bound (0.1 m) and the stop's own error
    np.testing.assert_allclose(c_new.state.position[:2], [-1.0, 3.0], atol=0.05)
    assert c_new.path_done
    np.testing.assert_allclose(t_old, 0.05 * np.arange(1, 201))   # no waits: the clock is sim time
    assert t_new[40] < 1.0                   # the clock waited while the robot turned around


def test_a_clock_that_never_waits_gives_the_same_trajectory_bit_for_bit():
    runs = []
    for lag in (None, 1e6):
        c = Controller(load_robot_config(), dt_s=0.05, max_lag_m=lag)
        c.reset(position=(0.0, 0.0, 0.0), yaw=0.3)
        c.set_path(path([[0, 0, 0], [2.0, 1.0, 0], [2.0, 1.0, 1.0], [4.0, 1.0, 1.0]], [0.0, 3.0, 5.0, 7.0],
                        ["drive", "takeoff", "fly"]))
        runs.append(np.array([np.r_[c.step().position, c.state.yaw, c.state.total_energy_j] for _ in range(180)]))
    assert np.array_equal(runs[0], runs[1])
