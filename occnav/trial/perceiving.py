"""Perceiving: the perception module on its clock, and how its output enters the map.

Every `perception_period_s` the module completes the local grid of the latest scan (a fresh
full-resolution scan for modules that read their input). Its prediction reaches the planner's
map only through these rules, so that a wrong prediction can slow a trial but never trap it:
- confidence: a network's voxel counts only if its p(obstacle) (the softmax summed over the
  classes that are neither empty nor drivable ground, `occrwkv.fusion.obstacle_probability`)
  reaches the threshold (`TrialConfig.prediction_min_confidence`, by default the module's own,
  chosen on validation frames for precision: see `occnav eval --choose-threshold`); it then
  takes the most likely of those classes, so that an obstacle split over several classes is
  not lost to an argmax that picks ground;
- persistence: with `TrialConfig.prediction_persistence` k > 1, a gated voxel enters only after
  k consecutive cycles passed it, so that one the network flickers on does not cut the path
  each time it returns;
- near what was seen (off by default): with `TrialConfig.prediction_near_seen_voxels`, a gated
  voxel enters only in a column that close to one where the module's input holds an obstacle
  (`near_seen`); with `prediction_near_seen_class_voxels`, each class at its own distance;
- observed wins: predictions fill only voxels the robot has never observed (`MapConfig`),
  so a voxel seen free stays free;
- the robot's own column and the goal's are never covered (`prediction_clear_radius_m`);
- the planner falls back to the observed map when the completed one has no path
  (`occnav.trial.replanning`).
- likely, not sure (off by default): with `TrialConfig.prediction_risk_min_confidence`, a voxel
  whose p(obstacle) reaches that floor but not the gate enters the map's likely layer instead
  (`VoxelMap.likely`, after the same persistence, and until the scans observe it); it blocks
  nothing, and the replanner prices driving past it (`occnav.trial.replanning`).
- clear, for landings (off by default): with `TrialConfig.landing_clear_max_p`, voxels whose
  p(obstacle) stays below it enter the map's clear layer (`VoxelMap.clear`, after the same
  persistence, replaced by each cycle's window); where the scans saw nothing, a landing's
  preferred descent counts them as seen free. Nothing else reads them.
In `latency_mode` a prediction takes effect its measured run time (sim s) after its input.
"""
from __future__ import annotations

import time

import numpy as np

from occnav.trial.sensing import EPS_S


def confidence_threshold(module, cfg) -> float:
    """The p(obstacle) a predicted voxel needs: the config's, else the module's, else 0."""
    if cfg.prediction_min_confidence is not None:
        return float(cfg.prediction_min_confidence)
    return float(getattr(module, "confidence_threshold", None) or 0.0)


def obstacle_p(completion, free_classes=()) -> np.ndarray | None:
    """float [X, Y, Z] p(obstacle) of a completion (`occrwkv.fusion.obstacle_probability`); None
    without probabilities."""
    if completion.probs is None:
        return None
    from occrwkv.fusion import obstacle_probability  # imports torch: only for a gated module
    return obstacle_probability(np.asarray(completion.probs), free_classes)


def gate(completion, threshold: float, free_classes=(), p_obstacle=None) -> np.ndarray:
    """uint8 labels: the voxels whose p(obstacle) reaches `threshold`, each with its most likely
    obstacle class; all others empty. No probabilities or no threshold: the labels as they are.
    `p_obstacle`: `obstacle_p(completion, free_classes)` when the caller has it already."""
    if threshold <= 0 or completion.probs is None:
        return completion.labels
    from occrwkv.fusion import obstacle_classes
    probs = np.asarray(completion.probs)
    if p_obstacle is None:
        p_obstacle = obstacle_p(completion, free_classes)
    keep = np.nonzero(p_obstacle >= threshold)
    out = np.zeros(probs.shape[1:], dtype=np.uint8)
    if len(keep[0]):
        ids = obstacle_classes(probs.shape[0], free_classes)
        out[keep] = ids[np.argmax(probs[(ids[:, None],) + tuple(k[None, :] for k in keep)], axis=0)]
    return out


def likely(completion, floor: float, threshold: float, free_classes=(), p_obstacle=None) -> np.ndarray | None:
    """float32 [X, Y, Z]: p(obstacle) where it reaches `floor` but not `threshold` (0 elsewhere);
    None without probabilities. `p_obstacle` as for `gate`."""
    p = obstacle_p(completion, free_classes) if p_obstacle is None else p_obstacle
    if p is None:
        return None
    return np.where((p >= floor) & (p < threshold), p, 0.0).astype(np.float32)


def near_seen(labels: np.ndarray, occupancy: np.ndarray, max_voxels: float | None,
              per_class: dict[int, float] | None = None) -> np.ndarray:
    """`labels` with every voxel in a column at its limit or more (voxels of the grid, in the
    plane) from the nearest column where `occupancy` holds an obstacle above the ground layer
    emptied (`occrwkv.fusion.seen_distance`, the rings' distance). The limit: `per_class[label]`
    for the classes it holds, else `max_voxels` (None: no limit)."""
    from occrwkv.fusion import seen_distance  # imports torch: only for a gated module

    d = seen_distance(occupancy)
    out = labels.copy()
    if not per_class:
        out[d >= max_voxels] = 0
        return out
    limit = np.full(256, np.inf if max_voxels is None else float(max_voxels))
    for c, v in per_class.items():
        limit[int(c)] = float(v)
    out[d[:, :, None] >= limit[labels]] = 0
    return out


