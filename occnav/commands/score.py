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
    p.add_argument("--grid", choices=sorted(GRID_DIMS), default=None,
                   help="grid dims (default: config.grid.dims of DATASET/dataset.yaml, as `occnav dataset` "
                        "writes it, else kitti)")
    p.add_argument("--dims", nargs=3, type=int, metavar=("X", "Y", "Z"), help="explicit grid dims")
    p.add_argument("--json", type=Path, help="write iou, miou, precision, recall, per_class here")
    p.set_defaults(func=run)


def run(args) -> int:
    from occrwkv.evaluate import score_predictions
    from occrwkv.metrics import format_table

    dims, source = _grid_dims(args)
    if any(d <= 0 for d in dims):
        raise ConfigError(None, "--dims", f"dims must be positive, got {dims}")
    if args.json:
        from occnav.bench import check_out_file

        check_out_file(args.json, "--json")  # before scoring every frame
    metrics, n = score_predictions(args.dataset, args.predictions, args.sequences, dims)
    print(f"{n} frames, {metrics['voxels']} scored voxels, grid {'x'.join(map(str, dims))} ({source})")
    print(format_table({"predictions": metrics}))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({**metrics, "frames": n}, indent=2) + "\n")
    return 0


def _grid_dims(args) -> tuple[tuple[int, ...], str]:
    """--dims, else --grid, else the dataset's own `dataset.yaml` (config.grid.dims), else kitti."""
    if args.dims:
        return tuple(args.dims), "--dims"
    if args.grid:
        return GRID_DIMS[args.grid], f"--grid {args.grid}"
    dims = dataset_grid_dims(args.dataset)
    if dims is not None:
        return dims, "dataset.yaml"
    return GRID_DIMS["kitti"], "kitti default"


def dataset_grid_dims(dataset) -> tuple[int, int, int] | None:
    """`config.grid.dims` of DATASET/dataset.yaml; None when there is no such file or key."""
    import yaml

    path = Path(dataset) / "dataset.yaml"
    if not path.is_file():
        return None
    try:
        meta = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ConfigError(str(path), None, f"cannot read it: {str(err).splitlines()[0]}") from None
    dims = meta
    for key in ("config", "grid", "dims"):
        dims = dims.get(key) if isinstance(dims, dict) else None
    if dims is None:
        return None
    if (not isinstance(dims, list) or len(dims) != 3
            or not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in dims)):
        raise ConfigError(str(path), "config.grid.dims", f"expected 3 positive integers, got {dims!r}")
    return tuple(dims)
