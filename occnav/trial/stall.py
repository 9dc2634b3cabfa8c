"""Stall recovery: what the planner does when exploring by driving stops getting the robot closer.

The planner treats unknown space as free and prefers driving, which costs about a ninth of
flying per metre. In a maze of obstacles that hides its gaps (dense forests) this makes the
robot try one drive route after another, each ruled out only when the robot comes near; on the
validation and benchmark worlds such trials ran out of time without ever taking off, though a
flight over the low obstacles existed. A ski-rental view: once the driving spent without progress
is large, the flight is worth buying. So, when the robot's best distance to the goal has not
improved by `stall_progress_m` for `stall_recovery_s` of sim time, plans price driving at about
the flying rate (the shortest route, whatever the mode) until the robot is back on the ground at
least `stall_progress_m` closer to the goal than where the recovery began (`until="start"`), or
than the best distance it had reached before the stall (`until="best"`), or (`until="landed"`)
either after a flight, closer than where the recovery began, or without one, closer than that
best. Nothing changes
before the trigger, so a trial that never stalls that long is what it was without the rule.
All of it reads sim time and positions only: a trial stays the same on any machine.
"""
from __future__ import annotations

import math
from dataclasses import replace

from occnav.trial.config import STALL_RECOVERY_UNTIL as UNTIL
from occnav.trial.sensing import EPS_S
from planners import ModeCosts


RECOVERY_DRIVE_PRICE = 0.9   # x the flying rate per metre


def recovery_costs(costs: ModeCosts) -> ModeCosts:
    """`costs` with driving priced at 0.9x the flying rate: the planner then about minimises
    length plus the take-off and landing overheads, and flies wherever that is shorter. Not
    1.0: at equal prices landing early saves nothing, and a traced recovery glided 12 m at
    0.3-0.8 m height to the goal; a metre driven a little cheaper than a metre flown lets the
    flight splitting of `planners` end the flight once it is over what blocked the drive."""
    return replace(costs, drive_j_per_m=max(costs.drive_j_per_m, RECOVERY_DRIVE_PRICE * costs.fly_j_per_m))


class StallWatch:
    """Tracks progress toward the goal; says when a recovery starts and ends."""

    def __init__(self, goal_xy, stall_s: float | None, progress_m: float, until: str = "start"):
        if until not in UNTIL:
            raise ValueError(f"until must be one of {UNTIL}, got {until!r}")
        self.goal = (float(goal_xy[0]), float(goal_xy[1]))
        self.stall_s, self.progress_m, self.until = stall_s, float(progress_m), until
        self.best_m = math.inf
        self.best_t = 0.0
        self.recovering = False
        self.start_m = math.inf       # goal distance when the current recovery began
        self.best_before_m = math.inf  # the best distance before the current stall
        self.flew = False             # airborne since the current recovery began
        self.recoveries = 0
        self.recovery_time_s = 0.0
        self._since = 0.0

    def update(self, t: float, position, on_ground: bool) -> bool | None:
        """Feed the robot's state at sim time `t`. True: a recovery starts now; False: the
        current one ends now; None: no change."""
        d = math.hypot(float(position[0]) - self.goal[0], float(position[1]) - self.goal[1])
        if d <= self.best_m - self.progress_m:
            self.best_m, self.best_t = d, t
        if self.stall_s is None:
            return None
        if not self.recovering:
            if t - self.best_t >= self.stall_s - EPS_S:
                self.recovering, self._since, self.flew = True, t, False
                self.start_m, self.best_before_m = d, min(d, self.best_m)
                self.recoveries += 1
                return True
            return None
        self.flew = self.flew or not on_ground
        if on_ground and self._ends(d):
            self.recovering = False
            self.recovery_time_s += t - self._since
            self.best_m, self.best_t = d, t   # a new stall is counted from here
            return False
        return None

    def _ends(self, d: float) -> bool:
        """On the ground at distance `d`: does the recovery end?"""
        closer = d <= self.start_m - self.progress_m
        past_best = d <= self.best_before_m - self.progress_m
        if self.until == "start":
            return closer
        if self.until == "best":
            return past_best
        # "landed": a recovery's first plans often drive to a take-off point, so closer without a
        # flight is progress only past the best before the stall
        return (self.flew and closer) or past_best

    def close(self, t: float) -> None:
        """At the trial's end: count the time of a recovery still running."""
        if self.recovering:
            self.recovery_time_s += t - self._since
            self._since = t