class Perceiving:
    def __init__(self, module, cfg, goal):
        self.module, self.cfg, self.goal = module, cfg, np.asarray(goal, dtype=np.float64)
        self.uses_input = getattr(module, "uses_input", True) and not cfg.perception_uses_map_scan
        self.threshold = confidence_threshold(module, cfg)
        self.persistence = int(cfg.prediction_persistence) if self.threshold > 0 else 1
        # "auto": the input the module's checkpoint was trained on (occnav.mapping.local_input)
        self.input_mode = (cfg.map.input_mode if cfg.map.input_mode != "auto"
                           else getattr(module, "input_mode", "scan"))
        floor = cfg.prediction_risk_min_confidence
        # the likely layer needs a gate above its floor: an ungated module's voxels are all obstacles
        self.likely_floor = floor if floor is not None and floor < self.threshold else None
        gating = self.threshold > 0 and hasattr(module, "with_probs")
        # the clear layer, like the likely one, needs a gated module's probabilities
        self.clear_max_p = cfg.clear_landings_max_p if gating else None
        # for a module with a confidence gate only: the oracle's labels are not guesses
        self.near_seen_voxels = None
        if self.threshold > 0:   # the trial's setting, else the checkpoint's own (its fusion entry)
            near = cfg.prediction_near_seen_voxels
            self.near_seen_voxels = near if near is not None else getattr(module, "near_seen_voxels", None)
        per = cfg.prediction_near_seen_class_voxels if self.threshold > 0 else None
        if per is not None:
            from occrwkv.data.labels import CLASS_ID
            per = {CLASS_ID[name]: float("inf") if v is None else float(v) for name, v in per.items()}
        self.near_seen_class_voxels = per
        if gating:
            module.with_probs = True   # the gate needs the softmax the map alone would skip
        if hasattr(module, "with_labels"):  # set each trial: a worker reuses its modules
            module.with_labels = not gating  # the gate rebuilds labels from the probabilities
        self.next_s = 0.0
        self.latencies_s: list[float] = []
        self.pending = None        # latency mode: (apply_at_s, labels, grid pose, likely p or None, clear or None)
        self.fuse_wall_s = 0.0

    def tick(self, t: float, robot, sensing) -> bool:
        """Run the module if due and fuse what is ready; True if the predicted layer changed."""
        changed = False
        position = robot.state.position
        if sensing.scan is not None and t >= self.next_s - EPS_S:
            scan = sensing.perception_scan(robot) if self.uses_input else sensing.scan
            points, occupancy, pose = sensing.map.local_input(scan, self.module.grid, self.input_mode)
            t0 = time.perf_counter()
            completion = self.module.complete(scan, occupancy, points, pose)
            self.latencies_s.append(time.perf_counter() - t0)
            free = self.cfg.map.predicted_exclude_classes
            # the gate and the likely layer read the same p(obstacle): computed once
            needs_p = self.likely_floor is not None or self.clear_max_p is not None
            p = obstacle_p(completion, free) if needs_p else None
            labels = gate(completion, self.threshold, free, p)
            if self.near_seen_voxels is not None or self.near_seen_class_voxels:
                labels = near_seen(labels, occupancy, self.near_seen_voxels, self.near_seen_class_voxels)
            soft = None if self.likely_floor is None else likely(completion, self.likely_floor, self.threshold, free, p)
            clear = None if self.clear_max_p is None or p is None else p < self.clear_max_p
            sensing.wall_s["perception"] += time.perf_counter() - t0
            if self.cfg.latency_mode:
                self.pending = (t + self.latencies_s[-1], labels, pose, soft, clear)
            else:
                self._fuse(sensing.map, labels, pose, soft, clear, position)
                changed = True
            self.next_s += self.cfg.perception_period_s
        if self.pending is not None and t >= self.pending[0] - EPS_S:
            self._fuse(sensing.map, *self.pending[1:], position=position)
            self.pending, changed = None, True
        return changed

    def _fuse(self, vmap, labels, pose, soft=None, clear=None, position=None) -> None:
        t0 = time.perf_counter()
        vmap.insert_prediction(labels, self.module.grid, pose, self.persistence)
        if soft is not None:
            vmap.insert_likely(soft, self.module.grid, pose, self.persistence)
        if clear is not None:
            vmap.insert_clear(clear, self.module.grid, pose, self.persistence)
        vmap.clear_predicted_near(position, self.cfg.prediction_clear_radius_m)
        vmap.clear_predicted_near(self.goal, self.cfg.prediction_clear_radius_m)
        self.fuse_wall_s += time.perf_counter() - t0
