"""Landings on a network's word: the map's clear layer and the observed-landing map that reads it."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from occnav.bench import config_hash, module_fingerprint
from occnav.errors import ConfigError
from occnav.grid import GridSpec
from occnav.mapping import MapConfig, VoxelMap
from occnav.perception import Completion, PerceptionModule
from occnav.trial import TrialConfig
from planners import InflatedGrid, plan
from planners.api import PlannerError
from tests.test_landing_guard import _landings, _unseen_strip_behind_wall
from tests.test_planner import cells, empty, request

GRID = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 3.1)), voxel_m=0.2)
POSE = (0.0, 0.0, 0.0, 0.0)


def _clear_strip(g: np.ndarray) -> np.ndarray:
    """The unknown strip behind the wall (x 5.2 .. 7.2), all of it vouched clear."""
    out = np.zeros(g.shape, bool)
    out[cells(5.2, 7.2), :, cells(-0.1, 1.5, -0.1)] = True
    return out


def test_a_landing_the_network_vouches_for_stays_where_the_planner_put_it():
    g = _unseen_strip_behind_wall()
    kw = dict(landing_guard_m=0.4, landing_observed=True)
    seen_only = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), **kw))
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_clear=_clear_strip(g), **kw)
    vouched = plan(req)
    assert seen_only.success and vouched.success, (seen_only.message, vouched.message)
    (_, sb), = _landings(seen_only)
    (va, vb), = _landings(vouched)
    # without the word the landing flies on past the unseen strip; with it, it lands in the strip
    # (clear of the wall's guard), a shorter flight and less energy
    assert sb[0] > 7.2 + 0.3
    assert vb[0] < 7.2 and InflatedGrid.for_observed_landings(req).segment_valid(va, vb)
    assert InflatedGrid.for_landings(req).segment_valid(va, vb)
    assert vouched.energy_j < seen_only.energy_j
    assert InflatedGrid.from_request(req).path_valid(vouched.waypoints).all()
    # a word about other voxels changes nothing
    elsewhere = np.zeros(g.shape, bool)
    elsewhere[cells(0.0, 1.0), :, :] = True
    same = plan(request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_clear=elsewhere, **kw))
    assert np.array_equal(same.waypoints, seen_only.waypoints)


def test_the_word_never_frees_an_obstacle_or_touches_the_search():
    g = _unseen_strip_behind_wall()
    everything = np.ones(g.shape, bool)
    req = request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4, landing_observed=True,
                  landing_clear=everything)
    seen = InflatedGrid.for_observed_landings(req)
    plain = InflatedGrid.from_request(req)
    wall = np.array([5.1, 5.0, 0.0])
    assert not seen.is_valid(wall[None])[0] and not plain.is_valid(wall[None])[0]


def test_a_bad_clear_mask_is_refused_naming_the_field():
    g = empty()
    with pytest.raises(PlannerError, match="landing_clear"):
        request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4, landing_observed=True,
                landing_clear=np.ones(g.shape[:2], bool))
    with pytest.raises(PlannerError, match="landing_clear"):
        request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4, landing_observed=True,
                landing_clear=np.ones(g.shape, np.int8))
    with pytest.raises(PlannerError, match="landing_clear"):   # only the observed-landing map reads it
        request(g, (1.0, 5.0, 0.0), (9.0, 5.0, 0.0), landing_guard_m=0.4, landing_clear=np.ones(g.shape, bool))


def test_the_clear_layer_takes_persistence_and_withdraws_at_the_next_silence():
    vm = VoxelMap((0.0, -3.2, 12.8, 3.2), MapConfig())
    clear = np.zeros(GRID.dims, bool)
    clear[10, 16, 0:4] = True                     # the ground layer too: a landing stands on it
    vm.insert_clear(clear, GRID, POSE, persistence=2)
    assert not vm.clear.any()                     # once is not enough with persistence 2
    vm.insert_clear(clear, GRID, POSE, persistence=2)
    got = np.argwhere(vm.clear)
    assert len(got) == 4 and set(got[:, 2]) == {0, 1, 2, 3}
    (i, j, k) = got[0]
    vm.observed[i, j, 1] = True
    vm.predicted[i, j, 2] = True
    assert sorted(np.argwhere(vm.clear_unknown())[:, 2]) == [0, 3]   # the map's own knowledge decides
    vm.insert_clear(np.zeros(GRID.dims, bool), GRID, POSE, persistence=2)
    assert not vm.clear.any()                     # the next window withdrew it


def test_a_map_voxel_is_clear_only_if_every_local_voxel_in_it_was_called_clear():
    vm = VoxelMap((0.0, -3.2, 12.8, 3.2), MapConfig(voxel_m=0.4))
    clear = np.zeros(GRID.dims, bool)
    clear[10:12, 16:18, 2:4] = True               # the 8 local voxels of one 0.4 m map voxel
    vm.insert_clear(clear, GRID, POSE)
    assert vm.clear.sum() == 1
    clear[11, 17, 3] = False                      # one of them not sure
    vm.insert_clear(clear, GRID, POSE)
    assert not vm.clear.any()


@pytest.mark.parametrize("fields", [{"landing_clear_max_p": 0.0}, {"landing_clear_max_p": 1.5},
                                    {"landing_clear_max_p": "low"}, {"landing_clear_from": "ground"}])
def test_bad_clear_settings_are_one_line_errors_naming_the_field(fields):
    with pytest.raises(ConfigError, match="trial.landing_clear_(max_p|from)"):
        TrialConfig.from_dict(fields, "x.yaml")


def test_the_setting_is_in_a_network_modules_key_only_when_on():
    fp = module_fingerprint("occrwkv", None)
    off = TrialConfig()
    on = dataclasses.replace(off, landing_clear_max_p=0.1)
    assert config_hash(on, None, fp) != config_hash(off, None, fp)
    assert config_hash(on, None, fp) != config_hash(dataclasses.replace(on, landing_clear_max_p=0.2), None, fp)
    assert config_hash(on, None, fp) != config_hash(dataclasses.replace(on, landing_clear_from="anywhere"), None, fp)
    assert config_hash(off, None, fp) == config_hash(dataclasses.replace(off, landing_clear_from="anywhere"), None, fp)
    assert config_hash(on, None, None) == config_hash(off, None, None)   # none and the oracles: no probabilities
    # it refines the observed-landing rule: without that rule it does nothing, and its key says so
    for rule_off in ({"landing_observed": False}, {"landing_guard_m": None}):
        idle = dataclasses.replace(on, **rule_off)
        assert idle.clear_landings_max_p is None
        assert config_hash(idle, None, fp) == config_hash(dataclasses.replace(off, **rule_off), None, fp)


class AllClear(PerceptionModule):
    """A gated module sure that nothing is anywhere: p(obstacle) 0 in every voxel."""

    name = "all-clear"
    grid = GRID
    uses_input = False
    confidence_threshold = 0.7
    with_probs = True

    def complete(self, scan, local_occupancy, points_grid, pose):
        probs = np.zeros((20,) + self.grid.dims, np.float32)
        probs[0] = 1.0
        return Completion(labels=np.zeros(self.grid.dims, np.uint8), probs=probs)


def test_a_trial_hands_the_planner_the_networks_word_only_where_the_map_knows_nothing(tmp_path, monkeypatch):
    from occnav.trial import run_trial
    from planners.api import UNKNOWN
    from tests.test_trial import TINY, WALL, record_plan_requests

    (tmp_path / "wall.yaml").write_text(WALL)
    seen = record_plan_requests(monkeypatch)
    # a guard of 0.4 m: this test's coarse LiDAR (120 azimuths at 5 Hz) leaves the wall's far half
    # unknown, and at 0.3 m both trials clip the wall's top edge landing behind it (`none` too)
    cfg = dataclasses.replace(TINY, landing_guard_m=0.4, landing_observed=True)
    off = run_trial(str(tmp_path / "wall.yaml"), AllClear(), 0, cfg)
    assert off["landing_clear_max_p"] is None and all(r.landing_clear is None for r in seen)
    seen.clear()
    on = run_trial(str(tmp_path / "wall.yaml"), AllClear(), 0, dataclasses.replace(cfg, landing_clear_max_p=0.1))
    assert on["success"] and on["fly_fraction"] > 0 and on["landing_clear_max_p"] == 0.1
    words = [r for r in seen if r.landing_clear is not None]
    assert words and any(r.landing_clear.any() for r in words)
    assert all(r.start_mode == "fly" for r in words)          # "air": only where to land a hop in flight
    assert any(r.start_mode == "drive" for r in seen)
    seen.clear()
    anywhere = run_trial(str(tmp_path / "wall.yaml"), AllClear(), 0,
                         dataclasses.replace(cfg, landing_clear_max_p=0.1, landing_clear_from="anywhere"))
    assert anywhere["success"] and anywhere["landing_clear_from"] == "anywhere"
    assert any(r.landing_clear is not None and r.start_mode == "drive" for r in seen)
    inner = lambda m: m[1:-1, 1:-1]                                          # (the fence's ring aside)
    assert all((inner(r.grid)[inner(r.landing_clear)] == UNKNOWN).all() for r in words)   # never what the map knows
    # the oracle has no probabilities: the setting leaves it alone
    seen.clear()
    oracle = run_trial(str(tmp_path / "wall.yaml"), "oracle", 0, dataclasses.replace(cfg, landing_clear_max_p=0.1))
    assert oracle["landing_clear_max_p"] is None and all(r.landing_clear is None for r in seen)
