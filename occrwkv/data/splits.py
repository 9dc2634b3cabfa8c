"""Which sequences form train / val / test.

Real SemanticKITTI uses the standard split (semantic-kitti.yaml); a synthetic dataset
carries `DIR/splits.yaml` ({train: [...], val: [...], test: [...]}, sequence names).
"""
from __future__ import annotations

from pathlib import Path

import yaml

from .io import SSCDataError

SPLIT_NAMES = ("train", "val", "test")
KITTI_SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("00", "01", "02", "03", "04", "05", "06", "07", "09", "10"),
    "val": ("08",),
    "test": tuple(f"{i:02d}" for i in range(11, 22)),
}


def load_splits(root) -> dict[str, tuple[str, ...]]:
    """`root/splits.yaml` when present, else the standard SemanticKITTI split."""
    path = Path(root) / "splits.yaml"
    if not path.is_file():
        return dict(KITTI_SPLITS)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise SSCDataError(path, None, f"invalid YAML: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise SSCDataError(path, None, "expected a mapping {train: [...], val: [...], test: [...]}")
    splits: dict[str, tuple[str, ...]] = {}
    for name in SPLIT_NAMES:
        seqs = data.get(name, [])
        if not isinstance(seqs, list):
            raise SSCDataError(path, name, "expected a list of sequence names")
        splits[name] = tuple(f"{s:02d}" if isinstance(s, int) else str(s) for s in seqs)
    unknown = set(data) - set(SPLIT_NAMES)
    if unknown:
        raise SSCDataError(path, sorted(unknown)[0], f"unknown split (expected {', '.join(SPLIT_NAMES)})")
    return splits


def split_sequences(root, split: str) -> tuple[str, ...]:
    if split not in SPLIT_NAMES:
        raise SSCDataError(None, "split", f"unknown split {split!r} (expected {', '.join(SPLIT_NAMES)})")
    return load_splits(root)[split]
