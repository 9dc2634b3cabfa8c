"""SemanticKITTI classes as used for semantic scene completion (pure numpy).

Learning ids 0..19: 0 is *empty* in completion; 1..19 are the 19 evaluated classes.
Raw ids and the maps between them follow semantic-kitti-api's `semantic-kitti.yaml`.
"""
from __future__ import annotations

import numpy as np

CLASS_NAMES: tuple[str, ...] = (
    "empty", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "person",
    "bicyclist", "motorcyclist", "road", "parking", "sidewalk", "other-ground",
    "building", "fence", "vegetation", "trunk", "terrain", "pole", "traffic-sign",
)
NUM_CLASSES = len(CLASS_NAMES)  # 20
IGNORE = 255
CLASS_ID = {name: i for i, name in enumerate(CLASS_NAMES)}
# The ground a robot drives on: never an obstacle for a planner (occnav's map drops these
# predictions; the hidden-obstacle loss counts them with empty).
DRIVABLE_CLASSES = tuple(CLASS_ID[n] for n in ("road", "parking", "sidewalk", "other-ground", "terrain"))

# raw SemanticKITTI id -> learning id
LEARNING_MAP: dict[int, int] = {
    0: 0, 1: 0, 10: 1, 11: 2, 13: 5, 15: 3, 16: 5, 18: 4, 20: 5, 30: 6, 31: 7, 32: 8,
    40: 9, 44: 10, 48: 11, 49: 12, 50: 13, 51: 14, 52: 0, 60: 9, 70: 15, 71: 16, 72: 17,
    80: 18, 81: 19, 99: 0, 252: 1, 253: 7, 254: 6, 255: 8, 256: 5, 257: 5, 258: 4, 259: 5,
}
# learning id -> raw id
LEARNING_MAP_INV: dict[int, int] = {
    0: 0, 1: 10, 2: 11, 3: 15, 4: 18, 5: 20, 6: 30, 7: 31, 8: 32, 9: 40, 10: 44, 11: 48,
    12: 49, 13: 50, 14: 51, 15: 70, 16: 71, 17: 72, 18: 80, 19: 81,
}

# RGB colours of the learning classes (semantic-kitti-api's colour map, converted from BGR)
PALETTE = np.array([
    (255, 255, 255), (100, 150, 245), (100, 230, 245), (30, 60, 150), (80, 30, 180),
    (255, 0, 0), (255, 30, 30), (255, 40, 200), (150, 30, 90), (255, 0, 255),
    (255, 150, 255), (75, 0, 75), (175, 0, 75), (255, 200, 0), (255, 120, 50),
    (0, 175, 0), (135, 60, 0), (150, 240, 80), (255, 240, 150), (255, 0, 0),
], dtype=np.uint8)


def _lut(mapping: dict[int, int], size: int, default: int) -> np.ndarray:
    lut = np.full(size, default, dtype=np.int64)
    for k, v in mapping.items():
        lut[k] = v
    return lut


_RAW_TO_LEARN = _lut(LEARNING_MAP, 1 << 16, 0)
_RAW_TO_COMPLETION = _RAW_TO_LEARN.copy()
# completion: every raw id that maps to 0 becomes ignored, except raw 0 (empty)
_RAW_TO_COMPLETION[_RAW_TO_LEARN == 0] = IGNORE
_RAW_TO_COMPLETION[0] = 0
_LEARN_TO_RAW = _lut(LEARNING_MAP_INV, 256, 0)


def raw_to_learning(raw: np.ndarray) -> np.ndarray:
    """Semantic segmentation map: unlabeled-like raw ids become 0."""
    return _RAW_TO_LEARN[np.asarray(raw, dtype=np.int64) & 0xFFFF].astype(np.uint8)


def raw_to_completion(raw: np.ndarray) -> np.ndarray:
    """Completion map: raw 0 -> 0 (empty), other ids mapping to 0 -> 255 (ignored)."""
    return _RAW_TO_COMPLETION[np.asarray(raw, dtype=np.int64) & 0xFFFF].astype(np.uint8)


def learning_to_raw(learn: np.ndarray) -> np.ndarray:
    """Inverse map for predictions (uint16 raw ids); 255 -> 0."""
    return _LEARN_TO_RAW[np.asarray(learn, dtype=np.int64)].astype(np.uint16)
