"""`SSCDataset`: one torch Dataset over the SemanticKITTI layout, real or synthetic.

A frame is any `sequences/XX/voxels/NNNNNN.bin` (the input occupancy) of the split's
sequences. Points come from `velodyne/NNNNNN.bin` in the sensor frame and are moved to the
grid frame by the frame's sensor height (`sensor_height.txt`, one float per frame id; 0
when absent, as for real SemanticKITTI), then cropped strictly inside the grid lims.
Frames without labels (the test split) still load: point labels 0, voxel labels 255.

Augmentation (train): one of {none, x flip, y flip, both}, applied to the points
(x -> xmin + xmax - x, y -> ymin + ymax - y) and to every grid (axis 0 / axis 1
reversed), so each point stays in the voxel the flipped occupancy marks; point order is
shuffled. The random stream is a function of (seed, epoch, index), so it does not depend
on the number of DataLoader workers; call `set_epoch` each epoch.

`input_mode="accumulated"` replaces the input occupancy by what the scans of the frames before
it on its route hit (`occrwkv.data.accumulate`), the input a trial gives a network with
`map.input_mode: accumulated`; the points stay the frame's own scan, as in the trial.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from . import io
from .accumulate import Accumulator
from .downsample import downsample_all
from .labels import IGNORE, raw_to_completion, raw_to_learning
from .splits import split_sequences

_CROP_MARGIN_M = 1e-4  # keeps flipped points off the grid's outer faces
INPUT_MODES = ("scan", "accumulated")


@dataclass(frozen=True)
class GridGeometry:
    lims: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    sizes: tuple[int, int, int]
    voxel_m: float

    @staticmethod
    def of(grid) -> "GridGeometry":
        """From a ModelConfig-like (lims, sizes, voxel_m) or a GridSpec (lims, voxel_m, dims)."""
        lims = tuple(tuple(float(v) for v in axis) for axis in grid.lims)
        sizes = getattr(grid, "sizes", None) or getattr(grid, "dims")
        voxel_m = getattr(grid, "voxel_m", None)
        if voxel_m is None:
            voxel_m = (lims[0][1] - lims[0][0]) / sizes[0]
        return GridGeometry(lims, tuple(int(s) for s in sizes), float(voxel_m))  # type: ignore[arg-type]


class SSCDataset(Dataset):
    def __init__(self, root, split: str, grid=None, *, lims=None, sizes=None, voxel_m=None,
                 augment: bool = False, seed: int = 0, sequences=None, max_frames: int | None = None,
                 input_mode: str = "scan"):
        if input_mode not in INPUT_MODES:
            raise ValueError(f"input_mode must be one of {', '.join(INPUT_MODES)}, got {input_mode!r}")
        self.root = Path(root)
        self.input_mode = input_mode
        self._accumulators: dict[str, Accumulator] = {}
        if grid is None:
            if lims is None or sizes is None:
                raise ValueError("give grid= or lims= and sizes=")
            grid = GridGeometry(tuple(map(tuple, lims)), tuple(sizes),
                                voxel_m if voxel_m is not None else (lims[0][1] - lims[0][0]) / sizes[0])
        self.grid = GridGeometry.of(grid)
        self.split, self.augment, self.seed, self.epoch = split, augment, int(seed), 0
        seqs = tuple(sequences) if sequences is not None else split_sequences(self.root, split)
        self.frames: list[tuple[str, str]] = [
            (s, f) for s in seqs for f in io.list_frames(self.root, s, "voxels", ".bin")]
        if max_frames is not None:
            self.frames = self.frames[:max_frames]
        self._heights: dict[str, np.ndarray | None] = {}
        for s in seqs:
            path = io.sequence_dir(self.root, s) / "sensor_height.txt"
            self._heights[s] = io.read_sensor_heights(path) if path.is_file() else None

    def __len__(self) -> int:
        return len(self.frames)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def keep_spread(self, n: int | None) -> None:
        """Keep `n` frames taken evenly across the split (every sequence stays in): how a run
        validates on fewer frames than the split holds. None or n >= len: all of them."""
        if n is not None and len(self.frames) > n:
            pick = np.linspace(0, len(self.frames) - 1, n).round().astype(int)
            self.frames = [self.frames[i] for i in pick]

    def sensor_height(self, sequence: str, frame: str) -> float:
        heights = self._heights.get(sequence)
        if heights is None:
            return 0.0
        i = int(frame)
        if i >= len(heights):
            raise io.SSCDataError(io.sequence_dir(self.root, sequence) / "sensor_height.txt", None,
                                  f"no height for frame {frame} ({len(heights)} lines)")
        return float(heights[i])

    def load(self, index: int, accumulate: bool = True) -> dict:
        """One frame, unaugmented: numpy arrays in the grid frame. `accumulate=False` skips the
        accumulated input (a pass that reads only the labels need not read the route's scans)."""
        seq, frame = self.frames[index]
        dims = self.grid.sizes
        points = io.read_points(io.frame_path(self.root, seq, "velodyne", frame, ".bin")).copy()
        label_path = io.frame_path(self.root, seq, "labels", frame, ".label")
        point_labels = (raw_to_learning(io.read_point_labels(label_path, len(points))).astype(np.int64)
                        if label_path.is_file() else np.zeros(len(points), dtype=np.int64))
        points[:, 2] += self.sensor_height(seq, frame)
        lo = np.array([a[0] for a in self.grid.lims]) + _CROP_MARGIN_M
        hi = np.array([a[1] for a in self.grid.lims]) - _CROP_MARGIN_M
        keep = np.all((points[:, :3] > lo) & (points[:, :3] < hi), axis=1)
        occupancy = io.read_voxel_bits(io.frame_path(self.root, seq, "voxels", frame, ".bin"), dims)
        if self.input_mode == "accumulated" and accumulate:
            if seq not in self._accumulators:
                self._accumulators[seq] = Accumulator(self.root, seq, self.grid)
            occupancy = self._accumulators[seq].occupancy(frame)
        voxel_label = io.frame_path(self.root, seq, "voxels", frame, ".label")
        has_label = voxel_label.is_file()
        if has_label:
            label = raw_to_completion(io.read_voxel_labels(voxel_label, dims))
            invalid_path = io.frame_path(self.root, seq, "voxels", frame, ".invalid")
            invalid = (io.read_voxel_bits(invalid_path, dims) if invalid_path.is_file()
                       else np.zeros(dims, dtype=bool))
            label[invalid] = IGNORE
        else:
            label = np.full(dims, IGNORE, dtype=np.uint8)
            invalid = np.zeros(dims, dtype=bool)
        return {"points": points[keep], "point_labels": point_labels[keep], "occupancy": occupancy,
                "label": label, "invalid": invalid, "sequence": seq, "frame": frame, "has_label": has_label}

    def flip_types(self, index: int) -> tuple[bool, bool, np.random.Generator]:
        rng = np.random.default_rng((self.seed, self.epoch, index))
        kind = int(rng.integers(4)) if self.augment else 0
        return bool(kind & 1), bool(kind & 2), rng

    def __getitem__(self, index: int) -> dict:
        item = self.load(index)
        flip_x, flip_y, rng = self.flip_types(index)
        item = flip_item(item, self.grid.lims, flip_x, flip_y)
        if self.augment:
            order = rng.permutation(len(item["points"]))
            item["points"], item["point_labels"] = item["points"][order], item["point_labels"][order]
        item.update(downsample_all(item["label"]))
        item["flip"] = (flip_x, flip_y)
        return item


def flip_item(item: dict, lims, flip_x: bool, flip_y: bool) -> dict:
    """Mirror points and every [X, Y, Z] grid of a frame about the grid's centre planes."""
    out = dict(item)
    points = np.array(item["points"], copy=True)
    grids = [k for k in ("occupancy", "label", "invalid") if k in item]
    for flip, axis in ((flip_x, 0), (flip_y, 1)):
        if not flip:
            continue
        points[:, axis] = (lims[axis][0] + lims[axis][1]) - points[:, axis]
        for k in grids:
            out[k] = np.flip(out[k], axis=axis)
    for k in grids:
        out[k] = np.ascontiguousarray(out[k])
    out["points"] = points
    return out


def collate(items: list[dict]) -> dict:
    """Batch per docs/ARCHITECTURE.md: points [P, 5] (batch index, x, y, z, intensity)."""
    points = [np.concatenate([np.full((len(it["points"]), 1), b, dtype=np.float32),
                              it["points"].astype(np.float32)], axis=1) for b, it in enumerate(items)]
    batch = {
        "points": torch.from_numpy(np.concatenate(points, axis=0)),
        "point_labels": torch.from_numpy(np.concatenate([it["point_labels"] for it in items])).long(),
        "occupancy": torch.from_numpy(np.stack([it["occupancy"] for it in items])).float(),
        "invalid": torch.from_numpy(np.stack([it["invalid"] for it in items])),
        "sequence": [it["sequence"] for it in items],
        "frame": [it["frame"] for it in items],
        "has_label": [it["has_label"] for it in items],
    }
    for key in ("label", "label_1_2", "label_1_4", "label_1_8"):
        if key in items[0]:
            batch[key] = torch.from_numpy(np.stack([it[key] for it in items])).long()
    return batch
