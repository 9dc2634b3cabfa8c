"""A synthetic SSC frame for the model tests: boxes on a road, points on their visible faces."""
from __future__ import annotations

import numpy as np


def box_frame(cfg, rng: np.random.Generator, n_points: int = 1500):
    """-> (points [N, 4] grid frame, occupancy bool [X,Y,Z], label uint8 [X,Y,Z], point labels [N])."""
    X, Y, Z = cfg.sizes
    v = cfg.voxel_m
    lo = np.array([l for l, _ in cfg.lims])
    label = np.zeros((X, Y, Z), np.uint8)
    label[:, :, 0] = 9  # road
    boxes = [((4, 10), (6, 12), (1, 4), 1), ((16, 22), (18, 27), (1, 6), 13), ((24, 29), (3, 8), (1, 5), 15)]
    for (x0, x1), (y0, y1), (z0, z1), c in boxes:
        label[x0:x1, y0:y1, z0:min(z1, Z)] = c
    # points on the top and the faces towards the sensor (x = 0 side): the hidden parts stay hidden
    occ_surface = np.zeros_like(label, bool)
    occ_surface[:, :, 0] = True
    for (x0, x1), (y0, y1), (z0, z1), _ in boxes:
        z1 = min(z1, Z)
        occ_surface[x0, y0:y1, z0:z1] = True
        occ_surface[x0:x1, y0:y1, z1 - 1] = True
    idx = np.argwhere(occ_surface)
    pick = idx[rng.integers(0, len(idx), n_points)]
    xyz = lo + (pick + rng.uniform(0.05, 0.95, pick.shape)) * v
    pts = np.concatenate([xyz, rng.uniform(0, 1, (n_points, 1))], 1).astype(np.float32)
    occ = np.zeros_like(occ_surface)
    occ[pick[:, 0], pick[:, 1], pick[:, 2]] = True
    plabels = label[pick[:, 0], pick[:, 1], pick[:, 2]].astype(np.int64)
    return pts, occ, label, plabels


def downsample_label(label: np.ndarray, s: int) -> np.ndarray:
    """Majority of the non-empty labels of each s^3 block, else empty (the LMSCNet/OccRWKV rule)."""
    X, Y, Z = label.shape
    blk = label.reshape(X // s, s, Y // s, s, Z // s, s).transpose(0, 2, 4, 1, 3, 5).reshape(X // s, Y // s, Z // s, -1)
    counts = np.stack([(blk == c).sum(-1) for c in range(20)], -1)
    counts[..., 0] = 0
    out = counts.argmax(-1).astype(np.uint8)
    out[counts.max(-1) == 0] = 0
    return out


def make_batch(pts, occ, label, plabels):
    import torch

    p5 = np.concatenate([np.zeros((len(pts), 1), np.float32), pts], 1)
    b = {"points": torch.from_numpy(p5), "point_labels": torch.from_numpy(plabels),
         "occupancy": torch.from_numpy(occ[None].astype(np.float32)),
         "label": torch.from_numpy(label[None].astype(np.int64))}
    for s in (2, 4, 8):
        b[f"label_1_{s}"] = torch.from_numpy(downsample_label(label, s)[None].astype(np.int64))
    return b


def completion_iou(pred: np.ndarray, label: np.ndarray) -> float:
    valid = label != 255
    p, g = (pred > 0) & valid, (label > 0) & valid
    return float((p & g).sum() / max((p | g).sum(), 1))
