"""SSC scoring as semantic-kitti-api's `evaluate_completion.py` does it.

- Voxels whose ground truth is 255 (ignored: invalid, or a raw class that maps to
  "unlabeled") are masked out; one confusion matrix conf[pred, gt] is summed over all frames.
- Completion (occupied vs empty, any class): IoU = sum conf[1:,1:] / (sum conf - conf[0,0]),
  precision = sum conf[1:,1:] / sum conf[1:,:], recall = sum conf[1:,1:] / sum conf[:,1:].
- Class IoU = TP / (TP + FP + FN + 1e-15) (the official iouEval adds the epsilon): a class
  absent from both ground truth and predictions scores 0 and still counts in
  `miou` = mean over classes 1..19. Because the synthetic worlds never contain some
  classes, `miou_present` averages only over classes 1..19 present in the ground truth.
- Predicted ids outside 0..19 (raw ids that map to "ignored") count as empty (0).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .data.labels import CLASS_NAMES, IGNORE, NUM_CLASSES

_EPS = 1e-15


@dataclass
class SSCConfusion:
    n_classes: int = NUM_CLASSES
    conf: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        if self.conf is None:
            self.conf = np.zeros((self.n_classes, self.n_classes), dtype=np.int64)

    def add(self, pred, gt, invalid=None) -> None:
        """pred, gt: learning ids (gt 255 = ignored); invalid: bool mask also ignored."""
        pred = np.asarray(pred).astype(np.int64).ravel()
        gt = np.asarray(gt).astype(np.int64).ravel()
        if pred.shape != gt.shape:
            raise ValueError(f"prediction has {pred.size} voxels, ground truth {gt.size}")
        mask = gt != IGNORE
        if invalid is not None:
            mask &= ~np.asarray(invalid, dtype=bool).ravel()
        pred, gt = pred[mask], gt[mask]
        pred = np.where((pred >= 0) & (pred < self.n_classes), pred, 0)
        if np.any((gt < 0) | (gt >= self.n_classes)):
            raise ValueError("ground truth holds ids outside 0..19 other than 255")
        self.conf += np.bincount(pred * self.n_classes + gt,
                                 minlength=self.n_classes ** 2).reshape(self.n_classes, self.n_classes)

    def merge(self, other: "SSCConfusion") -> None:
        self.conf += other.conf

    def metrics(self) -> dict:
        return ssc_metrics(self.conf)


def ssc_metrics(conf: np.ndarray) -> dict:
    conf = np.asarray(conf, dtype=np.float64)
    tp_occ = conf[1:, 1:].sum()
    iou = tp_occ / max(conf.sum() - conf[0, 0], _EPS) if conf.sum() - conf[0, 0] > 0 else 0.0
    precision = tp_occ / conf[1:, :].sum() if conf[1:, :].sum() > 0 else 0.0
    recall = tp_occ / conf[:, 1:].sum() if conf[:, 1:].sum() > 0 else 0.0
    tp = np.diag(conf)
    class_iou = tp / (conf.sum(axis=1) + conf.sum(axis=0) - tp + _EPS)
    present = conf.sum(axis=0)[1:] > 0
    return {
        "iou": float(iou), "precision": float(precision), "recall": float(recall),
        "miou": float(class_iou[1:].mean()),
        "miou_present": float(class_iou[1:][present].mean()) if present.any() else 0.0,
        "per_class": {CLASS_NAMES[c]: float(class_iou[c]) for c in range(1, len(class_iou))},
        "classes_present": [CLASS_NAMES[c + 1] for c in np.flatnonzero(present)],
        "voxels": int(conf.sum()),
    }


def format_table(rows: dict[str, dict], extra_cols: tuple[str, ...] = ()) -> str:
    """Markdown table, one row per method; IoU-like numbers in percent, None as '-'."""
    names = list(CLASS_NAMES[1:])
    head = ["method", "IoU", "mIoU", "mIoU(present)", "Prec", "Recall", *extra_cols, *names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def pct(v):
        return "-" if v is None else f"{100 * v:.1f}"

    for method, m in rows.items():
        cells = [method] + [pct(m.get(k)) for k in ("iou", "miou", "miou_present", "precision", "recall")]
        for col in extra_cols:
            v = m.get(col)
            cells.append("-" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v)))
        per_class = m.get("per_class") or {}
        cells += [pct(per_class.get(n)) for n in names]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
