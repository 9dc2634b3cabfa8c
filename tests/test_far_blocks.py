"""`trial.prediction_invalidate_within_s`: a gated module's predicted voxels invalidate the tracked
path only within the horizon; observed voxels anywhere; ungated modules and the default as before."""
import re

import numpy as np
import pytest

from occnav.errors import ConfigError
from occnav.mapping import MapConfig, VoxelMap
from occnav.robot import load_robot_config
from occnav.trial import TrialConfig
from occnav.trial.replanning import Replanner
from planners import PlanResult


def _replanner(horizon_s, gated=True, log=None):
    cfg = TrialConfig(prediction_invalidate_within_s=horizon_s)
    vmap = VoxelMap((-4.0, -5.0, 4.0, 5.0), MapConfig())
    vmap.observed[:] = True                      # all seen free: only what a test adds blocks
    rep = Replanner(cfg, load_robot_config(cfg.robot), vmap, (3.0, 0.0, 0.0), 0, log=log, gated=gated)
    # 6 m east at 1 m/s: the robot is at x = -3 + t
    rep.path = PlanResult(success=True, waypoints=np.array([[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]]),
                          times_s=np.array([0.0, 6.0]), modes=["drive"])
    return rep, vmap


def _block(vmap, x_m, observed: bool):
    """A 0.4 m post across the path at x, on the ground, seen or only predicted."""
    g = vmap.grid
    i = int((x_m - g.origin[0]) / g.voxel_m)
    j = int((0.0 - g.origin[1]) / g.voxel_m)
    box = (slice(i - 1, i + 1), slice(j - 1, j + 1), slice(0, 4))
    if observed:
        vmap.log_odds[box] = 2.0                 # occupied = log-odds above 0
    else:
        vmap.observed[box] = False
        vmap.predicted[box] = True


def _valid(rep, along=0.0):
    for pm in (rep.completed, rep.observed):
        rep._refresh(pm, (-3.0 + along, 0.0, 0.0), "drive")
    return rep._still_valid(along)


def test_a_predicted_block_beyond_the_horizon_keeps_the_path_and_counts_once_near():
    rep, vmap = _replanner(3.0)
    _block(vmap, 2.0, observed=False)            # 5 s ahead
    assert _valid(rep)
    assert not _valid(rep, along=2.5)            # 2.5 s on it lies inside the 3 s window
    off, vmap = _replanner(None)
    _block(vmap, 2.0, observed=False)
    assert not _valid(off)                       # off: any block on the rest of the path


def test_observed_blocks_invalidate_anywhere_and_near_predictions_at_once():
    rep, vmap = _replanner(3.0)
    _block(vmap, 2.0, observed=True)
    assert not _valid(rep)
    rep, vmap = _replanner(3.0)
    _block(vmap, -1.5, observed=False)           # 1.5 s ahead
    assert not _valid(rep)


def test_the_plan_log_says_which_block_the_horizon_kept_and_which_invalidated():
    lines = []
    rep, vmap = _replanner(3.0, log=lines.append)
    _block(vmap, 2.0, observed=False)
    assert _valid(rep)
    rep._log_invalid(0.0, 0.0, kept=True)
    assert len(lines) == 1 and lines[0].startswith("  kept (beyond the horizon) at t=0.00")
    assert _blocked_by(lines[0])[0] == 0 and _blocked_by(lines[0])[1] > 0
    _block(vmap, 2.0, observed=True)             # now seen: it invalidates, and says by what
    assert not _valid(rep)
    rep._log_invalid(0.0, 0.0)
    assert lines[1].startswith("  invalid at t=0.00") and _blocked_by(lines[1])[0] > 0


def _blocked_by(line: str) -> tuple[int, int]:
    """(observed, predicted) voxel counts of a plan-log block line."""
    m = re.search(r"by (\d+) observed, (\d+) predicted voxels", line)
    assert m, line
    return int(m.group(1)), int(m.group(2))


def test_an_ungated_module_ignores_the_horizon():
    rep, vmap = _replanner(3.0, gated=False)
    _block(vmap, 2.0, observed=False)
    assert rep.horizon_s is None and not _valid(rep)


@pytest.mark.parametrize("bad", [0, -1.0])
def test_a_non_positive_horizon_is_a_one_line_error_naming_the_field(bad):
    with pytest.raises(ConfigError, match="trial.prediction_invalidate_within_s"):
        TrialConfig(prediction_invalidate_within_s=bad)
