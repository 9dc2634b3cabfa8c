"""How confident must a predicted voxel be before a planner takes it as an obstacle?

`threshold_table` scores, over a dataset split, the voxels a completion adds to what the scan
observed (those outside the input occupancy) as an obstacle map: a voxel counts as predicted
when its p(occupied) = 1 - p(empty) reaches the threshold and its label is not one of the
`free_classes` (ground the robot drives on). Precision is what keeps a planner from detours
around hallucinated walls, recall what lets it avoid hidden obstacles before it sees them.
`choose_threshold` takes the threshold with the best F-beta (beta 0.5 by default: a false wall
costs a detour or a fallback plan, a missed one costs no more than having no completion).
"""
from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)


@torch.no_grad()
def threshold_table(model, dataset, free_classes, thresholds=THRESHOLDS, progress: bool = True) -> list[dict]:
    """[{threshold, precision, recall, f05, iou, predicted_fraction}] over the labelled frames."""
    free = np.asarray(sorted(free_classes), dtype=np.int64)
    th = np.asarray(thresholds, dtype=np.float64)
    tp, fp, fn = np.zeros(len(th)), np.zeros(len(th)), np.zeros(len(th))
    voxels = 0
    for i in tqdm(range(len(dataset)), desc="fusion", disable=not progress, leave=False):
        item = dataset.load(i)
        if not item["has_label"]:
            continue
        labels, probs = model.predict(item["points"], item["occupancy"], with_probs=True)
        hidden = ~item["occupancy"] & (item["label"] != 255)
        gt = item["label"]
        truth = (gt > 0) & ~np.isin(gt, free) & hidden
        cls_ok = (np.asarray(labels) > 0) & ~np.isin(labels, free) & hidden
        p_occ = 1.0 - np.asarray(probs[0], dtype=np.float64)
        for k, t in enumerate(th):
            pred = cls_ok & (p_occ >= t)
            tp[k] += np.count_nonzero(pred & truth)
            fp[k] += np.count_nonzero(pred & ~truth)
            fn[k] += np.count_nonzero(~pred & truth)
        voxels += int(hidden.sum())
    rows = []
    for k, t in enumerate(th):
        prec = tp[k] / (tp[k] + fp[k]) if tp[k] + fp[k] else 0.0
        rec = tp[k] / (tp[k] + fn[k]) if tp[k] + fn[k] else 0.0
        f05 = 1.25 * prec * rec / (0.25 * prec + rec) if prec + rec else 0.0
        iou = tp[k] / (tp[k] + fp[k] + fn[k]) if tp[k] + fp[k] + fn[k] else 0.0
        rows.append({"threshold": float(t), "precision": prec, "recall": rec, "f05": f05, "iou": iou,
                     "predicted_fraction": (tp[k] + fp[k]) / voxels if voxels else 0.0})
    return rows


def choose_threshold(rows: list[dict], key: str = "f05") -> dict:
    """The row with the best `key` (the lowest threshold on ties)."""
    return max(rows, key=lambda r: (r[key], -r["threshold"]))
