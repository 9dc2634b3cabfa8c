"""The landing guard: a descent keeps clear of unknown voxels beside occupied ones."""
from __future__ import annotations

import numpy as np
import pytest

from planners import InflatedGrid, plan
from planners.api import FREE, OCCUPIED, UNKNOWN, PlannerError
from planners.grid import landing_blocked
from tests.test_planner import cells, empty, request, wall_x

V = 0.2


def test_unknown_voxels_within_the_guard_of_an_occupied_one_are_blocked():
    g = np.full((9, 9, 9), UNKNOWN, np.int8)
    g[4, 4, 4] = OCCUPIED
    g[4, 4, 6] = FREE                       # observed free: never guarded
    b = landing_blocked(g, V, 0.4)
    assert b[4, 4, 4]
    assert b[6, 4, 4] and b[4, 2, 4] and b[5, 5, 4] and b[5, 5, 5]   # 0.4, 0.4, 0.28, 0.35 m away
    assert not b[6, 5, 4]                   # 0.45 m: beyond the guard
    assert not b[4, 4, 6]
    assert b.sum() == 33 - 1                # the 33-voxel ball, less the free voxel in it
    assert not landing_blocked(g, V, 0.1)[5, 4, 4]     # less than a voxel: the occupied voxel only
    seeds = np.zeros(g.shape, bool)           # grown from other voxels only (the observed ones)
    assert landing_blocked(g, V, 0.4, seeds=seeds).sum() == 1
    pes = landing_blocked(g, V, 0.4, "pessimistic")
    assert pes.sum() == g.size - 1          # pessimistic: every unknown voxel already blocked


def _hidden_side_wall() -> np.ndarray:
    """A 1 m wall across the map whose far side the scans never reached (unknown behind it)."""
    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.2, 6.0), :, cells(-0.1, 1.3, -0.1)] = UNKNOWN
    return g


def _landings(r) -> list[tuple[np.ndarray, np.ndarray]]:
    w = r.waypoints
    air = w[:, 2] > 0.02
    return [(w[k], w[k + 1]) for k in range(len(w) - 1) if air[k] and not air[k + 1]]


def test_a_guarded_landing_flies_on_past_the_unknown_beside_the_wall():
    g = _hidden_side_wall()
    plain = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4)
    guarded = plan(req)
    assert plain.success and guarded.success, (plain.message, guarded.message)
    landing_map = InflatedGrid.for_landings(req)
    (pa, pb), = _landings(plain)
    (ga, gb), = _landings(guarded)
    # unguarded, the planner lands as close to the wall as the optimistic map allows: into the
    # unknown voxels beside it; guarded, every descent is clear on the landing map
    assert not landing_map.segment_valid(pa, pb)
    assert landing_map.segment_valid(ga, gb)
    # the guard keeps 0.4 m of unknown beside the wall's voxels (centres 5.1 .. 5.5) clear
    assert gb[0] >= 5.5 + 0.3 + V - 1e-6 > pb[0]
    assert InflatedGrid.from_request(req).path_valid(guarded.waypoints).all()
    assert guarded.energy_j >= plain.energy_j


def test_a_landing_beside_a_hidden_side_moves_to_the_nearest_clear_point_not_along_the_wall():
    """The path lands behind the wall and then drives along it, inside the guarded strip: the
    landing moves off the wall to a clear point close by, not to the far end of the stretch."""
    from planners.postprocess import guard_landings
    from tests.test_planner import COSTS

    g = _hidden_side_wall()
    req = request(g, (1.0, 5.0, 0.0), (5.65, 9.0, 0.0), landing_guard_m=0.4)
    grid, landing_map = InflatedGrid.from_request(req), InflatedGrid.for_landings(req)
    w = np.array([(1.0, 5.0, 0.0), (4.5, 5.0, 0.0), (4.5, 5.0, 1.1), (5.65, 5.0, 1.1), (5.65, 5.0, 0.0),
                  (5.65, 9.0, 0.0)])
    assert grid.path_valid(w).all() and not landing_map.segment_valid(w[3], w[4])
    out = guard_landings(w, grid, landing_map, COSTS)
    assert grid.path_valid(out).all()
    air = out[:, 2] > 0.02
    k = int(np.flatnonzero(air[:-1] & ~air[1:])[0])      # the one landing: out[k] -> out[k + 1]
    assert landing_map.segment_valid(out[k], out[k + 1])
    assert np.allclose(out[k, :2], out[k + 1, :2])        # a vertical descent
    assert np.linalg.norm(out[k + 1, :2] - (5.65, 5.0)) <= 0.6    # the nearest ring with a clear column
    assert np.allclose(out[-1], w[-1])


def test_the_guard_leaves_a_fully_observed_landing_alone():
    g = wall_x(empty(), 5.0, 1.0)           # nothing unknown: nothing to guard against
    a = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0)))
    b = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4))
    assert np.array_equal(a.waypoints, b.waypoints) and a.energy_j == b.energy_j


