"""How sure must a predicted voxel be before a planner takes it as an obstacle?

A completion's voxel is an obstacle for the planner with probability p(obstacle) = the sum of
its softmax over the classes that are neither empty nor ground the robot drives on
(`obstacle_probability`). `threshold_table` scores, over a dataset split, the voxels a
completion adds to what the scan observed (those outside the input occupancy, above the ground
layer the map drops) as an obstacle map at each threshold on p(obstacle); it also splits the
scores by how far (in voxels) each added voxel lies from the nearest column the scan saw an
obstacle in, which tells apart a network that extends structure into hidden space from one
that thickens what it saw.

`choose_threshold` takes, by default, the lowest threshold whose precision reaches
`MIN_PRECISION` (0.5: an added voxel is more often right than wrong). Why precision and not
F-beta: a false wall costs a detour, a flight or a fallback plan on every trial it appears in,
a missed one costs no more than having no completion; measured in session 3, thresholds by
F0.5 admitted voxels of 31 % precision and OccRWKV took 1.47x the time of no perception.
"""
from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

# every 0.05 (a checkpoint's p(obstacle) calibration sets where its precision crosses the target)
THRESHOLDS = (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.98)
MIN_PRECISION = 0.5
# distance rings (voxels, [lo, hi)) to the nearest observed obstacle column
RINGS = ((0, 1), (1, 2), (2, 4), (4, 8), (8, None))


def obstacle_probability(probs, free_classes) -> np.ndarray:
    """float [X, Y, Z]: 1 - p(empty) - p(free classes) from softmax `probs` [C, X, Y, Z]."""
    probs = np.asarray(probs)
    drop = [0, *sorted(int(c) for c in free_classes)]
    return 1.0 - probs[drop].sum(axis=0, dtype=np.float64)


def obstacle_classes(num_classes: int, free_classes) -> np.ndarray:
    free = {int(c) for c in free_classes}
    return np.array([c for c in range(1, num_classes) if c not in free], dtype=np.int64)


def seen_distance(occupancy: np.ndarray) -> np.ndarray:
    """float [X, Y]: each column's distance (voxels, in the plane) to the nearest column where
    `occupancy` holds an obstacle above the ground layer; inf everywhere when there is none."""
    from scipy.ndimage import distance_transform_edt

    seen = np.asarray(occupancy, dtype=bool)[:, :, 1:].any(axis=2)
    return distance_transform_edt(~seen) if seen.any() else np.full(seen.shape, np.inf)


def ring_of(occupancy: np.ndarray) -> np.ndarray:
    """int [X, Y]: the ring index of each column (its `seen_distance` binned by RINGS)."""
    d = seen_distance(occupancy)
    ring = np.zeros(d.shape, dtype=np.int64)
    for k, (lo, _) in enumerate(RINGS):
        ring[d >= lo] = k
    return ring


@torch.no_grad()
def threshold_table(model, dataset, free_classes, thresholds=THRESHOLDS, progress: bool = True) -> list[dict]:
    """[{threshold, ring, precision, recall, f05, iou, predicted_fraction, tp, fp, fn}] over the
    labelled frames: ring None for all added voxels, else the index into RINGS; tp / fp / fn count
    the added voxels that are obstacles, those that are not, and the hidden obstacles not added."""
    free = np.asarray(sorted(free_classes), dtype=np.int64)
    th = np.asarray(thresholds, dtype=np.float64)
    n_rings = len(RINGS) + 1                      # the last slot: all rings
    tp, fp, fn = (np.zeros((n_rings, len(th))) for _ in range(3))
    hidden_voxels = np.zeros(n_rings)
    for i in tqdm(range(len(dataset)), desc="fusion", disable=not progress, leave=False):
        item = dataset.load(i)
        if not item["has_label"]:
            continue
        _, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
        gt = item["label"]
        hidden, truth = _hidden_obstacles(item, free)
        p_obs = obstacle_probability(probs, free)
        ring = np.broadcast_to(ring_of(item["occupancy"])[:, :, None], gt.shape)
        for r in range(n_rings):
            sel = hidden if r == n_rings - 1 else hidden & (ring == r)
            t_sel, p_sel = truth[sel], p_obs[sel]
            hidden_voxels[r] += t_sel.size
            for k, t in enumerate(th):
                pred = p_sel >= t
                tp[r, k] += np.count_nonzero(pred & t_sel)
                fp[r, k] += np.count_nonzero(pred & ~t_sel)
                fn[r, k] += np.count_nonzero(~pred & t_sel)
    rows = []
    for r in range(n_rings):
        for k, t in enumerate(th):
            rows.append(_scores(float(t), None if r == n_rings - 1 else r, tp[r, k], fp[r, k], fn[r, k],
                                hidden_voxels[r]))
    return rows


