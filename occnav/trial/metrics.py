"""A trial's metrics row: what the robot did (time, energy by mode, path, clearance) and what the
loop did (replans, fallbacks, latencies). Sim-time quantities only decide outcomes; the
wall-clock latencies are reported, never acted on outside `latency_mode`."""
from __future__ import annotations

import math

import numpy as np

from occnav.mapping import GROUND_CLASSES
from occnav.robot import AIRBORNE

TRAJ_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "yaw_rad", "mode")
MODE_CODE = {"drive": 0, "takeoff": 1, "fly": 2, "land": 3}
AIRBORNE_CODES = tuple(MODE_CODE[m] for m in AIRBORNE)


class Clearance:
    """Distance from the robot's body (an upright cylinder) to the nearest ground-truth obstacle.

    From the world's ground-truth grid (obstacles = non-ground voxels above layer 0), a Euclidean
    distance transform finds, per control step, the obstacle voxel nearest to the body's centre;
    the clearance is the gap between the body's cylinder and that voxel's cube, horizontal and
    vertical parts combined; 0 means touching at voxel resolution (+-0.1 m at 0.2 m voxels).
    """

    def __init__(self, spec, voxel_m: float, radius_m: float, height_m: float):
        from scipy import ndimage

        from occnav.world.voxelize import world_grid

        labels, self.grid = world_grid(spec, voxel_m)
        obst = (labels > 0) & ~np.isin(labels, GROUND_CLASSES)
        obst[:, :, 0] = False
        self.any = bool(obst.any())
        if self.any:
            # index of the nearest obstacle voxel of every voxel (from the voxel centres)
            self.nearest = ndimage.distance_transform_edt(~obst, return_distances=False, return_indices=True)
        self.voxel_m, self.r, self.half_h = voxel_m, radius_m, height_m / 2

    def min_clearance(self, xyz: np.ndarray) -> float:
        if not self.any or len(xyz) == 0:
            return math.inf if len(xyz) else math.nan
        c = np.asarray(xyz, dtype=np.float64).copy()
        c[:, 2] += self.half_h                       # the body's centre
        idx, _ = self.grid.index(c)
        idx = np.clip(idx, 0, np.array(self.grid.dims) - 1)
        near = self.nearest[:, idx[:, 0], idx[:, 1], idx[:, 2]].T
        o = self.grid.origin + (near + 0.5) * self.voxel_m
        d = o - c
        gh = np.maximum(np.hypot(d[:, 0], d[:, 1]) - self.r - self.voxel_m / 2, 0.0)
        gz = np.maximum(np.abs(d[:, 2]) - self.half_h - self.voxel_m / 2, 0.0)
        return float(np.min(np.hypot(gh, gz)))


def _mean(v):
    return float(np.mean(v)) if v else None


def _max(v):
    return float(np.max(v)) if v else None


def _finite_or_none(v: float):
    return float(v) if math.isfinite(v) else None   # no obstacle in the world: no clearance


def decimate(t: np.ndarray, step_s: float) -> np.ndarray:
    """Indices of the first sample in each `step_s` bin, and the last sample."""
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    bins = np.floor(t / step_s + 1e-9)
    keep = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    return np.unique(np.r_[keep, len(t) - 1])


def trial_row(*, world, spec, module_name, seed, cfg, status, error, state, traj, goal, replanner,
              perceiving, clearance) -> dict:
    """The flat, JSON-able row of a finished trial (plus its decimated trajectory)."""
    s = state
    flying = np.isin(traj[:, 5], AIRBORNE_CODES)
    takeoffs = int(np.sum(flying[1:] & ~flying[:-1]) + (flying[0] if len(flying) else 0))
    fly_time = float(sum(s.time_by_mode_s[m] for m in AIRBORNE))
    move_t = float(s.time_s)
    keep = decimate(traj[:, 0], cfg.trajectory_dt_s)
    plan_lat, perc_lat = replanner.latencies_s, perceiving.latencies_s
    return {
        "world": str(world) if not hasattr(world, "name") else getattr(world, "name"),
        "world_name": spec.name, "family": getattr(spec, "family", None), "perception": module_name,
        "seed": int(seed), "planner": cfg.planner or "default",
        "success": status == "success", "status": status, "error": error,
        "movement_time_s": move_t, "energy_j": s.total_energy_j,
        **{f"energy_{m}_j": float(v) for m, v in s.energy_j.items()},
        "path_length_m": s.total_distance_m, "fly_time_s": fly_time,
        "fly_fraction": fly_time / move_t if move_t > 0 else 0.0, "takeoffs": takeoffs,
        "replans": replanner.replans, "plan_failures": replanner.plan_failures,
        "fallback_plans": replanner.fallback_plans, "planner_deadline_hits": replanner.deadline_hits,
        "stall_recoveries": replanner.stall.recoveries,
        "stall_recovery_time_s": round(replanner.stall.recovery_time_s, 3),
        "stall_recovery_until": replanner.stall.until,
        "plan_latency_mean_s": _mean(plan_lat), "plan_latency_max_s": _max(plan_lat),
        "perception_latency_mean_s": _mean(perc_lat), "perception_latency_max_s": _max(perc_lat),
        "perception_calls": len(perc_lat),
        "prediction_min_confidence": perceiving.threshold,
        "prediction_near_seen_voxels": perceiving.near_seen_voxels,
        "prediction_near_seen_class_voxels": (None if perceiving.near_seen_class_voxels is None
                                              else dict(cfg.prediction_near_seen_class_voxels)),
        "prediction_invalidate_within_s": replanner.horizon_s,
        # likely-obstacle pricing (perceiving.likely_floor None: off): its floor, weight and the
        # adopted plans that came from the cautious map
        "prediction_risk_min_confidence": perceiving.likely_floor,
        "prediction_risk_j_per_m": replanner.risk_j_per_m if perceiving.likely_floor is not None else 0.0,
        "prediction_risk_hop_ahead": bool(perceiving.likely_floor is not None and cfg.prediction_risk_hop_ahead),
        "cautious_plans": replanner.cautious_plans,
        # landings on the network's word (None: off, or a module without probabilities)
        "landing_clear_max_p": perceiving.clear_max_p,
        "landing_clear_from": cfg.landing_clear_from if perceiving.clear_max_p is not None else None,
        "collisions": int(len(s.collision_ids)) if s.collided else 0,
        "min_clearance_m": _finite_or_none(clearance.min_clearance(traj[:, 1:4])),
        "goal_distance_m": float(np.linalg.norm(s.position - goal)),
        "trajectory": np.round(np.column_stack([traj[keep, :4], flying[keep]]), 3).tolist(),
    }
