"""Stall recovery: the watch's trigger and end, its prices, and that it changes nothing before it fires."""
import math
from dataclasses import replace

import pytest

from occnav.errors import ConfigError
from occnav.robot import load_robot_config
from occnav.trial import TrialConfig, simulate
from occnav.trial.stall import StallWatch, recovery_costs

from tests.test_trial import PILLAR, TIMING, TINY


def test_a_stall_starts_a_recovery_that_ends_on_the_ground_closer_to_the_goal():
    w = StallWatch((10.0, 0.0), stall_s=5.0, progress_m=1.0)
    assert w.update(0.0, (0.0, 0.0), True) is None             # best 10 m at t=0
    assert w.update(3.0, (0.5, 0.0), True) is None             # 0.5 m closer: not progress
    assert w.update(4.0, (1.5, 0.0), True) is None             # 1.5 m closer: the clock restarts at 4
    assert w.update(8.9, (1.5, 3.0), True) is None
    assert w.update(9.0, (1.5, 3.0), True) is True             # 5 s without progress
    assert w.recovering and w.recoveries == 1
    assert w.update(12.0, (4.0, 0.0), False) is None           # closer, but still in the air
    assert w.update(13.0, (4.0, 0.0), True) is False           # landed >= 1 m closer than at 9 s
    assert not w.recovering and w.recovery_time_s == pytest.approx(4.0)
    # a new stall counts from the end of the last recovery
    assert w.update(17.9, (4.0, 0.0), True) is None
    assert w.update(18.0, (4.0, 0.0), True) is True and w.recoveries == 2
    w.close(20.0)
    assert w.recovery_time_s == pytest.approx(6.0)


def test_until_best_a_recovery_lasts_until_the_robot_beats_its_best_before_the_stall():
    w = StallWatch((10.0, 0.0), stall_s=5.0, progress_m=1.0, until="best")
    assert w.update(0.0, (0.0, 0.0), True) is None
    assert w.update(2.0, (6.0, 0.0), True) is None             # best: 4 m from the goal
    assert w.update(4.0, (0.0, 3.0), True) is None             # driven back to a detour
    assert w.update(7.0, (0.0, 3.0), True) is True             # 5 s since the best
    # the recovery's first leg, on the ground, 2 m closer than where it began: "start" would end
    # here (the traced trap), "best" goes on
    assert w.update(8.0, (2.0, 0.0), True) is None and w.recovering
    assert w.update(9.0, (7.5, 0.0), False) is None            # flying, past the best
    assert w.update(10.0, (7.5, 0.0), True) is False           # landed 1.5 m beyond the best
    assert w.recoveries == 1 and w.recovery_time_s == pytest.approx(3.0)
    start = StallWatch((10.0, 0.0), stall_s=5.0, progress_m=1.0)
    for t, xy in ((0.0, (0.0, 0.0)), (2.0, (6.0, 0.0)), (4.0, (0.0, 3.0)), (7.0, (0.0, 3.0))):
        start.update(t, xy, True)
    assert start.recovering and start.update(8.0, (2.0, 0.0), True) is False
    with pytest.raises(ValueError):
        StallWatch((0.0, 0.0), 5.0, 1.0, until="never")


def test_until_landed_a_drive_leg_does_not_end_a_recovery_but_a_landing_closer_does():
    def stalled():
        w = StallWatch((10.0, 0.0), stall_s=5.0, progress_m=1.0, until="landed")
        for t, xy in ((0.0, (0.0, 0.0)), (2.0, (6.0, 0.0)), (4.0, (0.0, 3.0))):
            assert w.update(t, xy, True) is None
        assert w.update(7.0, (0.0, 3.0), True) is True   # 10.4 m from the goal; best before: 4 m
        return w

    w = stalled()
    assert w.update(8.0, (2.0, 0.0), True) is None       # 2 m closer on the ground, no flight yet
    assert w.update(9.0, (3.0, 0.0), False) is None      # off the ground
    assert w.update(10.0, (3.0, 0.0), True) is False     # landed 3.4 m closer than at 7 s, short of the best
    assert w.recovery_time_s == pytest.approx(3.0)
    w = stalled()                                        # or without a flight, past the best
    assert w.update(8.0, (5.0, 0.0), True) is None       # 5 m: short of best - 1
    assert w.update(9.0, (7.0, 0.0), True) is False      # 3 m from the goal
    w = stalled()                                        # a flight that lands no closer goes on
    assert w.update(8.0, (0.0, 3.0), False) is None and w.update(9.0, (0.0, 2.9), True) is None


def test_off_never_recovers():
    w = StallWatch((10.0, 0.0), stall_s=None, progress_m=1.0)
    assert all(w.update(t, (0.0, 0.0), True) is None for t in range(0, 200, 10))
    assert w.recoveries == 0 and not w.recovering


def test_recovery_prices_driving_just_below_flying():
    base = load_robot_config().planner_costs()
    rec = recovery_costs(base)
    assert base.drive_j_per_m < base.fly_j_per_m / 5                      # why driving wins normally
    assert rec.drive_j_per_m == pytest.approx(0.9 * base.fly_j_per_m)
    assert (rec.fly_j_per_m, rec.climb_j_per_m, rec.takeoff_j, rec.landing_j) == \
        (base.fly_j_per_m, base.climb_j_per_m, base.takeoff_j, base.landing_j)


@pytest.mark.parametrize("data, field", [({"stall_recovery_s": 0}, "trial.stall_recovery_s"),
                                         ({"stall_recovery_s": 30, "stall_progress_m": -1}, "trial.stall_progress_m"),
                                         ({"stall_recovery_until": "goal"}, "trial.stall_recovery_until")])
def test_bad_stall_settings_name_their_field(data, field):
    with pytest.raises(ConfigError) as e:
        TrialConfig.from_dict(data, "x.yaml")
    assert e.value.field == field


def _strip(row):
    return {k: v for k, v in row.items() if k not in TIMING and not k.startswith("wall_")}


def test_a_trial_that_never_stalls_that_long_is_unchanged_and_a_short_limit_fires(tmp_path):
    (tmp_path / "pillar.yaml").write_text(PILLAR)
    world = str(tmp_path / "pillar.yaml")
    off = simulate(world, "none", 0, replace(TINY, stall_recovery_s=None)).row
    late = simulate(world, "none", 0, replace(TINY, stall_recovery_s=25.0)).row
    assert off["success"] and off["stall_recoveries"] == 0
    assert _strip(late) == _strip(off)
    lines = []
    early = simulate(world, "none", 0, replace(TINY, stall_recovery_s=1.0), log=lines.append).row
    starts = [line for line in lines if "stall recovery starts" in line]
    # the robot accelerates from rest: after 1 s it is 0.5 m on, not yet 1 m closer
    assert early["stall_recoveries"] == len(starts) >= 1 and early["success"]
    assert any("stall recovery ends" in line for line in lines)
    assert 0.0 < early["stall_recovery_time_s"] < early["movement_time_s"]
    assert math.isclose(float(starts[0].split()[0][2:]), 1.0, abs_tol=0.051)