def _hidden_obstacles(item: dict, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bool [X, Y, Z] x 2: the labelled voxels a frame's input does not hold, above the ground
    layer (the map drops predictions there), and those of them that are obstacles."""
    gt = item["label"]
    hidden = ~item["occupancy"] & (gt != 255)
    hidden[:, :, 0] = False
    return hidden, (gt > 0) & ~np.isin(gt, free) & hidden


def _scores(t, ring, tp, fp, fn, voxels) -> dict:
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f05 = 1.25 * prec * rec / (0.25 * prec + rec) if prec + rec else 0.0
    iou = tp / (tp + fp + fn) if tp + fp + fn else 0.0
    return {"threshold": t, "ring": ring, "precision": prec, "recall": rec, "f05": f05, "iou": iou,
            "predicted_fraction": (tp + fp) / voxels if voxels else 0.0, "tp": int(tp), "fp": int(fp), "fn": int(fn)}


def choose_threshold(rows: list[dict], criterion: str = "precision", min_precision: float = MIN_PRECISION) -> dict:
    """The chosen row among the all-rings rows.

    "precision": the lowest threshold whose precision reaches `min_precision` with some recall;
    when none does, the most precise threshold (the caller should report that it falls short).
    "f05": the best F0.5 (the lowest threshold on ties)."""
    overall = [r for r in rows if r.get("ring") is None]
    if criterion == "f05":
        return max(overall, key=lambda r: (r["f05"], -r["threshold"]))
    if criterion != "precision":
        raise ValueError(f"unknown criterion {criterion!r} (precision or f05)")
    ok = [r for r in overall if r["precision"] >= min_precision and r["recall"] > 0]
    if ok:
        return min(ok, key=lambda r: r["threshold"])
    return max(overall, key=lambda r: (r["precision"], r["threshold"]))


def ring_label(ring: int | None) -> str:
    if ring is None:
        return "all"
    lo, hi = RINGS[ring]
    return f"{lo}+" if hi is None else f"{lo}-{hi}"


@torch.no_grad()
def class_ring_table(model, dataset, free_classes, threshold: float, progress: bool = True) -> list[dict]:
    """[{class, ring, tp, fp, precision}]: the voxels added at `threshold` (as `threshold_table`
    counts them), split by the obstacle class the gate gives each (the most likely of the
    obstacle classes, as `occnav.trial.perceiving.gate` labels it) and by ring; only the
    (class, ring) cells that hold any."""
    free = np.asarray(sorted(free_classes), dtype=np.int64)
    tp = fp = None
    for i in tqdm(range(len(dataset)), desc="classes", disable=not progress, leave=False):
        item = dataset.load(i)
        if not item["has_label"]:
            continue
        _, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
        probs = np.asarray(probs)
        if tp is None:
            tp, fp = (np.zeros((probs.shape[0], len(RINGS)), dtype=np.int64) for _ in range(2))
        hidden, truth = _hidden_obstacles(item, free)
        added = (obstacle_probability(probs, free) >= threshold) & hidden
        ids = obstacle_classes(probs.shape[0], free)
        cls = ids[np.argmax(probs[ids][:, added], axis=0)]
        ring = np.broadcast_to(ring_of(item["occupancy"])[:, :, None], added.shape)[added]
        right = truth[added]
        np.add.at(tp, (cls[right], ring[right]), 1)
        np.add.at(fp, (cls[~right], ring[~right]), 1)
    if tp is None:   # no labelled frame
        return []
    return [{"class": int(c), "ring": int(r), "tp": int(tp[c, r]), "fp": int(fp[c, r]),
             "precision": tp[c, r] / (tp[c, r] + fp[c, r])} for c, r in zip(*np.nonzero(tp + fp))]


def class_ring_limits(rows: list[dict], min_precision: float = MIN_PRECISION, min_voxels: int = 100) -> dict[int, float]:
    """{class: voxels}: for each class in `class_ring_table`'s rows, the distance (voxels, the
    rings' upper edge) out to which its added voxels meet the gate's criterion ring by ring
    from the seen columns outwards, stopping at the first ring below `min_precision` or with
    fewer than `min_voxels` added voxels (too few to judge); 0 where ring 0 already fails. A
    class whose every ring passes has no limit (inf)."""
    by = {(r["class"], r["ring"]): r for r in rows}
    limits = {}
    for c in sorted({r["class"] for r in rows}):
        limit = 0.0
        for k, (_, hi) in enumerate(RINGS):
            cell = by.get((c, k))
            if cell is None or cell["tp"] + cell["fp"] < min_voxels or cell["precision"] < min_precision:
                break
            limit = float("inf") if hi is None else float(hi)
        limits[c] = limit
    return limits
