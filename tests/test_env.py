import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import occnav  # noqa: F401  (registers the env id)
from occnav.env import AerialGroundNavEnv
from occnav.world.spec import ObjectSpec, WorldSpec

WALL = WorldSpec(name="wall", bounds=(-6, -6, 6, 6), start=(-4.0, 0.0), goal=(4.0, 0.0), objects=(
    ObjectSpec("box", "building", (0.0, 0.0, 0.5), size=(0.2, 12.0, 1.0)),))


def test_env_checker_passes():
    env = gymnasium.make("occnav/AerialGroundNav-v0", world=WALL)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_reset_with_a_seed_is_deterministic_in_a_generated_world():
    with pytest.warns(DeprecationWarning):  # the bare-family form, kept for old callers
        env = AerialGroundNavEnv(world="wall-pillars")
    a, _ = env.reset(seed=7)
    spec_a = env.spec_world
    env.reset(seed=8)
    assert env.spec_world != spec_a
    b, _ = env.reset(seed=7)
    assert env.spec_world == spec_a
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert a["occupancy"].sum() > 50
    # the goal (8, 0) seen from the start (-8, 0) facing it: 16 m straight ahead
    np.testing.assert_allclose(a["goal"], [16.0, 0.0, 0.0], atol=1e-5)
    env.close()


def test_driving_into_the_wall_terminates_with_a_collision_and_flying_over_reaches_the_goal():
    env = AerialGroundNavEnv(world=WALL, max_time_s=40.0)
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(np.array([1, 0, 0, 0, -1], np.float32))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and info["collision"] and r < -5
    assert 3.0 < info["time_s"] < 5.0  # 4 m minus the body radius at <= 1 m/s

    env.reset(seed=0)
    info = None
    for _ in range(400):  # climb to ~1.5 m, cross, and descend once past the wall
        x = env.robot.state.position[0]
        z = env.robot.state.position[2]
        fly = 1.0 if x < 1.0 else -1.0
        up = 1.0 if z < 1.5 else 0.0
        fwd = 1.0 if z > 1.2 or x > 1.0 else 0.0
        obs, r, term, trunc, info = env.step(np.array([fwd, 0, up, 0, fly], np.float32))
        if term or trunc:
            break
    assert term and not info["collision"]
    assert info["distance_to_goal_m"] < 0.5
    e = info["energy_by_mode_j"]
    assert e["takeoff"] == pytest.approx(env.robot.controller.energy.takeoff_j)
    assert e["fly"] > 10 * 275.0 * 0.5  # several seconds of ~275 W flight
    env.close()


def test_truncated_at_the_time_limit():
    env = AerialGroundNavEnv(world=WALL, max_time_s=1.0)
    env.reset(seed=0)
    for i in range(10):
        _, _, term, trunc, info = env.step(np.zeros(5, np.float32))
    assert trunc and not term and info["time_s"] == pytest.approx(1.0)
    assert info["energy_j"] == pytest.approx(1.0 * 18.0)  # idle: electronics only
    env.close()