def test_a_bad_guard_distance_is_refused_naming_the_field():
    with pytest.raises(PlannerError, match="landing_guard_m"):
        request(empty(), (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.0)


def test_the_trial_setting_is_checked_and_enters_the_key():
    from occnav.bench import config_hash
    from occnav.errors import ConfigError
    from occnav.trial import TrialConfig

    with pytest.raises(ConfigError, match="trial.landing_guard_m"):
        TrialConfig(landing_guard_m=-1.0)
    off, on = TrialConfig(landing_guard_m=None), TrialConfig(landing_guard_m=0.4)
    assert config_hash(off, None, None) != config_hash(on, None, None)


def _unseen_strip_behind_wall() -> np.ndarray:
    """The 1 m wall, with 2 m of unknown behind it: more than the guard reaches from the wall,
    so a box hiding there under the blind cone would leave the guard nothing to grow from."""
    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.2, 7.2), :, cells(-0.1, 1.5, -0.1)] = UNKNOWN
    return g


def test_an_observed_landing_descends_through_space_the_scans_saw_free():
    g = _unseen_strip_behind_wall()
    kw = dict(landing_guard_m=0.4)
    guarded = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), **kw))
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_observed=True, **kw)
    observed = plan(req)
    assert guarded.success and observed.success, (guarded.message, observed.message)
    seen = InflatedGrid.for_observed_landings(req)
    (ga, gb), = _landings(guarded)
    (oa, ob), = _landings(observed)
    # the guard alone lands in the unknown strip, clear of the wall's guarded voxels; observed
    # landings keep the whole body column (radius 0.3) out of it
    assert not seen.segment_valid(ga, gb) and gb[0] < 7.2
    assert seen.segment_valid(oa, ob) and np.allclose(oa[:2], ob[:2])
    assert ob[0] > 7.2 + 0.3
    assert InflatedGrid.from_request(req).path_valid(observed.waypoints).all()
    assert observed.energy_j >= guarded.energy_j


def test_without_an_observed_column_nearby_the_guarded_map_decides():
    """Unknown everywhere behind the wall: no ring within 2 m has an observed column, so the
    landing is the guarded one, not a failure and not a flight across the map."""
    g = wall_x(empty(), 5.0, 1.0)
    g[cells(5.2, 10.0), :, cells(-0.1, 1.5, -0.1)] = UNKNOWN
    kw = dict(landing_guard_m=0.4)
    a = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), **kw))
    b = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_observed=True, **kw))
    assert a.success and b.success
    assert np.array_equal(a.waypoints, b.waypoints) and a.energy_j == b.energy_j


def test_observed_landings_refine_the_guard_and_enter_the_key():
    from occnav.bench import config_hash
    from occnav.errors import ConfigError
    from occnav.trial import TrialConfig

    with pytest.raises(PlannerError, match="landing_observed"):
        request(empty(), (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_observed=True)
    with pytest.raises(ConfigError, match="trial.landing_observed"):
        TrialConfig(landing_observed="yes")
    off, on = TrialConfig(landing_observed=False), TrialConfig(landing_observed=True)
    assert config_hash(off, None, None) != config_hash(on, None, None)
    # it refines the guard: with the guard off it does nothing, and the key says so
    unguarded = TrialConfig(landing_guard_m=None)
    assert unguarded.landing_observed and not unguarded.observed_landings
    assert config_hash(unguarded, None, None) == config_hash(TrialConfig(landing_guard_m=None, landing_observed=False), None, None)


def test_the_whole_descent_is_checked_not_only_its_last_segment():
    """The profile puts several vertices in a landing's column (1.5 -> 0.89 -> 0.21 -> 0 m). The
    unknown beside a box top seen at 1.2 m is guarded from 0.8 to 1.6 m only: the last segment
    (the body below 0.51 m) is clear of it, the descent through it is not, and the landing moves."""
    from planners.postprocess import guard_landings
    from tests.test_planner import COSTS

    g = empty()
    g[cells(6.0, 7.0), cells(4.0, 6.0), cells(-0.1, 1.5, -0.1)] = UNKNOWN
    g[cells(6.4, 6.6), cells(4.8, 5.0), cells(1.1, 1.3, -0.1)] = OCCUPIED   # the seen top of a box
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4)
    grid, landing_map = InflatedGrid.from_request(req), InflatedGrid.for_landings(req)
    w = np.array([(1.0, 5.0, 0.0), (1.0, 5.0, 1.5), (6.5, 5.5, 1.5), (6.5, 5.5, 0.89), (6.5, 5.5, 0.21),
                  (6.5, 5.5, 0.0), (9.0, 5.0, 0.0)])
    assert grid.path_valid(w).all()
    assert landing_map.segment_valid(w[4], w[5]) and not landing_map.segment_valid(w[2], w[3])
    out = guard_landings(w, grid, landing_map, COSTS)
    assert grid.path_valid(out).all() and np.allclose(out[-1], w[-1])
    air = out[:, 2] > 0.02
    k = int(np.flatnonzero(air[:-1] & ~air[1:])[0])
    top = int(np.flatnonzero(~air[:k + 1])[-1]) + 1        # the first air vertex of the flight
    assert all(landing_map.segment_valid(out[i], out[i + 1]) for i in range(top, k + 1))
    assert np.linalg.norm(out[k + 1, :2] - (6.5, 5.5)) <= 2.0
