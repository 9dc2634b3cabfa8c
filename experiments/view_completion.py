#!/usr/bin/env python
"""A 3D view of one completed local grid: observed input, prediction, ground truth (issue 12).

    .venv/bin/python experiments/view_completion.py --data /work/data/synth2 --split val \\
        --frame 0 --out completion.png [--checkpoint occrwkv/weights/occrwkv_nav.pt]

Loads the model with `occrwkv.load_checkpoint`, frame K of the split with
`occrwkv.data.dataset.SSCDataset(DATA, SPLIT, model grid).load(K)` and predicts with
`model.predict`; draws three panels side by side in the SemanticKITTI colours
(`occrwkv.data.labels.PALETTE`, the palette `occnav world render` uses): the voxel faces that
`ax.voxels` would draw, as one Poly3DCollection per panel (ax.voxels itself, `--voxels`, makes
one collection per voxel and takes minutes on a nav crop). Panels:
  observed   the input occupancy (voxels/NNNNNN.bin), each voxel in the colour of the majority
             label of its points where the frame has point labels, else grey
  predicted  the model's labels (voxels that are invalid in the ground truth left out, as the
             metrics do; --show-invalid keeps them)
  truth      voxels/NNNNNN.label (ignored and invalid voxels left out)
Only a crop is drawn (default x 0..12.8 m, all y and z, in the grid frame) so that matplotlib
renders in seconds; --x/--y/--z change it.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CKPT = ROOT / "occrwkv" / "weights" / "occrwkv_nav.pt"


def crop_slices(lims, voxel_m: float, sizes, ranges) -> tuple[slice, ...]:
    """Voxel index slices of the metric ranges (None: the whole axis), clipped to the grid."""
    out = []
    for (lo, _), n, r in zip(lims, sizes, ranges):
        if r is None:
            out.append(slice(0, n))
            continue
        a = int(np.clip(np.floor((r[0] - lo) / voxel_m + 1e-6), 0, n))
        b = int(np.clip(np.ceil((r[1] - lo) / voxel_m - 1e-6), 0, n))
        if b <= a:
            raise SystemExit(f"error: crop {r} m is outside the grid ({lo} .. {lo + n * voxel_m} m)")
        out.append(slice(a, b))
    return tuple(out)


def observed_labels(points: np.ndarray, point_labels: np.ndarray, occupancy: np.ndarray, lims, voxel_m) -> np.ndarray:
    """Learning ids for the occupied input voxels: the majority label of the points in each
    voxel (0 where none is labelled); -1 where the input is empty."""
    out = np.where(occupancy, 0, -1).astype(np.int64)
    if len(points) == 0 or not np.any(point_labels):
        return out
    lo = np.array([a for a, _ in lims])
    idx = np.floor((points[:, :3] - lo) / voxel_m).astype(np.int64)
    dims = np.array(occupancy.shape)
    ok = np.all((idx >= 0) & (idx < dims), axis=1) & (point_labels > 0)
    flat = np.ravel_multi_index(idx[ok].T, occupancy.shape)
    counts = np.zeros((occupancy.size, 20), np.int32)
    np.add.at(counts, (flat, point_labels[ok]), 1)
    best = counts.argmax(1).reshape(occupancy.shape)
    has = counts.sum(1).reshape(occupancy.shape) > 0
    out[occupancy & has] = best[occupancy & has]
    return out


_FACES = {  # axis, side -> the 4 corner offsets of that face of a unit voxel, and its shade
    (0, 1): ([(1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)], 0.80),
    (0, 0): ([(0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)], 0.70),
    (1, 1): ([(0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)], 0.65),
    (1, 0): ([(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)], 0.75),
    (2, 1): ([(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], 1.00),  # top; the bottom is never seen
}


def exposed_faces(filled: np.ndarray, colours: np.ndarray, origin, voxel_m: float):
    """(quads [N, 4, 3] in metres, RGBA [N, 4]) of the voxel faces next to an empty voxel or
    the crop's border: what `ax.voxels` draws, as one collection instead of one per voxel
    (ax.voxels takes minutes for the ~15 k voxels of a nav crop; this takes seconds)."""
    quads, cols = [], []
    for (axis, side), (corners, shade) in _FACES.items():
        pad = [(0, 0)] * 3
        pad[axis] = (0, 1) if side else (1, 0)
        nb = np.pad(filled, pad)  # neighbour on that side (False beyond the crop)
        nb = nb[tuple(slice(1, None) if (d == axis and side) else slice(0, -1) if d == axis else slice(None)
                      for d in range(3))]
        idx = np.argwhere(filled & ~nb)
        if not len(idx):
            continue
        quads.append((idx[:, None, :] + np.array(corners)[None]) * voxel_m + np.asarray(origin))
        c = colours[tuple(idx.T)].copy()
        c[:, :3] *= shade
        cols.append(c)
    if not quads:
        return np.zeros((0, 4, 3)), np.zeros((0, 4))
    return np.concatenate(quads), np.concatenate(cols)


def draw(panels, lims, voxel_m, sl, out: Path, title: str, use_voxels: bool = False) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from occrwkv.data.labels import CLASS_NAMES, PALETTE

    colours = np.concatenate([PALETTE / 255.0, np.ones((len(PALETTE), 1))], 1)
    grey = np.array([0.55, 0.55, 0.55, 1.0])
    origin = [lo + voxel_m * s.start for (lo, _), s in zip(lims, sl)]
    edges = [o + voxel_m * np.arange(s.stop - s.start + 1) for o, s in zip(origin, sl)]
    fig = plt.figure(figsize=(6 * len(panels), 6.2))
    present: set[int] = set()
    for i, (name, grid) in enumerate(panels):
        g = grid[sl]
        filled = g >= 0 if name == "observed" else (g > 0) & (g != 255)
        fc = np.zeros(g.shape + (4,))
        known = filled & (g > 0) & (g < len(PALETTE))
        fc[known] = colours[g[known]]
        fc[filled & ~known] = grey
        present |= set(np.unique(g[known]).tolist())
        ax = fig.add_subplot(1, len(panels), i + 1, projection="3d")
        if use_voxels and filled.any():
            ex, ey, ez = np.meshgrid(*edges, indexing="ij")
            ax.voxels(ex, ey, ez, filled, facecolors=fc, edgecolor=(0, 0, 0, 0.15), linewidth=0.2)
        elif filled.any():
            quads, cols = exposed_faces(filled, fc, origin, voxel_m)
            ax.add_collection3d(Poly3DCollection(quads, facecolors=cols, edgecolors=(0, 0, 0, 0.12),
                                                 linewidths=0.15))
        for setlim, e in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), edges):
            setlim(e[0], e[-1])
        ax.set_box_aspect([e[-1] - e[0] for e in edges])
        ax.set_title(f"{name} ({int(filled.sum())} voxels)")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.view_init(elev=35, azim=-125)
    handles = [Patch(facecolor=colours[c], edgecolor="0.3", label=CLASS_NAMES[c]) for c in sorted(present)]
    handles.append(Patch(facecolor=grey, label="occupied, no label"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 10), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _range(text: str):
    if text in ("all", "full", ""):
        return None
    a, _, b = text.partition(":")
    try:
        return float(a), float(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI in metres or 'all', got {text!r}") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, type=Path, help="dataset root (sequences/, splits.yaml)")
    ap.add_argument("--split", default="val", choices=("train", "val", "test"))
    ap.add_argument("--frame", type=int, default=0, help="index into the split's frames")
    ap.add_argument("--checkpoint", type=Path, default=DEFAULT_CKPT)
    ap.add_argument("--out", type=Path, default=Path("completion.png"))
    ap.add_argument("--x", type=_range, default=(0.0, 12.8), metavar="LO:HI", help="crop in m (default 0:12.8)")
    ap.add_argument("--y", type=_range, default=None, metavar="LO:HI", help="crop in m (default all)")
    ap.add_argument("--z", type=_range, default=None, metavar="LO:HI", help="crop in m (default all)")
    ap.add_argument("--show-invalid", action="store_true", help="draw predictions in invalid voxels too")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--voxels", action="store_true",
                    help="draw with matplotlib's ax.voxels (the same picture, minutes instead of seconds)")
    a = ap.parse_args(argv)

    import torch

    import occrwkv
    from occrwkv.data.dataset import SSCDataset

    torch.set_num_threads(max(1, a.threads))
    model = occrwkv.load_checkpoint(a.checkpoint)
    cfg = getattr(model, "cfg", None) or model.config
    ds = SSCDataset(a.data, a.split, cfg)
    if not 0 <= a.frame < len(ds):
        print(f"error: --frame {a.frame}: the {a.split} split of {a.data} has {len(ds)} frames", file=sys.stderr)
        return 2
    item = ds.load(a.frame)
    pred, _ = model.predict(item["points"], item["occupancy"], with_probs=False)
    pred = pred.astype(np.int64)
    truth = item["label"].astype(np.int64)
    if not item["has_label"]:
        print("warning: the frame has no voxel labels; the truth panel is empty", file=sys.stderr)
    if not a.show_invalid:
        pred[item["invalid"]] = 0
    g = ds.grid
    obs = observed_labels(item["points"], item["point_labels"], item["occupancy"], g.lims, g.voxel_m)
    sl = crop_slices(g.lims, g.voxel_m, g.sizes, (a.x, a.y, a.z))
    title = (f"{a.data.name} {a.split} frame {a.frame} (sequence {item['sequence']}, {item['frame']}); "
             f"{Path(a.checkpoint).name} ({model.model_name}); crop "
             + ", ".join(f"{ax} {g.lims[i][0] + s.start * g.voxel_m:g}..{g.lims[i][0] + s.stop * g.voxel_m:g} m"
                         for i, (ax, s) in enumerate(zip("xyz", sl))))
    draw([("observed", obs), ("predicted", pred), ("truth", truth)], g.lims, g.voxel_m, sl, a.out, title, a.voxels)
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
