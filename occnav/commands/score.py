"""`occnav score`: official-style SSC scoring of predicted voxel .label files."""
from __future__ import annotations

import json
from pathlib import Path

from occnav.errors import ConfigError

GRID_DIMS = {"kitti": (256, 256, 32), "nav": (128, 128, 16)}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "score", help="score predicted voxel labels against a dataset (semantic-kitti-api style)",
        description="Scores PRED/sequences/XX/predictions/NNNNNN.label (uint16 raw ids) against "
                    "DATASET/sequences/XX/voxels/NNNNNN.{label,invalid}: ignored and invalid voxels "
                    "masked, one confusion matrix over all frames.")
    p.add_argument("--dataset", required=True, help="dataset root (holds sequences/)")
    p.add_argument("--predictions", required=True, help="predictions root (holds sequences/XX/predictions/)")
    p.add_argument("--sequences", nargs="+", default=None, help="sequences to score (default: all predicted)")
    p.add_argument("--grid", choices=sorted(GRID_DIMS), default="kitti", help="grid dims (default kitti)")
    p.add_argument("--dims", nargs=3, type=int, metavar=("X", "Y", "Z"), help="explicit grid dims")
    p.add_argument("--json", type=Path, help="write iou, miou, precision, recall, per_class here")
    p.set_defaults(func=run)


def run(args) -> int:
    from occrwkv.data.io import SSCDataError
    from occrwkv.evaluate import score_predictions
    from occrwkv.metrics import format_table

    dims = tuple(args.dims) if args.dims else GRID_DIMS[args.grid]
    if any(d <= 0 for d in dims):
        raise ConfigError(None, "--dims", f"dims must be positive, got {dims}")
    try:
        metrics, n = score_predictions(args.dataset, args.predictions, args.sequences, dims)
    except SSCDataError as err:
        raise ConfigError(err.file, err.field, err.message) from None
    print(f"{n} frames, {metrics['voxels']} scored voxels")
    print(format_table({"predictions": metrics}))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({**metrics, "frames": n}, indent=2) + "\n")
    return 0
