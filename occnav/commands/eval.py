"""`occnav eval`: the Table II columns for trained models and for "no completion".

Rows: the main model, each `--also NAME[:CKPT]`, and (with --no-completion) the input
occupancy as the prediction (class-agnostic: IoU, precision and recall only).
Checkpoints default to the shipped ones, occrwkv/weights/<name>_nav.pt.
"""
from __future__ import annotations

import json
from pathlib import Path

from occnav.errors import ConfigError

_COLS = ("params", "flops_g", "fps", "peak_mem_mb")


def _shipped(name: str) -> Path:
    import occrwkv

    return Path(occrwkv.__file__).parent / "weights" / f"{name}_nav.pt"


def check_device(device: str) -> None:
    """A torch device this machine has: one ConfigError line instead of a CUDA traceback."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError) as err:
        raise ConfigError(None, "--device", f"not a torch device: {device!r} ({err})") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(None, "--device", f"{device!r} requested but CUDA is not available (use cpu)")


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluate SSC models on a dataset split (Table II columns)")
    p.add_argument("--model", default="occrwkv", help="name of the main model (a row label)")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: occrwkv/weights/<model>_nav.pt")
    p.add_argument("--data", required=True, type=Path)
    p.add_argument("--split", choices=("train", "val", "test"), default="val")
    p.add_argument("--also", nargs="*", default=[], metavar="NAME[:CKPT]", help="more models for the table")
    p.add_argument("--no-completion", action="store_true", help="add the 'no completion' row")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads for FPS")
    p.add_argument("--fps-frames", type=int, default=10, help="frames timed for the median FPS")
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", type=Path)
    p.set_defaults(func=run)


def run(args) -> int:
    import occrwkv
    from occrwkv.checkpoint import CheckpointError
    from occrwkv.config import ModelConfigError
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.data.io import SSCDataError
    from occrwkv.evaluate import evaluate_model, no_completion_metrics
    from occrwkv.metrics import format_table

    if args.fps_frames < 1:
        raise ConfigError(None, "--fps-frames", f"must be at least 1, got {args.fps_frames}")
    if args.threads < 1:
        raise ConfigError(None, "--threads", f"must be at least 1, got {args.threads}")
    check_device(args.device)
    jobs = [(args.model, args.checkpoint or _shipped(args.model))]
    for spec in args.also:
        name, _, ckpt = spec.partition(":")
        jobs.append((name, Path(ckpt) if ckpt else _shipped(name)))
    known = occrwkv.available_models()
    rows: dict[str, dict] = {}
    grid = None
    try:
        for name, ckpt in jobs:
            if not Path(ckpt).is_file():
                raise ConfigError(str(ckpt), None, f"checkpoint of {name} not found")
            # a row labelled with a model name must hold that model (a free-form label checks nothing)
            model = occrwkv.load_checkpoint(ckpt, expect_model=name if name in known else None).to(args.device)
            grid = getattr(model, "cfg", None) or model.config
            ds = SSCDataset(args.data, args.split, grid, max_frames=args.max_frames)
            rows[name] = evaluate_model(model, ds, args.device, threads=args.threads,
                                        fps_frames=args.fps_frames, name=name)
        if args.no_completion:
            if grid is None:
                raise ConfigError(None, "--model", "no model to take the grid from")
            rows["no completion"] = no_completion_metrics(
                SSCDataset(args.data, args.split, grid, max_frames=args.max_frames))
    except (SSCDataError, ModelConfigError) as err:
        raise ConfigError(err.file, err.field, err.message) from None
    except CheckpointError as err:
        raise ConfigError(err.file, None, err.message) from None
    print(f"split {args.split} of {args.data}; FPS with {args.threads} CPU threads; params in units, FLOPs in G")
    print(format_table(rows, extra_cols=_COLS))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"split": args.split, "data": str(args.data), "rows": rows}, indent=2) + "\n")
    return 0
