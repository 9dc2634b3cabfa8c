"""SemanticKITTI file formats and the `sequences/XX/` layout (numpy only).

Per frame NNNNNN of sequence XX:
- `velodyne/NNNNNN.bin`: float32 x 4 (x, y, z, intensity), sensor frame.
- `labels/NNNNNN.label`: uint32 per point; the lower 16 bits are the raw semantic id.
- `voxels/NNNNNN.{bin,invalid,occluded}`: one bit per voxel, packed MSB first
  (bit 7 of byte 0 is voxel 0), voxels in C order [x][y][z].
- `voxels/NNNNNN.label`: uint16 raw semantic id per voxel, same order.
- `predictions/NNNNNN.label` (in a predictions tree): like `voxels/*.label`.
Sequence files: `poses.txt` (3x4 row-major per line), `calib.txt` (`P0: ...`, `Tr: ...`),
and for synthetic data `sensor_height.txt` (one float per frame, metres).

Readers check sizes and raise `SSCDataError` (file, field, message) so that a caller can
show one line; the grid dims are parameters (256x256x32 for KITTI, 128x128x16 for nav).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import OccRWKVError

KITTI_DIMS = (256, 256, 32)
VOXEL_EXTS = (".bin", ".invalid", ".occluded", ".label")


class SSCDataError(OccRWKVError):
    """A missing or malformed dataset file; `str()` is one line."""

    def __init__(self, file: str | os.PathLike | None, field: str | None, message: str):
        super().__init__(file, field, message)


def _read(path, dtype) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise SSCDataError(path, None, "file not found")
    return np.fromfile(path, dtype=dtype)


def _write(path, array: np.ndarray) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    array.tofile(path)


def _check_count(path, data: np.ndarray, n: int, what: str) -> None:
    if data.size != n:
        raise SSCDataError(path, None, f"{what}: expected {n} values, got {data.size}")


# --- points -------------------------------------------------------------------------------
def read_points(path) -> np.ndarray:
    data = _read(path, np.float32)
    if data.size % 4:
        raise SSCDataError(path, None, f"velodyne: {data.size} floats is not a multiple of 4")
    return data.reshape(-1, 4)


def write_points(path, points: np.ndarray) -> None:
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 4:
        raise ValueError(f"points must be [N, 4], got {points.shape}")
    _write(path, np.ascontiguousarray(points))


def read_point_labels(path, n_points: int | None = None) -> np.ndarray:
    """Raw uint32 labels (instance id in the upper 16 bits); see `semantic_ids`."""
    data = _read(path, np.uint32)
    if n_points is not None:
        _check_count(path, data, n_points, "point labels")
    return data


def semantic_ids(raw_labels: np.ndarray) -> np.ndarray:
    return (np.asarray(raw_labels, dtype=np.uint32) & 0xFFFF).astype(np.uint16)


def write_point_labels(path, semantic: np.ndarray, instance: np.ndarray | None = None) -> None:
    sem = np.asarray(semantic, dtype=np.uint32) & 0xFFFF
    inst = np.zeros_like(sem) if instance is None else (np.asarray(instance, dtype=np.uint32) & 0xFFFF)
    _write(path, (inst << 16) | sem)


# --- voxels -------------------------------------------------------------------------------
def pack_bits(grid: np.ndarray) -> np.ndarray:
    return np.packbits(np.asarray(grid, dtype=bool).ravel(order="C"), bitorder="big")


def unpack_bits(data: np.ndarray, dims) -> np.ndarray:
    n = int(np.prod(dims))
    return np.unpackbits(data, count=n, bitorder="big").astype(bool).reshape(tuple(dims))


def read_voxel_bits(path, dims=KITTI_DIMS) -> np.ndarray:
    """`.bin` / `.invalid` / `.occluded` -> bool [X, Y, Z]."""
    data = _read(path, np.uint8)
    _check_count(path, data, (int(np.prod(dims)) + 7) // 8, f"packed bits for a {tuple(dims)} grid")
    return unpack_bits(data, dims)


def write_voxel_bits(path, grid: np.ndarray) -> None:
    _write(path, pack_bits(grid))


def read_voxel_labels(path, dims=KITTI_DIMS) -> np.ndarray:
    """Voxel `.label` -> uint16 raw ids [X, Y, Z]."""
    data = _read(path, np.uint16)
    _check_count(path, data, int(np.prod(dims)), f"voxel labels for a {tuple(dims)} grid")
    return data.reshape(tuple(dims))


def write_voxel_labels(path, labels: np.ndarray) -> None:
    _write(path, np.ascontiguousarray(np.asarray(labels, dtype=np.uint16)).ravel(order="C"))


# --- sequence text files ------------------------------------------------------------------
def read_poses(path) -> np.ndarray:
    """poses.txt -> [N, 4, 4] (each line the top 3x4 of a row-major matrix)."""
    path = Path(path)
    if not path.is_file():
        raise SSCDataError(path, None, "file not found")
    rows = np.loadtxt(path, dtype=np.float64, ndmin=2)
    if rows.size == 0:
        return np.zeros((0, 4, 4))
    if rows.shape[1] != 12:
        raise SSCDataError(path, None, f"expected 12 numbers per line, got {rows.shape[1]}")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    return poses


def write_poses(path, poses: np.ndarray) -> None:
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, poses[:, :3, :].reshape(-1, 12), fmt="%.9e")


def read_calib(path) -> dict[str, np.ndarray]:
    """calib.txt -> {"P0": 3x4, ..., "Tr": 4x4} (3x4 entries extended to 4x4 homogeneous)."""
    path = Path(path)
    if not path.is_file():
        raise SSCDataError(path, None, "file not found")
    calib: dict[str, np.ndarray] = {}
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        key, sep, values = line.partition(":")
        try:
            nums = np.array([float(v) for v in values.split()], dtype=np.float64)
        except ValueError:
            nums = np.zeros(0)
        if not sep or nums.size != 12:
            raise SSCDataError(path, f"line {lineno}", "expected 'KEY: 12 numbers'")
        mat = np.eye(4)
        mat[:3, :] = nums.reshape(3, 4)
        calib[key.strip()] = mat
    return calib


def write_calib(path, calib: dict[str, np.ndarray]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for key, mat in calib.items():
        top = np.asarray(mat, dtype=np.float64)[:3, :4].ravel()
        lines.append(f"{key}: " + " ".join(f"{v:.12e}" for v in top))
    path.write_text("\n".join(lines) + "\n")


def read_sensor_heights(path) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise SSCDataError(path, None, "file not found")
    return np.loadtxt(path, dtype=np.float64, ndmin=1)


def write_sensor_heights(path, heights) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.asarray(heights, dtype=np.float64).ravel(), fmt="%.6f")


# --- layout -------------------------------------------------------------------------------
def sequence_dir(root, sequence: str) -> Path:
    return Path(root) / "sequences" / str(sequence)


def frame_name(frame: int | str) -> str:
    return f"{int(frame):06d}"


def frame_path(root, sequence: str, kind: str, frame: int | str, ext: str) -> Path:
    """`root/sequences/XX/<kind>/NNNNNN<ext>`; kind is velodyne, labels, voxels or predictions."""
    return sequence_dir(root, sequence) / kind / f"{frame_name(frame)}{ext}"


def list_sequences(root) -> list[str]:
    base = Path(root) / "sequences"
    return sorted(p.name for p in base.iterdir() if p.is_dir()) if base.is_dir() else []


def list_frames(root, sequence: str, kind: str = "voxels", ext: str = ".bin") -> list[str]:
    """Sorted frame ids (NNNNNN) that have `<kind>/*<ext>` in a sequence."""
    folder = sequence_dir(root, sequence) / kind
    if not folder.is_dir():
        return []
    return sorted(p.name[: -len(ext)] for p in folder.iterdir() if p.name.endswith(ext) and p.name[: -len(ext)].isdigit())
