"""The class frequencies a training run weighs its loss by, counted once per dataset state.

`occrwkv.losses.class_frequencies` reads every training frame's labels (~25 s for `data/synth3`'s
3584 frames on 2 cores) and every run on the same data counts the same numbers. They are kept in
`DATA/class_frequencies.json` under a key of what they depend on: the grid, the frame list, and the
size and modification time of each frame's files that enter the count (voxel labels, invalid mask,
point cloud, point labels, the sequence's sensor heights). A regenerated or edited frame changes the
key, so a stale count is never read; a data folder that cannot be written only costs the recount.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from . import io

CACHE_FILE = "class_frequencies.json"
# bump when the count itself changes (label mapping, cropping): old entries then miss
COUNT_VERSION = 1
_KEEP = 8   # entries kept in the file (newest last)


def _stat(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_size, st.st_mtime_ns


def cache_key(dataset) -> str:
    """What `dataset`'s class frequencies depend on, hashed."""
    root = dataset.root
    files = []
    for seq, frame in dataset.frames:
        files.append([seq, frame] + [_stat(io.frame_path(root, seq, kind, frame, ext)) for kind, ext in (
            ("voxels", ".label"), ("voxels", ".invalid"), ("velodyne", ".bin"), ("labels", ".label"))])
    heights = {s: _stat(io.sequence_dir(root, s) / "sensor_height.txt") for s in sorted({s for s, _ in dataset.frames})}
    blob = {"version": COUNT_VERSION, "grid": [dataset.grid.lims, dataset.grid.sizes, dataset.grid.voxel_m],
            "frames": files, "heights": heights}
    return hashlib.sha1(json.dumps(blob, sort_keys=True).encode()).hexdigest()


def cached_class_frequencies(dataset, count) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """`count()` (the voxel and point class counts of `dataset`), read from the data folder's
    cache when its key matches, else computed and stored there."""
    path = Path(dataset.root) / CACHE_FILE
    key = cache_key(dataset)
    try:
        entries = json.loads(path.read_text())
        if not isinstance(entries, dict):
            entries = {}
    except (OSError, ValueError):
        entries = {}
    hit = entries.get(key)
    if isinstance(hit, dict) and "voxels" in hit and "points" in hit:
        return tuple(float(v) for v in hit["voxels"]), tuple(float(v) for v in hit["points"])
    sc, ss = count()
    entries.pop(key, None)
    entries[key] = {"split": dataset.split, "frames": len(dataset.frames), "voxels": list(sc), "points": list(ss)}
    entries = dict(list(entries.items())[-_KEEP:])
    tmp = path.with_name(f".{CACHE_FILE}.{os.getpid()}")
    try:   # written whole or not at all: two runs starting together must not leave half a file
        tmp.write_text(json.dumps(entries, indent=1))
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
    return sc, ss
