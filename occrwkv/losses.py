"""Losses of OccRWKV (reference notes 1.7): class-weighted cross-entropy + Lovasz-softmax.

Lovasz-softmax follows Berman et al. 2018 ("The Lovasz-Softmax loss", classes='present'):
per class, sort the errors |fg - p_c| in decreasing order and take their dot product with the
gradient of the Lovasz extension of the Jaccard loss; average over the classes present.
"""
from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

IGNORE = 255
HIDDEN_TARGETS = ("all", "seen")   # hidden_obstacle_loss: every hidden obstacle, or seen structure's


def class_weights(freq: "Iterable[float] | None", n: int, scheme: str = "log") -> torch.Tensor:
    """Loss weight per class from its training count. None: all ones.

    "log": 1 / ln(count), the authors' weights; counts below e are clamped to e so that a class
    never seen in training gets a finite weight <= 1.
    "inv_sqrt": sqrt(max count / count), capped at INV_SQRT_CAP; unseen classes get 1 (they
    never occur as a target, so their weight only scales nothing).
    """
    if freq is None:
        return torch.ones(n)
    f = torch.as_tensor(np.asarray(list(freq), dtype=np.float64))
    if scheme == "log":
        return (1.0 / torch.log(f.clamp_min(np.e) + 0.001)).float()
    if scheme == "inv_sqrt":
        seen = f > 0
        w = torch.ones_like(f)
        if seen.any():
            w[seen] = torch.sqrt(f[seen].max() / f[seen]).clamp_max(INV_SQRT_CAP)
        return w.float()
    raise ValueError(f"unknown class weighting {scheme!r} (log or inv_sqrt)")


# Why a cap: the rarest synthetic class (traffic-sign, 1e-4 of the voxels) would otherwise
# weigh ~90x the commonest and dominate the early gradient.
INV_SQRT_CAP = 25.0


def class_frequencies(samples: Iterable[dict[str, Any]], num_classes: int = 20,
                      progress: bool = True) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Voxel counts of classes 0..19 (from `label`, 255 skipped) and point counts of 1..19
    (from `point_labels`) over a dataset: values for ModelConfig.sc_class_freq / ss_class_freq.

    `samples` yields dicts with numpy or torch arrays `label` and, optionally, `point_labels`.
    """
    from tqdm import tqdm

    sc = np.zeros(num_classes, dtype=np.int64)
    ss = np.zeros(num_classes, dtype=np.int64)
    for s in tqdm(samples, desc="class frequencies", disable=not progress, file=None):
        lab = np.asarray(s["label"]).reshape(-1)
        lab = lab[lab != IGNORE]
        sc += np.bincount(lab.astype(np.int64), minlength=num_classes)[:num_classes]
        if "point_labels" in s and s["point_labels"] is not None:
            pl = np.asarray(s["point_labels"]).reshape(-1).astype(np.int64)
            ss += np.bincount(pl[(pl >= 0) & (pl < num_classes)], minlength=num_classes)[:num_classes]
    return tuple(float(c) for c in sc), tuple(float(c) for c in ss[1:])


def _lovasz_grad(gt_sorted: torch.Tensor) -> torch.Tensor:
    """Gradient of the Lovasz extension w.r.t. sorted errors (Berman et al., Alg. 1), along the
    last dim (one row per class)."""
    gts = gt_sorted.sum(-1, keepdim=True)
    intersection = gts - gt_sorted.cumsum(-1)
    union = gts + (1.0 - gt_sorted).cumsum(-1)
    jaccard = 1.0 - intersection / union
    if gt_sorted.shape[-1] > 1:
        jaccard = torch.cat([jaccard[..., :1], jaccard[..., 1:] - jaccard[..., :-1]], dim=-1)
    return jaccard


def _lovasz_rows(probs_t: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Lovasz-softmax of probs_t [C, N] (each class's probabilities as a row) against labels [N]
    (ignored entries removed), classes='present'. The present classes' errors are sorted in one
    call along the rows: torch sorts rows in parallel, and a 128x128x16 grid sorted class by
    class was most of a `nav` training step on the CPU."""
    if labels.numel() == 0:
        return probs_t.sum() * 0.0
    present = torch.unique(labels)
    fg = (labels[None, :] == present[:, None]).to(probs_t.dtype)         # [P, N]
    errors = (fg - probs_t.index_select(0, present)).abs()
    if errors.device.type == "cpu":
        # numpy's sort is 2.3x torch's on these rows (4 x 262k floats: 26 against 59 ms, 2 threads);
        # only the order comes from it, the sorted errors keep their graph through the gather
        perm = torch.from_numpy(np.argsort(-errors.detach().numpy(), axis=1))
        errors_sorted = torch.gather(errors, 1, perm)
    else:
        errors_sorted, perm = torch.sort(errors, dim=1, descending=True)
    return (errors_sorted * _lovasz_grad(torch.gather(fg, 1, perm))).sum(1).mean()


