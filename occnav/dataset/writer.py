"""The files: a frame's SemanticKITTI files, a sequence's poses / calib / sensor heights, and the
dataset's `splits.yaml` and `dataset.yaml`."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from occnav.dataset.config import (SEED_STRIDE, SPLIT_OFFSET, SPLITS, DatasetConfig, DatasetSummary, SequenceTask,
                                   config_dict)
from occnav.dataset.frames import Frame, make_lidar
from occrwkv.data import io as kio
from occrwkv.data.labels import learning_to_raw


def write_frame(seq_dir: Path, index: int, frame: Frame) -> None:
    name = kio.frame_name(index)
    kio.write_points(seq_dir / "velodyne" / f"{name}.bin", frame.points)
    kio.write_point_labels(seq_dir / "labels" / f"{name}.label", learning_to_raw(frame.point_labels))
    vox = seq_dir / "voxels"
    kio.write_voxel_bits(vox / f"{name}.bin", frame.occupancy)
    kio.write_voxel_labels(vox / f"{name}.label", learning_to_raw(frame.labels))
    kio.write_voxel_bits(vox / f"{name}.invalid", frame.invalid)
    kio.write_voxel_bits(vox / f"{name}.occluded", frame.occluded)


def kitti_calib() -> dict[str, np.ndarray]:
    """Identity placeholders: the velodyne is the reference frame (Tr = I)."""
    eye = np.eye(4)
    return {"P0": eye, "P1": eye, "P2": eye, "P3": eye, "Tr": eye}


def write_sequence_files(seq_dir: Path, sensor_poses: list[np.ndarray], heights: list[float]) -> None:
    """`poses.txt`, `calib.txt` and `sensor_height.txt` of a sequence."""
    kio.write_poses(seq_dir / "poses.txt", np.array(sensor_poses))
    kio.write_calib(seq_dir / "calib.txt", kitti_calib())
    kio.write_sensor_heights(seq_dir / "sensor_height.txt", np.array(heights))


def config_lidar_dict(config: DatasetConfig) -> dict:
    cfg = dataclasses.asdict(make_lidar(config).config)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.items()}


def write_metadata(config: DatasetConfig, tasks: list[SequenceTask], out: Path, results: list[dict],
                   summary: DatasetSummary | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    splits = {s: [t.name for t in tasks if t.split == s] for s in SPLITS}
    (out / "splits.yaml").write_text(yaml.safe_dump(splits, sort_keys=False))
    by_name = {r["name"]: r for r in results}
    meta = {
        # the text is part of the format (regenerated datasets stay byte-identical)
        "format": "SemanticKITTI SSC layout; see occnav/dataset/__init__.py for frames and .invalid/.occluded",
        "generator": "occnav dataset",
        "config": config_dict(config),
        "lidar": config_lidar_dict(config),
        "seed_rule": f"world_seed = (seed + 1) * {SEED_STRIDE} + {SPLIT_OFFSET} [split] + index",
        "invalid": "voxels whose truth cannot be known: none in the simulator (beyond a world's bounds "
                   "lies flat ground and nothing else, labelled as such); the .invalid files are all zero",
        "supervised_fraction_per_band": [
            {"from_m": a, "to_m": b, "fraction": round(f, 6)} for a, b, f in (summary.supervised_fraction()
                                                                            if summary else [])],
        "sequences": [
            {"name": t.name, "split": t.split, "family": t.family, "world_seed": t.world_seed,
             "frames": by_name.get(t.name, {}).get("frames", t.frames),
             "flying_frames": by_name.get(t.name, {}).get("flying")}
            for t in tasks
        ],
    }
    (out / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