def lovasz_softmax_per_class(probs: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """The same loss class by class, as Berman et al. write it (one sort per present class): the
    reference `lovasz_softmax_flat` is tested and timed against. probs [N, C], labels [N]."""
    if probs.numel() == 0:
        return probs.sum() * 0.0
    losses = []
    for k in torch.unique(labels).tolist():
        fg = (labels == k).to(probs.dtype)
        errors = (fg - probs[:, k]).abs()
        errors_sorted, perm = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, _lovasz_grad(fg[perm])))
    return torch.stack(losses).mean()


def lovasz_softmax_flat(probs: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """probs [N, C] (softmax outputs), labels [N] in 0..C-1 (ignored entries already removed)."""
    if probs.numel() == 0:
        return probs.sum() * 0.0
    return _lovasz_rows(probs.t(), labels)


def lovasz_softmax(logits: torch.Tensor, labels: torch.Tensor, ignore: int = IGNORE) -> torch.Tensor:
    """logits [B, C, ...] or [N, C]; labels [B, ...] or [N] with `ignore` entries skipped."""
    labels = labels.reshape(-1)
    keep = labels != ignore
    if logits.dim() == 2:
        return lovasz_softmax_flat(F.softmax(logits[keep], dim=1), labels[keep])
    # the softmax in the grid's own layout, each class a row [C, B * S]: no [N, C] copy of the logits
    c = logits.shape[1]
    probs_t = F.softmax(logits, dim=1).reshape(logits.shape[0], c, -1).transpose(0, 1).reshape(c, -1)
    if not bool(keep.all()):
        probs_t, labels = probs_t[:, keep], labels[keep]
    return _lovasz_rows(probs_t, labels)


def ce_lovasz(logits: torch.Tensor, labels: torch.Tensor, weight: torch.Tensor | None = None,
              ignore: int = IGNORE) -> tuple[torch.Tensor, torch.Tensor]:
    """(weighted cross-entropy, Lovasz-softmax); both 0 (with a graph) when nothing is labelled."""
    if not bool((labels != ignore).any()):
        z = logits.sum() * 0.0
        return z, z
    ce = F.cross_entropy(logits, labels, weight=weight, ignore_index=ignore)
    return ce, lovasz_softmax(logits, labels, ignore)


def occupancy_target(label: torch.Tensor, num_classes: int = 20) -> torch.Tensor:
    """Completion aux target: 1 where 0 < label < num_classes, 0 where empty, 255 kept."""
    t = ((label > 0) & (label < num_classes)).long()
    return torch.where(label == IGNORE, torch.full_like(t, IGNORE), t)


def seen_structure(obstacle: torch.Tensor, occupancy: torch.Tensor) -> torch.Tensor:
    """bool [B, X, Y, Z]: the obstacle voxels (`obstacle`, bool) connected, through obstacle voxels
    (26-neighbours), to one within a voxel of an occupied input voxel above the ground layer.

    The structure a completion can extend from what it saw (a wall's hidden part, a box's far
    side), as against objects no ray touched, which the scan gives no trace of. scipy's
    connected components on the CPU (torch has none; a max-pool flood fill took ~2 s for a wall
    across the grid)."""
    from scipy import ndimage

    cube = np.ones((3, 3, 3), dtype=bool)
    ob = obstacle.detach().cpu().numpy()
    seen = (occupancy > 0).detach().cpu().numpy()
    seen[..., 0] = False                     # the ground layer's returns touch every object
    out = np.zeros_like(ob)
    for b in range(ob.shape[0]):
        comp, n = ndimage.label(ob[b], structure=cube)
        if not n:
            continue
        hit = np.unique(comp[ndimage.binary_dilation(seen[b], structure=cube) & ob[b]])
        out[b] = np.isin(comp, hit[hit > 0])
    return torch.from_numpy(out).to(obstacle.device)


def hidden_obstacle_loss(logits: torch.Tensor, occupancy: torch.Tensor, label: torch.Tensor,
                         free_classes=(), pos_weight: float = 1.0, ignore: int = IGNORE,
                         target: str = "all") -> torch.Tensor:
    """Binary cross-entropy of p(obstacle) on the voxels the input did not see.

    p(obstacle) is the softmax summed over the classes that are neither empty nor in
    `free_classes` (drivable ground), the quantity a navigation map thresholds
    (`occrwkv.fusion.obstacle_probability`); the loss covers the labelled voxels outside the
    input occupancy and above the ground layer, where a completion has to infer. Why a term of
    its own: in the class-weighted loss over all voxels these are a small share, and a network
    that copies and thickens its input already scores well there (measured: 3.7 % of the hidden
    obstacles found at 50 % precision). `pos_weight` weighs the obstacle voxels against the
    (far more numerous) empty ones. logits [B, C, X, Y, Z]; occupancy, label [B, X, Y, Z].

    `target="seen"`: only the hidden obstacles of structure the input touched are positives
    (`seen_structure`); those of objects no ray reached are left out, neither obstacle nor empty,
    so the network is not taught to hedge on what nothing in its input points to."""
    if target not in HIDDEN_TARGETS:
        raise ValueError(f"hidden target must be one of {', '.join(HIDDEN_TARGETS)}, got {target!r}")
    c = logits.shape[1]
    mask = (occupancy <= 0) & (label != ignore)
    mask[..., 0] = False                     # the ground layer: a map drops predictions there
    free = torch.zeros(c, dtype=torch.bool, device=logits.device)
    free[0] = True
    free[[int(k) for k in free_classes]] = True
    if target == "seen":
        truth = (label > 0) & (label != ignore) & ~free[label.long().clamp(0, c - 1)]
        truth[..., 0] = False                # the ground layer joins whatever stands on it
        mask &= ~truth | seen_structure(truth, occupancy)
    if not bool(mask.any()):
        return logits.sum() * 0.0
    # p(obstacle) and 1 - p(obstacle) over the whole grid in its own layout, as one product of the
    # softmax with the two classes' indicator columns, then the masked voxels: selecting [N, C]
    # rows out of channel-first logits and three logsumexps over them, reducing over the strided
    # class dim, or summing class slices (each slice's backward fills a zero grid) took 2-4x as
    # long, forward and backward, on a `nav` grid on the CPU. A sum that underflows float32 is
    # floored at the smallest normal (log -87.3)
    probs = F.softmax(logits, dim=1)
    groups = torch.stack([~free, free], dim=1).to(probs.dtype)           # [C, 2]
    sums = probs.reshape(probs.shape[0], c, -1).transpose(1, 2) @ groups  # [B, S, 2]
    logs = sums.clamp_min(torch.finfo(probs.dtype).tiny).log().reshape(*probs.shape[:1], *probs.shape[2:], 2)
    log_p, log_q = logs[..., 0][mask], logs[..., 1][mask]               # log p(obstacle), log (1 - p)
    t = label[mask]
    obstacle = (t > 0) & ~free[t.long().clamp_max(c - 1)]
    return -(pos_weight * log_p[obstacle].sum() + log_q[~obstacle].sum()) / mask.sum()
